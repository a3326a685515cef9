"""The condensed (inputs-only) QP of :class:`~tether_ocp.mpc.LinearMPC` and its solve by DAQP.

In: the validated discrete model ``(A_d, B_d)``, stage and terminal weights, the horizon, the operating
point and absolute bounds (numpy). Out: :func:`condense`, the QP of the :mod:`tether_ocp.mpc` docstring
with the states eliminated (:class:`Condensed`), and :class:`CondensedQP`, that QP set up once in a
``daqp.Model`` and solved per step from the measured state and the linear cost of the references,
warm-started from the previous working set. Private to the package; the one entry point of
:class:`~tether_ocp.mpc.LinearMPC` is :meth:`CondensedQP.solve`.

Condensing: with ``U = [δu_0..δu_{N-1}]`` and the predicted states ``X = [δx_0..δx_N] = Φ δx_0 + Γ U``
(``Φ_k = A_dᵏ``, ``Γ`` the block lower-triangular input-to-state map), half the MPC objective is

    ½ Uᵀ H U + (F δx_0 + Γᵀq_x + q_u)ᵀ U + ½ δx_0ᵀ W δx_0 + q_xᵀ Φ δx_0,
    H = ΓᵀQ̄Γ + R̄ + ΓᵀN̄ + N̄ᵀΓ,   F = ΓᵀQ̄Φ + N̄ᵀΦ,   W = ΦᵀQ̄Φ,

(``Q̄ = diag(Q, .., Q, P)``, ``R̄ = diag(R, ..)``, ``N̄`` the stage cross weights, ``q = [q_x; q_u]`` the
linear cost of the sparse QP), subject to the input bounds as simple bounds on ``U`` and the state bounds
on ``δx_1..δx_N`` as the rows ``x_min − x_eq − E δx_0 <= G U <= x_max − x_eq − E δx_0`` (``G, E`` the rows
of ``Γ, Φ`` of the bounded states). DAQP (Arnström, Bemporad & Axehill, "A dual active-set solver for
embedded quadratic programming using recursive LDLᵀ updates", IEEE TAC 67(8), 2022) solves it to
round-off: an active-set method stops at a point satisfying the KKT conditions of its working set.
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np

__all__ = ["Condensed", "CondensedQP", "DenseInfo", "condense"]

#: DAQP exit flags (daqp's ``constants.h``) -> LinearMPC status, in OSQP's words where they mean the same
_STATUS = {1: "solved", 2: "solved with soft constraints relaxed", 4: "solved inaccurate", -1: "primal infeasible",
           -2: "cycling", -3: "unbounded", -4: "maximum iterations reached", -5: "non-convex",
           -6: "overdetermined initial working set", -7: "time limit reached", -8: "unsupported"}


@dataclass(frozen=True)
class Condensed:
    """``min ½UᵀHU + (F δx_0)ᵀU`` s.t. ``lb <= U <= ub``, ``g_lo − E δx_0 <= G U <= g_hi − E δx_0``.

    Attributes
    ----------
    H : ndarray, shape (N m, N m)
        Symmetric positive definite Hessian.
    F : ndarray, shape (N m, n)
        Linear cost per initial state deviation.
    lb, ub : ndarray, shape (N m,)
        Input deviation bounds (±inf for none).
    G : ndarray, shape (r, N m)
        State-bound rows (the bounded states at k = 1..N, stage-major).
    E : ndarray, shape (r, n)
        Their dependence on the initial state.
    g_lo, g_hi : ndarray, shape (r,)
        State deviation bounds.
    Phi, Gam : ndarray
        ``X = Phi δx_0 + Gam U``, shapes ``((N+1) n, n)`` and ``((N+1) n, N m)``.
    W : ndarray, shape (n, n)
        ``ΦᵀQ̄Φ``: twice the objective's constant in δx_0.
    """

    H: np.ndarray
    F: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    G: np.ndarray
    E: np.ndarray
    g_lo: np.ndarray
    g_hi: np.ndarray
    Phi: np.ndarray
    Gam: np.ndarray
    W: np.ndarray

    def f(self, dx0: np.ndarray) -> np.ndarray:
        """Linear cost ``F δx_0`` of the regulation problem (no references)."""
        return self.F @ dx0


def condense(Ad, Bd, Q, R, Nx, P, horizon: int, x_eq, u_eq, u_bounds, x_bounds) -> Condensed:
    """The condensed QP of the MPC (see the module docstring).

    Parameters
    ----------
    Ad, Bd : ndarray
        Discrete model, shapes (n, n), (n, m).
    Q, R, Nx, P : ndarray
        Stage state, input and cross weights, terminal weight.
    horizon : int
        Number of moves N.
    x_eq, u_eq : ndarray
        Operating point (absolute, SI units).
    u_bounds, x_bounds : tuple of ndarray
        Absolute ``(lo, hi)`` of the inputs and states (±inf for none).

    Returns
    -------
    Condensed
    """
    N, (n, m) = horizon, Bd.shape
    Phi = np.zeros((N + 1, n, n))
    Gam = np.zeros((N + 1, n, N * m))
    Phi[0] = np.eye(n)
    for k in range(1, N + 1):
        Phi[k] = Ad @ Phi[k - 1]
        Gam[k] = Ad @ Gam[k - 1]
        Gam[k, :, (k - 1) * m : k * m] = Bd
    QG = np.concatenate([np.einsum("ij,kjl->kil", Q, Gam[:N]), (P @ Gam[N])[None]])  # Q̄Γ, stage blocks
    QP = np.concatenate([np.einsum("ij,kjl->kil", Q, Phi[:N]), (P @ Phi[N])[None]])  # Q̄Φ
    NG = np.einsum("ji,kjl->kil", Nx, Gam[:N])  # block k: Nᵀ Γ_k, shape (N, m, N m)
    NP = np.einsum("ji,kjl->kil", Nx, Phi[:N])  # block k: Nᵀ Φ_k
    Gf, Pf = Gam.reshape(-1, N * m), Phi.reshape(-1, n)
    NG = NG.reshape(N * m, N * m)  # N̄ᵀΓ
    H = Gf.T @ QG.reshape(-1, N * m) + np.kron(np.eye(N), R) + NG + NG.T
    H = 0.5 * (H + H.T)
    F = Gf.T @ QP.reshape(-1, n) + NP.reshape(N * m, n)
    W = Pf.T @ QP.reshape(-1, n)
    (u_lo, u_hi), (x_lo, x_hi) = u_bounds, x_bounds
    xi = np.flatnonzero(np.isfinite(x_lo) | np.isfinite(x_hi))
    sel = (np.arange(1, N + 1)[:, None] * n + xi[None, :]).ravel()  # the bounded states at k = 1..N
    return Condensed(H, F, np.tile(u_lo - u_eq, N), np.tile(u_hi - u_eq, N), Gf[sel], Pf[sel],
                     np.tile(x_lo[xi] - x_eq[xi], N), np.tile(x_hi[xi] - x_eq[xi], N), Pf, Gf, 0.5 * (W + W.T))


@dataclass(frozen=True)
class DenseInfo:
    """What a :meth:`CondensedQP.solve` reports besides the plan (the fields LinearMPC reads of OSQP's info)."""

    status: str
    obj_val: float  # ½zᵀHz + qᵀz of the sparse QP at the plan (NaN if not solved)
    message: str


class CondensedQP:
    """The condensed QP in one ``daqp.Model``, set up once; per step only ``f`` and the bounds change.

    Parameters
    ----------
    cond : Condensed
        From :func:`condense`.
    max_iter : int
        DAQP's iteration limit (active-set changes) per solve.

    Notes
    -----
    DAQP keeps its working set between solves of one model: each step starts from the previous
    step's active constraints (the receding-horizon warm start of an active-set method). After a
    failed solve the model is set up afresh, so the next step starts from an empty working set.
    """

    def __init__(self, cond: Condensed, max_iter: int) -> None:
        self.cond, self.max_iter = cond, max_iter
        self.nu, self.n_rows = cond.H.shape[0], cond.H.shape[0] + cond.G.shape[0]
        self._H, self._G = np.ascontiguousarray(cond.H), np.ascontiguousarray(cond.G)
        # [f; row shifts; free states Φ δx_0; W δx_0] in one product per step
        self._stack = np.vstack([cond.F, cond.E, cond.Phi, cond.W])
        self._cuts = np.cumsum([self.nu, cond.E.shape[0], cond.Phi.shape[0]])
        self._GamT = np.ascontiguousarray(cond.Gam.T)
        self._lo0 = np.concatenate([cond.lb, cond.g_lo])
        self._hi0 = np.concatenate([cond.ub, cond.g_hi])
        self._lo, self._hi = self._lo0.copy(), self._hi0.copy()  # per-step bounds, rewritten in place
        self.q_zero = np.zeros(cond.Gam.shape[0] + self.nu)
        self.q_zero.flags.writeable = False
        self.cold_start()

    def cold_start(self) -> None:
        """A fresh model: the next solve starts from an empty working set."""
        self.model = daqp.Model()
        flag, _ = self.model.setup(self._H, np.zeros(self.nu), self._G, self._hi0.copy(), self._lo0.copy())
        if flag < 0:  # H is positive definite by construction (R > 0): not expected
            raise RuntimeError(f"DAQP setup failed (exit flag {flag}, {_STATUS.get(flag, 'unknown')}).")
        self.model.settings = {"iter_limit": self.max_iter}

    def solve(self, dx0: np.ndarray, q: np.ndarray):
        """Solve at the initial state deviation `dx0` with the sparse QP's linear cost `q`.

        Parameters
        ----------
        dx0 : ndarray, shape (n,)
            ``x − x_eq`` (SI units of the states).
        q : ndarray, shape ((N+1) n + N m,)
            Linear cost of the sparse QP (``q_zero`` without references).

        Returns
        -------
        tuple
            ``(z, info, solved, iterations, state_constrained)`` as LinearMPC's OSQP path: the sparse
            primal ``z = [δx_0..δx_N, δu_0..δu_{N-1}]`` (None unless solved), a :class:`DenseInfo`, whether
            DAQP found the optimum, its iterations, and whether a state-bound row is active at the optimum.
        """
        nu, nx = self.nu, self.cond.Gam.shape[0]
        f, shift, free, Wx = np.split(self._stack @ dx0, self._cuts)
        lo, hi = self._lo, self._hi
        np.subtract(self._lo0[nu:], shift, out=lo[nu:])
        np.subtract(self._hi0[nu:], shift, out=hi[nu:])
        referenced = q is not self.q_zero
        if referenced:
            f = f + self._GamT @ q[:nx] + q[nx:]
        self.model.update(f=f, bupper=hi, blower=lo)
        U, fval, flag, info = self.model.solve()
        iterations = int(info["iterations"])
        status = _STATUS.get(flag, f"exit flag {flag}")
        if flag != 1:
            self.cold_start()
            return None, DenseInfo(status, float("nan"), f"DAQP exit flag {flag} ({status}) after {iterations} iterations."), \
                False, iterations, False
        obj = float(fval) + 0.5 * float(dx0 @ Wx) + (float(q[:nx] @ free) if referenced else 0.0)
        z = np.empty(nx + nu)
        np.matmul(self.cond.Gam, U, out=z[:nx])
        z[:nx] += free  # X = Φ δx_0 + Γ U
        z[nx:] = U
        return z, DenseInfo(status, obj, ""), True, iterations, bool(info["lam"][nu:].any())
