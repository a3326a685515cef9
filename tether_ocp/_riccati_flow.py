"""The Riccati-flow kernel of :func:`tether_ocp.finite_horizon.finite_horizon_lq`: validated problem
data and a backward grid in; ``S(t), s(t), c(t)`` on the grid, their dense evaluation and the
optimal closed-loop trajectory out.

One entry point, :func:`solve_riccati_flow`. Methods (the co-state split ``λ = S x − s`` and the
equations are in :mod:`tether_ocp.finite_horizon`). ``"exact"`` propagates the Riccati solution of
the system augmented by a constant state, ``x̃ = (x, 1)``, ``S̃ = [[S, −s], [−sᵀ, c]]`` (so S, s
and c come out of one matrix equation), exactly from grid point to grid point (``τ = t_f − t``) by
the Davison–Maki step: with ``Φ = e^{−H̃δ}`` of the Hamiltonian ``H̃ = [[Ã, −G̃], [−Q̃, −Ãᵀ]]``
(:func:`scipy.linalg.expm`, one per distinct step length), ``S̃ ← (Φ₂₁ + Φ₂₂S̃)(Φ₁₁ + Φ₁₂S̃)⁻¹``,
restarted every step. A step of growth ``e^{ρδ}`` (ρ the largest ``|Re λ(H̃)|``) above ``e^12`` is
split into substeps; a problem that would need more than 8 per grid step (stiff modes on long
steps) uses the scattering form of the flow map instead, ``S̃ ← Q_δ + A_δᵀ S̃ [I + G_δ S̃]⁻¹ A_δ``
built by exact doublings (:func:`_scattering`), which combines only bounded PSD quantities and so
costs ``log2(ρδ)`` doublings for any stiffness. Measured (``bench/riccati.py``, n = 1, 10, 20 on the
laws' 5 s and 10 s grids over 3000 s, interleaved, one BLAS thread, loaded machine): Davison–Maki is as
fast or slightly faster (scattering / Davison–Maki time 1.01–1.18, median 1.07) and they agree to 1e-12 – 5e-11
(the 1-ulp conditioning floor of S is 1e-13 – 4e-12), so the simpler step is the default and the
scattering form is kept only for that stiff fallback (and :mod:`tether_ocp.tvlqr`'s frozen steps).
Both are exact between grid points too (dense output by one more step). A callable ``z_r`` keeps
the exact ``S(t)`` and integrates ``s, c`` backward with Radau (one dense evaluation per right-hand
side). The classical alternative ``S = S∞ + Δ`` about the stabilizing algebraic solution was tried
and dropped: when weakly controlled slow modes make ``‖S∞‖ ≫ ‖S(t)‖`` (orbital-rate modes under
aerodynamic control), the residual floor of the computed ``S∞`` drives an error of order
``τ·residual``.
``"ode"`` integrates the vectorized augmented Riccati equation backward with Radau (analytic
Jacobian, rtol 1e-10), symmetrized; its Jacobian has ``(n+1)⁴`` entries, so it is meant for small
models and as a cross-check.

References: E. J. Davison and M. C. Maki, IEEE TAC 18(1), 1973, and C. S. Kenney and R. B. Leipnik,
IEEE TAC 30(10), 1985 (the restarted step); E. K.-W. Chu, H.-Y. Fan, W.-W. Lin, "A structure-preserving doubling algorithm for
continuous-time algebraic Riccati equations", Linear Algebra Appl. 396, 2005 (the doubling
formulas); N. J. Higham, SIAM J. Matrix Anal. Appl. 26(4), 2005 (the Padé degree of the substep's
exponential, :func:`tether_ocp.discretize._expm_small`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
from scipy.integrate import solve_ivp

from .discretize import _expm_small, expm

__all__: list[str] = []  # private kernel; entry point: solve_riccati_flow

_RTOL = 1e-10  # Radau tolerance of the "ode" method and of the callable-z_r co-state integration
#: Largest ρ(H̃)·δ of one Davison–Maki substep (ρ the largest |Re λ| of the Hamiltonian): its growth e^{ρδ} bounds
#: the step's rounding error; at ρδ ≈ 10 (n = 1, 10 s steps) it agrees with the scattering form to 4e-11.
_DM_GROWTH = 12.0
#: More substeps than this per grid step (a stiff problem on long steps) and the scattering form with doubling,
#: whose cost grows only as log2(ρδ), is used instead.
_DM_MAX_SUBSTEPS = 8


def solve_riccati_flow(method, A, B, Q, R, G, S_f, z_f, z_r, t0, t_f, tau):
    """``(grid, dense, trajectory, success, message)`` of the finite-horizon Riccati solution.

    `method` is ``"exact"`` or ``"ode"``; ``tau`` the ascending backward times ``t_f − t`` from 0 to
    the horizon; ``G = B R⁻¹ Bᵀ``; ``z_r`` None, an (n,) array or a callable. ``grid[j]`` is
    ``(S, s, c)`` at ``tau[j]``; ``dense(t)`` the same at any time ``t`` of the horizon;
    ``trajectory(ts, x0)`` the optimal states and controls ``(x, u)`` at ascending times ``ts``.
    """
    if method == "exact":
        grid, dense, trajectory, ok, msg = _exact(A, B, Q, R, G, S_f, z_f, z_r, t0, t_f, tau)
    else:
        grid, dense, trajectory, ok, msg = _ode(A, G, Q, S_f, z_f, z_r, t0, t_f, tau)
    if trajectory is None:
        trajectory = _radau_trajectory(A, B, R, z_f, t0, t_f, dense)
    return grid, dense, trajectory, ok, msg


# ---------------------------------------------------------------- exact method: helpers
def _scattering(A: np.ndarray, G: np.ndarray, Q: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The exact flow map of ``dS/dτ = AᵀS + SA − SGS + Q`` over ``δ`` as a triple ``(A_δ, G_δ, Q_δ)``.

    ``S(τ + δ) = Q_δ + A_δᵀ S(τ) [I + G_δ S(τ)]⁻¹ A_δ``, with ``G_δ, Q_δ`` symmetric PSD. The triple
    is the scattering form of the Hamiltonian two-point problem on ``[0, δ]``: with ``x(0)`` and
    ``λ(δ)`` given, ``x(δ) = A_δ x(0) − G_δ λ(δ)`` and ``λ(0) = Q_δ x(0) + A_δᵀ λ(δ)``. It comes
    from ``e^{Hδ/2^k}`` (``H = [[A, −G], [−Q, −Aᵀ]]`` of 1-norm ≤ 1 after scaling) and ``k`` exact
    doublings (the Redheffer star product of the map with itself, as in the structure-preserving
    doubling algorithm)::

        A₂ = A (I + GQ)⁻¹ A,   G₂ = G + A (I + GQ)⁻¹ G Aᵀ,   Q₂ = Q + Aᵀ Q (I + GQ)⁻¹ A,

    which only combine bounded, PSD quantities: no growing exponential is ever formed, so any
    ``δ`` and any stiffness are fine. ``G`` and ``Q`` are balanced (``S → γS``) for the first step.
    """
    N = A.shape[0]
    gq, gg = float(np.max(np.abs(Q))), float(np.max(np.abs(G)))
    gamma = math.sqrt(gg / gq) if gq > 0 and gg > 0 else 1.0
    H = np.block([[A, -G / gamma], [-Q * gamma, -A.T]])
    k = max(0, math.ceil(math.log2(max(np.linalg.norm(H, 1) * delta, 1e-300))))
    P = _expm_small(H * (delta / 2.0**k))  # ‖·‖₁ ≤ 1: see its measurements
    P22_inv = np.linalg.inv(P[N:, N:])  # ≈ I: the substep is short
    Ad, Gd, Qd = P22_inv.T, -P[:N, N:] @ P22_inv, -P22_inv @ P[N:, :N]
    Gd, Qd = 0.5 * (Gd + Gd.T), 0.5 * (Qd + Qd.T)
    eye = np.eye(N)
    for _ in range(k):
        M = eye + Gd @ Qd
        X = np.linalg.solve(M, Ad)
        Y = np.linalg.solve(M, Gd)
        Gd, Qd, Ad = Gd + Ad @ Y @ Ad.T, Qd + Ad.T @ Qd @ X, Ad @ X
        Gd, Qd = 0.5 * (Gd + Gd.T), 0.5 * (Qd + Qd.T)
    return Ad, Gd * gamma, Qd / gamma


