"""Baselines and the exact reference of bench/mpc.py: the LinearMPC's QP condensed or sparse, solved by other solvers.

In: a :class:`tether_ocp.mpc.LinearMPC` (its discrete model, weights, terminal weight, horizon and bounds).
Out: callables ``solver(x) -> (u, iterations, success)`` that solve the *same* QP at the absolute state
``x`` and return the first absolute input, each warm-started the way its solver supports:

- :class:`DaqpCondensed`: the condensed QP (inputs only, states eliminated) by DAQP (dual active set),
  one ``daqp.Model`` set up once; per step only ``f`` and the bounds change and the model starts from the
  previous working set (what ``LinearMPC(solver="daqp")``, the default, does, without its wrapper).
- :class:`QpoasesCondensed`: the condensed QP by CasADi's ``qpoases`` conic (dense, hot-started by CasADi
  once it was called: with linear rows present CasADi calls ``SQProblem::hotstart``).
- :class:`HpipmSparse`: the sparse OCP-structured QP (``[x_0, u_0, x_1, ..., x_N]``) by CasADi's ``hpipm``
  conic with the stage structure given (``N``, ``nx``, ``nu``, ``ng``); an interior-point method, not warm-started.
- :class:`IpoptQP`: the sparse QP by Ipopt through ``nlpsol``, told it is a QP, warm-started.

The reference, :func:`exact_input`, is the condensed QP solved by an active-set loop on its KKT system in
numpy (equality-constrained KKT solve of a working set, drop a negative multiplier, add the most violated
row; started from a guessed working set): it stops only at a point that satisfies the KKT conditions to
round-off (primal feasibility and multiplier signs checked to 1e-9 relative), which for this strictly
convex QP is *the* optimum, whoever guessed the working set.

The condensed QP is the package's (:func:`tether_ocp._condensed_qp.condense`: ``minimize ½ Uᵀ H U + (F δx_0)ᵀU``,
``U = [δu_0..δu_{N-1}]``, input bounds on ``U``, the state bounds on ``δx_1..δx_N`` as rows ``G U``); its
optimum is checked against the sparse QP solved tightly by OSQP in tests/test_bench_mpc.py, and the reference
solves it with its own KKT loop (no DAQP).
"""

from __future__ import annotations

import contextlib
import os
import sys

import casadi as ca
import daqp
import numpy as np
import scipy.sparse as sp

from tether_ocp._condensed_qp import Condensed
from tether_ocp._condensed_qp import condense as _condense
from tether_ocp.mpc import LinearMPC

BIG = 1e20  # finite stand-in for an infinite bound where a solver needs one


@contextlib.contextmanager
def _quiet():
    """Silence C-level stdout while a conic is built (qpOASES prints its licence banner, CasADi's HPIPM the stages)."""
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


def condense(mpc: LinearMPC) -> Condensed:
    """The condensed QP of `mpc` (the package's condensing, on the controller's model, weights and bounds)."""
    return _condense(mpc.Ad, mpc.Bd, mpc.Q, mpc.R, mpc.N, mpc.terminal_cost, mpc.horizon, mpc.x_eq, mpc.u_eq,
                     (mpc.u_min, mpc.u_max), (mpc.x_min, mpc.x_max))