def _flow(S: np.ndarray, Ad: np.ndarray, Gd: np.ndarray, Qd: np.ndarray) -> np.ndarray:
    """Apply the flow map: ``Q_δ + A_δᵀ S (I + G_δ S)⁻¹ A_δ`` (``S`` symmetric), symmetrized."""
    Y = np.linalg.solve(np.eye(len(S)) + S @ Gd, S)  # = (I + S G)⁻¹ S = S (I + G S)⁻¹
    out = Qd + Ad.T @ Y @ Ad
    return 0.5 * (out + out.T)


def _augment(A, G, Q, z_r, S_f, z_f):
    """Augmented data for ``x̃ = (x, 1)``: ``Ã, G̃, Q̃, S̃_f`` with ``S̃ = [[S, −s], [−sᵀ, c]]``."""
    n = A.shape[0]
    At, Gt = np.zeros((n + 1, n + 1)), np.zeros((n + 1, n + 1))
    At[:n, :n], Gt[:n, :n] = A, G
    return At, Gt, _affine_quadratic(Q, z_r), _affine_quadratic(S_f, z_f)


def _affine_quadratic(P: np.ndarray, z: np.ndarray | None) -> np.ndarray:
    """``[[P, −Pz], [−zᵀP, zᵀPz]]`` so that ``x̃ᵀ(·)x̃ = (x − z)ᵀP(x − z)``."""
    n = P.shape[0]
    z = np.zeros(n) if z is None else z
    out = np.empty((n + 1, n + 1))
    out[:n, :n], out[:n, n], out[n, :n], out[n, n] = P, -P @ z, -P @ z, z @ P @ z
    return out