def _rows(cond: Condensed, dx0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All inequality rows ``C U`` with bounds ``(lo, hi)``: the input bounds, then the state bounds."""
    shift = cond.E @ dx0
    C = np.vstack([np.eye(cond.H.shape[0]), cond.G])
    return C, np.concatenate([cond.lb, cond.g_lo - shift]), np.concatenate([cond.ub, cond.g_hi - shift])


# ---------------------------------------------------------------- the exact reference
def _kkt(H, f, C, b, work: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Minimizer of ½UᵀHU + fᵀU with the signed rows ``C[i] U = b[i]`` (i in `work`) and their multipliers."""
    if not work:
        return np.linalg.solve(H, -f), np.zeros(0)
    E = C[work]
    K = np.block([[H, E.T], [E, np.zeros((len(work), len(work)))]])
    sol = np.linalg.solve(K, np.concatenate([-f, b[work]]))
    return sol[: H.shape[0]], sol[H.shape[0] :]


def exact_input(cond: Condensed, dx0: np.ndarray, guess: np.ndarray | None = None,
                max_changes: int = 500) -> tuple[np.ndarray, bool]:
    """The exact condensed-QP solution ``U`` at `dx0` and whether its KKT conditions were verified.

    Working set: rows within 1e-9 (relative) of a bound at `guess` (an approximate ``U`` from any solver),
    then the primal active-set loop. Each row ``lo <= c U <= hi`` enters signed: ``−c U <= −lo`` at its
    lower bound, ``c U <= hi`` at its upper, so every multiplier of the optimum is >= 0.
    """
    H, f = cond.H, cond.f(dx0)
    C0, lo, hi = _rows(cond, dx0)
    C = np.vstack([-C0, C0])  # rows 0..r-1: lower bounds, r..2r-1: upper bounds, as C U <= b
    b = np.concatenate([-lo, hi])
    r = C0.shape[0]
    finite = np.isfinite(b)
    scale = np.maximum(1.0, np.abs(np.where(finite, b, 0.0)))
    work: list[int] = []
    if guess is not None:
        slack = (b - C @ guess) / scale
        work = [int(i) for i in np.flatnonzero(finite & (slack <= 1e-7))]
        work = [i for i in work if not (i >= r and i - r in work)]  # never both bounds of one row
    for _ in range(max_changes):
        try:
            U, lam = _kkt(H, f, C, b, work)
        except np.linalg.LinAlgError:  # dependent working rows: drop the last one added
            work = work[:-1]
            continue
        lam_scale = max(1.0, float(np.max(np.abs(lam)))) if lam.size else 1.0
        viol = np.where(finite, (C @ U - b) / scale, -np.inf)
        worst = int(np.argmax(viol))
        if lam.size and lam.min() < -1e-9 * lam_scale:
            work.pop(int(np.argmin(lam)))
        elif viol[worst] > 1e-9:
            work.append(worst)
        else:
            return U, True
    return U, False


# ---------------------------------------------------------------- condensed: DAQP and qpOASES
class DaqpCondensed:
    """The condensed QP by DAQP: one ``daqp.Model``, per step ``f`` and the bounds updated (warm working set)."""

    name = "DAQP (condensed)"

    def __init__(self, mpc: LinearMPC, cond: Condensed | None = None) -> None:
        self.mpc, self.cond = mpc, cond or condense(mpc)
        self.reset()

    def reset(self) -> None:
        """A fresh model: the next solve starts from an empty working set."""
        c = self.cond
        self.model = daqp.Model()
        lo, hi = self._bounds(np.zeros(self.mpc.n_states))
        flag, _ = self.model.setup(np.ascontiguousarray(c.H), np.zeros(c.H.shape[0]), np.ascontiguousarray(c.G), hi, lo)
        if flag < 0:
            raise RuntimeError(f"daqp setup failed (exit flag {flag})")

    def _bounds(self, dx0):
        c, shift = self.cond, self.cond.E @ dx0
        lo = np.concatenate([c.lb, c.g_lo - shift])
        hi = np.concatenate([c.ub, c.g_hi - shift])
        return np.clip(lo, -BIG, BIG), np.clip(hi, -BIG, BIG)

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, int, bool]:
        dx0 = x - self.mpc.x_eq
        lo, hi = self._bounds(dx0)
        self.model.update(f=self.cond.f(dx0), bupper=hi, blower=lo)
        U, _, flag, info = self.model.solve()
        self.last_U = U
        return self.mpc.u_eq + U[: self.mpc.n_inputs], int(info["iterations"]), flag > 0


class QpoasesCondensed:
    """The condensed QP by CasADi's ``qpoases`` conic (dense; H and G embedded as constants of one Function)."""

    name = "qpOASES (condensed, CasADi)"

    def __init__(self, mpc: LinearMPC, cond: Condensed | None = None) -> None:
        self.mpc, self.cond = mpc, cond or condense(mpc)
        c = self.cond
        Hd, Gd = ca.DM(c.H), ca.DM(c.G)
        self._sparsity = {"h": Hd.sparsity(), "a": Gd.sparsity()}
        self.reset()
        self.data = dict(h=Hd, a=Gd, lbx=ca.DM(c.lb), ubx=ca.DM(c.ub))  # DM once: per call only vectors convert

    def reset(self) -> None:
        """A fresh conic: the next solve is qpOASES's cold ``init``, later ones hot starts."""
        with _quiet():
            self.solver = ca.conic("qp", "qpoases", self._sparsity, {"printLevel": "none", "error_on_fail": False})

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, int, bool]:
        c, dx0 = self.cond, x - self.mpc.x_eq
        shift = c.E @ dx0
        out = self.solver(g=c.f(dx0), lba=np.maximum(c.g_lo - shift, -BIG), uba=np.minimum(c.g_hi - shift, BIG), **self.data)
        U = np.asarray(out["x"]).ravel()
        self.last_U = U
        stats = self.solver.stats()
        return self.mpc.u_eq + U[: self.mpc.n_inputs], int(stats.get("iter_count", -1)), bool(stats["success"])


# ---------------------------------------------------------------- sparse: HPIPM and Ipopt
def _stagewise(mpc: LinearMPC):
    """Sparse QP in HPIPM's order ``w = [x_0, u_0, x_1, u_1, ..., x_N]``: H (½wᵀHw = J/2), dynamics A, bounds."""
    Ad, Bd, N = mpc.Ad, mpc.Bd, mpc.horizon
    n, m = Bd.shape
    nv = (N + 1) * n + N * m
    H, A = np.zeros((nv, nv)), np.zeros((N * n, nv))
    for k in range(N):
        o = k * (n + m)
        H[o : o + n, o : o + n] = mpc.Q
        H[o + n : o + n + m, o + n : o + n + m] = mpc.R
        H[o : o + n, o + n : o + n + m] = mpc.N
        H[o + n : o + n + m, o : o + n] = mpc.N.T
        A[k * n : (k + 1) * n, o : o + n] = Ad
        A[k * n : (k + 1) * n, o + n : o + n + m] = Bd
        A[k * n : (k + 1) * n, o + n + m : o + 2 * n + m] = -np.eye(n)
    H[-n:, -n:] = mpc.terminal_cost
    lo, hi = np.full(nv, -np.inf), np.full(nv, np.inf)
    for k in range(N):
        o = k * (n + m)
        lo[o + n : o + n + m], hi[o + n : o + n + m] = mpc.u_min - mpc.u_eq, mpc.u_max - mpc.u_eq
        lo[o + n + m : o + 2 * n + m] = mpc.x_min - mpc.x_eq
        hi[o + n + m : o + 2 * n + m] = mpc.x_max - mpc.x_eq
    return H, A, lo, hi