def _split(St: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """``(S, s, c)`` from ``S̃ = [[S, −s], [−sᵀ, c]]``."""
    n = St.shape[0] - 1
    return St[:n, :n].copy(), -St[:n, n].copy(), float(St[n, n])


# ---------------------------------------------------------------- exact method
class _DavisonMaki:
    """The Davison–Maki step: ``Φ = e^{−H̃δ/k}`` (scipy's expm), then ``k`` times ``X = Φ₁₁ + Φ₁₂S̃``,
    ``S̃ ← (Φ₂₁ + Φ₂₂S̃) X⁻¹``; the closed loop moves ``x̃_b = X⁻¹ x̃_a`` over each substep. ``k`` keeps
    ``ρ(H̃)·δ/k ≤ _DM_GROWTH`` (the step's growth e^{ρδ/k} bounds its rounding error)."""

    name = "Davison–Maki (Hamiltonian exponential, one per step length)"

    def __init__(self, H: np.ndarray, rho: float, quantum: float):
        self.H, self.rho, self.quantum, self.N = H, rho, quantum, H.shape[0] // 2
        self._phi = lru_cache(maxsize=256)(self._phi_q)

    def substeps(self, delta: float) -> int:
        return max(1, math.ceil(self.rho * delta / _DM_GROWTH))

    def _phi_q(self, steps: int) -> tuple[tuple[np.ndarray, ...], int]:
        delta = steps * self.quantum
        k = self.substeps(delta)
        Phi, N = expm(self.H * (-delta / k)), self.N
        return tuple(np.ascontiguousarray(b) for b in (Phi[:N, :N], Phi[:N, N:], Phi[N:, :N], Phi[N:, N:])), k

    def advance(self, St: np.ndarray, delta: float, Xs: list | None = None) -> np.ndarray:
        """S̃ at the earlier time, from S̃ at the later one; the substeps' X appended to `Xs` if given."""
        (P11, P12, P21, P22), k = self._phi(round(delta / self.quantum))
        for _ in range(k):
            X = P11 + P12 @ St
            try:
                St = np.linalg.solve(X.T, (P21 + P22 @ St).T).T
            except np.linalg.LinAlgError:  # an overflowing S̃ (an unreachable unstable mode): reported by the caller
                St = np.full_like(St, np.nan)
            St = 0.5 * (St + St.T)
            if Xs is not None:
                Xs.append(X)
        return St

    def transition(self, St_b: np.ndarray, delta: float, x: np.ndarray) -> np.ndarray:
        Xs: list[np.ndarray] = []
        self.advance(St_b, delta, Xs)
        for X in reversed(Xs):
            x = np.linalg.solve(X, x)
        return x


class _Scattering:
    """The scattering form with doubling (:func:`_scattering`): the fallback for stiff steps (see _DM_MAX_SUBSTEPS)."""

    name = "Hamiltonian scattering form with doubling"

    def __init__(self, At: np.ndarray, Gt: np.ndarray, Qt: np.ndarray, quantum: float):
        self.quantum = quantum
        self._map = lru_cache(maxsize=256)(lambda steps: _scattering(At, Gt, Qt, steps * quantum))

    def flow_map(self, delta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self._map(round(delta / self.quantum))

    def advance(self, St: np.ndarray, delta: float) -> np.ndarray:
        return _flow(St, *self.flow_map(delta))

    def transition(self, St_b: np.ndarray, delta: float, x: np.ndarray) -> np.ndarray:
        Ad, Gd, _ = self.flow_map(delta)  # x̃_b = [I + G_δ S̃(t_b)]⁻¹ A_δ x̃_a
        return np.linalg.solve(np.eye(len(x)) + Gd @ St_b, Ad @ x)


def _stepper(At, Gt, Qt, tau, quantum):
    """Davison–Maki unless a grid step would need more than _DM_MAX_SUBSTEPS substeps: then the scattering form."""
    H = np.block([[At, -Gt], [-Qt, -At.T]])
    with np.errstate(all="ignore"):
        lam = np.linalg.eigvals(H) if np.all(np.isfinite(H)) else np.array([np.inf])
    rho = float(np.max(np.abs(lam.real))) if np.all(np.isfinite(lam)) else math.inf
    widest = float(np.max(np.diff(tau))) if len(tau) > 1 else 0.0
    if math.isfinite(rho) and math.ceil(rho * widest / _DM_GROWTH) <= _DM_MAX_SUBSTEPS:
        return _DavisonMaki(H, rho, quantum)
    return _Scattering(At, Gt, Qt, quantum)


def _exact_flow(A, G, Q, S_f, z_f, z_const, t0, t_f, tau):
    """The augmented grid ``S̃(τ_j)``, the stepper (Davison–Maki or the scattering fallback) and the dense ``S̃(t)``."""
    At, Gt, Qt, Sft = _augment(A, G, Q, z_const, S_f, z_f)
    quantum = 4.0 * float(np.spacing(max(abs(t0), abs(t_f), tau[-1])))  # times are known to ~1 ulp
    step = _stepper(At, Gt, Qt, tau, quantum)
    St_grid = [Sft]
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow (an unreachable unstable mode) is reported
        for j in range(1, len(tau)):
            St_grid.append(step.advance(St_grid[-1], float(tau[j] - tau[j - 1])))

    @lru_cache(maxsize=32)  # Radau re-evaluates the same stage times during its Newton iterations
    def dense_aug(t: float) -> np.ndarray:
        ta = t_f - t
        j = max(0, int(np.searchsorted(tau, ta, side="right")) - 1)
        delta = ta - tau[j]
        return St_grid[j] if round(delta / quantum) == 0 else step.advance(St_grid[j], float(delta))

    return St_grid, step, dense_aug


def _exact(A, B, Q, R, G, S_f, z_f, z_r, t0, t_f, tau):
    """The exact flow map (``"exact"``): (grid, dense, trajectory, ok, msg); see the module docstring."""
    n = A.shape[0]
    z_const = z_r if isinstance(z_r, np.ndarray) else None
    St_grid, step, dense_aug = _exact_flow(A, G, Q, S_f, z_f, z_const, t0, t_f, tau)
    if z_r is not None and z_const is None:
        return _exact_callable_reference(A, Q, G, S_f, z_f, z_r, t_f, tau, St_grid, dense_aug)

    def dense(t: float):
        return _split(dense_aug(t))

    RiBt = np.linalg.solve(R, np.hstack([B.T, np.zeros((B.shape[1], 1))]))  # R⁻¹B̃ᵀ

    def trajectory(ts: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # exact closed-loop transition t_a → t_b of x̃ = (x, 1) (see the stepper's `transition`)
        xs, us, x, t_prev = [], [], np.append(x0, 1.0), t0
        for tb in map(float, ts):
            St = dense_aug(tb)
            if tb > t_prev:
                x = step.transition(St, tb - t_prev, x)
                x[n] = 1.0
            xs.append(x[:n].copy())
            us.append(-RiBt @ St @ x)
            t_prev = tb
        return np.array(xs), np.array(us)

    grid = [_split(St) for St in St_grid]
    return grid, dense, trajectory, True, f"exact Riccati flow map ({step.name})"


def _exact_callable_reference(A, Q, G, S_f, z_f, z_r, t_f, tau, St_grid, dense_aug):
    """Callable z_r: the exact S(t); s and c backward with Radau, y = (s, c), τ = t_f − t."""
    n = A.shape[0]

    def rhs(ta, y):
        S = dense_aug(t_f - ta)[:n, :n]
        z = z_r(t_f - ta)
        s = y[:n]
        return np.append((A - G @ S).T @ s + Q @ z, z @ Q @ z - s @ G @ s)

    def jac(ta, y):
        S = dense_aug(t_f - ta)[:n, :n]
        J = np.zeros((n + 1, n + 1))
        J[:n, :n], J[n, :n] = (A - G @ S).T, -2.0 * (G @ y[:n])
        return J

    y0 = np.append(S_f @ z_f, z_f @ S_f @ z_f)
    scale = max(1.0, float(np.max(np.abs(y0))))
    sol = solve_ivp(rhs, (0.0, tau[-1]), y0, method="Radau", t_eval=tau, jac=jac, dense_output=True,
                    rtol=_RTOL, atol=1e-13 * scale)
    Y = _pad(sol.y.T, len(tau))
    grid = [(St[:n, :n].copy(), y[:n], float(y[n])) for St, y in zip(St_grid, Y)]

    def dense_cb(t: float):
        y = sol.sol(t_f - t)
        return dense_aug(t)[:n, :n], y[:n], float(y[n])

    return grid, dense_cb, None, bool(sol.success), "exact S(t); s(t), c(t) by Radau: " + sol.message


def _pad(Y: np.ndarray, n_t: int) -> np.ndarray:
    """Y with NaN rows appended up to n_t rows (an integration that stopped early)."""
    if len(Y) == n_t:
        return Y
    return np.vstack([Y, np.full((n_t - len(Y), Y.shape[1]), np.nan)])


# ---------------------------------------------------------------- ODE method
def _ode(A, G, Q, S_f, z_f, z_r, t0, t_f, tau):
    """Radau on the vectorized augmented Riccati equation (``"ode"``): (grid, dense, None, ok, msg)."""
    n = A.shape[0]
    N = n + 1
    z_const = z_r if isinstance(z_r, np.ndarray) else None
    At, Gt, Qt, Sft = _augment(A, G, Q, z_const, S_f, z_f)

    def Qt_at(ta: float) -> np.ndarray:
        return Qt if not callable(z_r) else _affine_quadratic(Q, z_r(t_f - ta))

    def rhs(ta, y):  # dS̃/dτ = ÃᵀS̃ + S̃Ã − S̃G̃S̃ + Q̃
        S = y.reshape(N, N)
        S = 0.5 * (S + S.T)
        return (At.T @ S + S @ At - S @ Gt @ S + Qt_at(ta)).ravel()

    eye = np.eye(N)

    def jac(ta, y):  # d(rhs) = FᵀdS + dS F, F = Ã − G̃S̃; row-major vec(X Y Z) = (X ⊗ Zᵀ) vec(Y)
        S = y.reshape(N, N)
        FT = (At - Gt @ (0.5 * (S + S.T))).T
        if N <= 20:
            return np.kron(FT, eye) + np.kron(eye, FT)
        return (sp.kron(FT, eye) + sp.kron(eye, FT)).tocsc()

    scale = max(1.0, float(np.max(np.abs(Sft))), float(np.max(np.abs(Qt))))
    sol = solve_ivp(rhs, (0.0, tau[-1]), Sft.ravel(), method="Radau", t_eval=tau, jac=jac, dense_output=True,
                    rtol=_RTOL, atol=1e-13 * scale)
    Y = _pad(sol.y.T, len(tau))
    grid = []
    for y in Y:
        S = y.reshape(N, N)
        grid.append(_split(0.5 * (S + S.T)))

    def dense(t: float):
        S = sol.sol(t_f - t).reshape(N, N)
        return _split(0.5 * (S + S.T))

    return grid, dense, None, bool(sol.success), "Radau on the augmented Riccati equation: " + sol.message



# ---------------------------------------------------------------- closed loop by Radau
def _radau_trajectory(A, B, R, z_f, t0, t_f, dense):
    """``trajectory(ts, x0)`` integrating the closed loop ``ẋ = A x − G(S x − s)`` with Radau."""
    G = B @ np.linalg.solve(R, B.T)

    def dense_in(ti: float):
        return dense(min(max(ti, t0), t_f))

    def rhs(ti, x):
        S, s, _ = dense_in(ti)
        return A @ x - G @ (S @ x - s)

    def jac(ti, x):
        return A - G @ dense_in(ti)[0]

    def trajectory(ts: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xs = np.repeat(x0[None], len(ts), 0)
        if ts[-1] > t0:
            scale = max(1.0, float(np.max(np.abs(x0))), float(np.max(np.abs(z_f))))
            sol = solve_ivp(rhs, (t0, float(ts[-1])), x0, method="Radau", t_eval=ts, jac=jac,
                            rtol=_RTOL, atol=1e-13 * scale)
            xs = _pad(sol.y.T, len(ts))
        u = []
        for ti, xi in zip(ts, xs):
            S, s, _ = dense_in(float(ti))
            u.append(-np.linalg.solve(R, B.T @ (S @ xi - s)))
        return xs, np.array(u)

    return trajectory


def finite_grid_report(t, arrays: dict, A: np.ndarray, B: np.ndarray, t_f: float, ok: bool, msg: str) -> tuple[bool, str]:
    """``(success, message)`` after checking that every grid array in `arrays` (name -> values along `t`) is finite.

    A non-finite value turns `ok` False, with a message naming what overflowed, from which time (s)
    backward, and the likely reason: an unstable mode the input cannot reach, whose part of ``S``
    grows as ``e^{2 λ (t_f − t)}``.
    """
    if not ok:  # a failed integration already says so (grid values after the failure are NaN)
        return ok, msg
    bad, names = np.zeros(len(t), dtype=bool), []
    for name, a in arrays.items():
        row = ~np.isfinite(np.asarray(a, dtype=float).reshape(len(t), -1)).all(axis=1)
        if row.any():
            bad |= row
            names.append(name)
    if not names:
        return ok, msg
    t_bad = float(np.asarray(t)[np.flatnonzero(bad)[-1]])
    lam = [complex(v) for v in np.linalg.eigvals(A) if v.real > 0
           and np.linalg.svd(np.hstack([A - v * np.eye(len(A)), B]), compute_uv=False)[-1] <= 1e-9 * max(1.0, np.linalg.norm(A, 1))]
    if lam:
        lr = max(v.real for v in lam)
        why = (f"likely reason: an unstable mode the input cannot reach (eigenvalue(s) {', '.join(f'{v.real:.4g}' if v.imag == 0 else f'{v:.4g}' for v in lam)} 1/s "
               f"not controllable), whose cost-to-go grows as e^(2 λ (t_f - t)) = e^{2 * lr * (t_f - t_bad):.4g} here")
    else:
        why = ("likely reason: an unstable mode the input can barely reach, whose cost-to-go grows as e^(2 λ (t_f - t)); "
               "shorten the horizon or make the mode controllable")
    return False, (f"the Riccati solution overflowed: {', '.join(names)} not finite at t = {t_bad:g} s and earlier "
                   f"(backward from t_f = {t_f:g} s); {why}.")