class HpipmSparse:
    """The sparse OCP-structured QP by CasADi's ``hpipm`` conic (stage structure given; interior point).

    Mode ``speed_abs`` (absolute residual tolerances): in the modes ``speed``, ``balance`` and ``robust`` HPIPM
    ran into its iteration limit on every step of the tether model (at the exact answer to 1e-10).
    """

    name = "HPIPM (sparse, CasADi)"

    def __init__(self, mpc: LinearMPC, mode: str = "speed_abs") -> None:
        self.mpc = mpc
        N, n, m = mpc.horizon, mpc.n_states, mpc.n_inputs
        H, A, self.lo, self.hi = _stagewise(mpc)
        Hd, Ad = ca.DM(sp.csc_matrix(H)), ca.DM(sp.csc_matrix(A))  # structural zeros dropped
        opts = {"N": N, "nx": [n] * (N + 1), "nu": [m] * N + [0], "ng": [0] * (N + 1), "error_on_fail": False,
                "hpipm": {"mode": mode, "iter_max": 100}}
        with _quiet():
            self.solver = ca.conic("qp", "hpipm", {"h": Hd.sparsity(), "a": Ad.sparsity()}, opts)
        self.data = dict(h=Hd, a=Ad, g=ca.DM.zeros(H.shape[0]), lba=ca.DM.zeros(A.shape[0]), uba=ca.DM.zeros(A.shape[0]))
        self.u0 = slice(n, n + m)

    def reset(self) -> None:
        """Nothing to forget: the interior-point method starts from its own initial point every solve."""

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, int, bool]:
        n, dx0 = self.mpc.n_states, x - self.mpc.x_eq
        lo, hi = self.lo.copy(), self.hi.copy()
        lo[:n] = hi[:n] = dx0  # the measured state
        w = np.asarray(self.solver(lbx=lo, ubx=hi, **self.data)["x"]).ravel()  # CasADi drops the infinite bounds
        stats = self.solver.stats()
        return self.mpc.u_eq + w[self.u0], int(stats.get("iter_count", -1)), bool(stats["success"])


class IpoptQP:
    """The MPC's sparse QP written with CasADi and solved by Ipopt, warm-started from the previous solution.

    Ipopt is told the problem is a QP (constant Hessian and Jacobians) and warm-started from the previous
    primal-dual solution with small bound pushes; default tolerance 1e-8.
    """

    name = "Ipopt (sparse, CasADi)"

    def __init__(self, mpc: LinearMPC, tol: float = 1e-8) -> None:
        H, A, lo, hi = _stagewise(mpc)
        n = mpc.n_states
        w, x0 = ca.SX.sym("w", H.shape[0]), ca.SX.sym("x0", n)
        J = 0.5 * ca.bilin(ca.DM(H), w)
        g = ca.vertcat(w[:n] - x0, ca.DM(A) @ w)
        opts = {"print_time": False, "ipopt": {
            "print_level": 0, "sb": "yes", "hessian_constant": "yes", "jac_c_constant": "yes", "jac_d_constant": "yes",
            "warm_start_init_point": "yes", "warm_start_bound_push": 1e-9, "warm_start_mult_bound_push": 1e-9,
            "mu_init": 1e-4, "tol": tol,
        }}
        self.solver = ca.nlpsol("mpc_qp", "ipopt", {"x": w, "p": x0, "f": J, "g": g}, opts)
        lo[:n], hi[:n] = -np.inf, np.inf  # the measured state enters through the equality rows
        self.lbx, self.ubx, self.n_g = lo, hi, g.shape[0]
        self.mpc, self.warm = mpc, None

    def reset(self) -> None:
        """Forget the warm start."""
        self.warm = None

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, int, bool]:
        mpc = self.mpc
        args = dict(p=x - mpc.x_eq, lbx=self.lbx, ubx=self.ubx, lbg=np.zeros(self.n_g), ubg=np.zeros(self.n_g))
        if self.warm is not None:
            args.update(self.warm)
        sol = self.solver(**args)
        self.warm = dict(x0=sol["x"], lam_x0=sol["lam_x"], lam_g0=sol["lam_g"])
        n, m = mpc.n_states, mpc.n_inputs
        du = np.asarray(sol["x"]).ravel()[n : n + m]
        stats = self.solver.stats()
        return mpc.u_eq + du, int(stats["iter_count"]), bool(stats["success"])
