"""The sparse OSQP problems of :class:`~tether_ocp.mpc.LinearMPC` and their receding-horizon warm start.

In: the validated discrete model ``(A_d, B_d)``, stage and terminal weights, the horizon, the
operating point, absolute bounds and OSQP tolerances (numpy). Out: the OSQP settings
(:func:`osqp_settings`), the terminal weight (:func:`terminal_weight`), :class:`QPData` holding the
factorized OSQP problem without the state-bound rows (and the one with them, when there are state
bounds), the indices that test a plan against the state bounds, and :class:`ShiftedStart`, the
last solution advanced one stage as the next primal-dual starting point.

Private to the package: :class:`~tether_ocp.mpc.LinearMPC` is the public interface, and its module
docstring states the QP. Only the documented public methods of :class:`osqp.OSQP` are used
(``setup``, ``update``, ``warm_start``, ``solve``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import osqp
import scipy.linalg
import scipy.sparse as sp

from .errors import ControlDesignError, ParameterError
from .validation import as_bool, as_float, as_int, as_matrix, check_symmetric_psd

__all__ = ["QP", "QPData", "ShiftedStart", "check_osqp_options", "osqp_settings", "terminal_weight", "build_qp"]

# OSQP settings that differ from its defaults, besides the tolerances (bench/mpc.py measures them):
# - check_termination: OSQP checks its termination criteria every this many ADMM iterations. Its
#   default, 25, would be the floor of every warm-started solve; a check costs about as much as an
#   iteration (residual and objective evaluation), so for the ~8 iterations a shifted warm start
#   needs on the tether model, checking every k costs about I + k/2 + I/k iterations' worth:
#   smallest near k = sqrt(2 I) = 4.
# - check_dualgap: OSQP 1.x added a duality-gap test to the primal and dual residual tests of
#   OSQP 0.6 (on by default). Off: the residual tests alone, at the tight default tolerance, keep
#   the applied input within 1 % of its bound range of the exact QP solution (bench) and a
#   warm-started step stops about 2 iterations earlier.
# - adaptive_rho_interval: rho is adapted every 50 iterations, set explicitly. It is OSQP 1.x's
#   default, but an interval of 0 (OSQP 0.6's default) adapts rho after a fraction of the *measured*
#   setup time, which makes the iterates, and so the results, depend on the machine's load. A
#   warm-started step rarely reaches 50, so rho (and the KKT factorization) change only in the long
#   solves that need it.
_CHECK_TERMINATION = 4
_CHECK_DUALGAP = False
_ADAPTIVE_RHO_INTERVAL = 50
_OSQP_SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)


def osqp_settings(eps_abs: float, eps_rel: float, polish: bool, max_iter: int) -> dict:
    """The OSQP settings of every MPC problem (see the comment above this function).

    Parameters
    ----------
    eps_abs, eps_rel : float
        Absolute and relative termination tolerances (of the unscaled residuals).
    polish : bool
        Polish the ADMM solution.
    max_iter : int
        Iteration limit per solve.

    Returns
    -------
    dict
        Keyword arguments of :meth:`osqp.OSQP.setup`.
    """
    settings = dict(eps_abs=eps_abs, eps_rel=eps_rel, polishing=bool(polish), max_iter=max_iter,
                    warm_starting=True, verbose=False, check_termination=_CHECK_TERMINATION,
                    adaptive_rho_interval=_ADAPTIVE_RHO_INTERVAL)
    if "check_dualgap" in vars(osqp.OSQP().ext.OSQPSettings):  # OSQP >= 1.0 has it; be safe
        settings["check_dualgap"] = _CHECK_DUALGAP
    return settings


def check_osqp_options(eps_abs: float, eps_rel: float, polish: bool, max_iter: int) -> dict:
    """The OSQP settings of LinearMPC's validated tolerances, polishing flag and iteration limit.

    Parameters
    ----------
    eps_abs, eps_rel : float
        Absolute (state and input units) and relative (dimensionless) tolerances, >= 0, not both 0.
    polish : bool
        Polish the ADMM solution.
    max_iter : int
        Iteration limit per solve, >= 1 (also DAQP's).

    Returns
    -------
    dict
        From :func:`osqp_settings`.
    """
    eps_abs = as_float("eps_abs", eps_abs, nonnegative=True)
    eps_rel = as_float("eps_rel", eps_rel, nonnegative=True)
    if eps_abs == 0 and eps_rel == 0:
        raise ParameterError("`eps_abs` and `eps_rel` must not both be 0.")
    return osqp_settings(eps_abs, eps_rel, as_bool("polish", polish), as_int("max_iter", max_iter, minimum=1))


class QP:
    """One OSQP problem of the MPC, set up (and factorized) once; per solve only q, l, u change.

    Parameters
    ----------
    H : scipy.sparse.csc_matrix
        Upper triangle of the objective Hessian.
    q0 : ndarray
        Initial linear cost (never mutated: the object OSQP holds, passed again only when changed).
    A : scipy.sparse.csc_matrix
        Constraint matrix; its first ``(N + 1) n`` rows are the initial-state and dynamics rows.
    l, u : ndarray
        Constraint bounds (±inf for none; clamped to ``±OSQP_INFTY`` once here).
    input_rows, state_rows : tuple of int
        ``(offset, width)`` of the stage-major dual blocks of the input-bound rows (stages
        k = 0..N-1) and state-bound rows (k = 1..N), width 0 when absent.
    settings : dict
        From :func:`osqp_settings`.

    Notes
    -----
    Only OSQP's public methods are called per solve: ``update`` (the initial-state rows of
    ``l, u`` always, ``q`` only when it differs from what OSQP holds), ``warm_start`` and
    ``solve(raise_error=False)``. ``l, u`` are preallocated and rewritten in place.
    """

    def __init__(self, H: sp.csc_matrix, q0: np.ndarray, A: sp.csc_matrix, l: np.ndarray, u: np.ndarray,
                 input_rows: tuple[int, int], state_rows: tuple[int, int], settings: dict) -> None:
        self.solver = osqp.OSQP()
        big = float(self.solver.constant("OSQP_INFTY"))
        self.l, self.u, self.n_rows = np.maximum(l, -big), np.minimum(u, big), A.shape[0]
        self.input_rows, self.state_rows = input_rows, state_rows
        self.n_vars = H.shape[0]
        self.solver.setup(H, q0, A, self.l, self.u, **settings)
        self._q_sent = q0  # the q OSQP holds: passed on only when it changes
        self.last: tuple[np.ndarray, np.ndarray] | None = None  # last successful (x, y)
        self.warm_x, self.warm_y = np.zeros(self.n_vars), np.zeros(self.n_rows)  # buffers of the shifted guess
        self.shift_views: tuple | None = None  # set by ShiftedStart on first use
        self._rows0: tuple[int, np.ndarray, np.ndarray] | None = None  # (n, l[:n], u[:n]) of the initial-state rows

    def zeros(self) -> tuple[np.ndarray, np.ndarray]:
        """A zero primal-dual point ``(x, y)``."""
        return np.zeros(self.n_vars), np.zeros(self.n_rows)

    def cold_start(self) -> None:
        """Forget the last solution and start the next solve from zero."""
        self.last = None
        self.solver.warm_start(*self.zeros())

    def solve(self, dx0: np.ndarray, q: np.ndarray, warm: tuple[np.ndarray, np.ndarray] | None):
        """Set the initial state and linear cost, warm-start, solve.

        Parameters
        ----------
        dx0 : ndarray, shape (n,)
            Initial state deviation ``x − x_eq`` (SI units of the states).
        q : ndarray
            Linear cost of this solve.
        warm : tuple of ndarray, optional
            Primal-dual starting point; None keeps OSQP's own (its last iterate).

        Returns
        -------
        tuple
            ``(x, y, info, solved)``: the primal and dual solution (fresh arrays; None unless
            solved) and OSQP's info (``iter``, ``status``, ``obj_val``, ...).
        """
        rows0 = self._rows0
        if rows0 is None or rows0[0] != dx0.size:
            rows0 = self._rows0 = (dx0.size, self.l[: dx0.size], self.u[: dx0.size])
        np.negative(dx0, out=rows0[1])
        rows0[2][:] = rows0[1]
        solver = self.solver
        if q is not self._q_sent and not np.array_equal(q, self._q_sent):
            self._q_sent = q  # never mutated: a fresh array of LinearMPC._q_vector or its zeros
            solver.update(q=q, l=self.l, u=self.u)
        else:
            solver.update(l=self.l, u=self.u)
        if warm is not None:
            solver.warm_start(x=warm[0], y=warm[1])
        res = solver.solve(raise_error=False)
        info = res.info
        ok = info.status_val == _OSQP_SOLVED
        if ok:  # res.x, res.y are fresh copies out of the solver (not views of its workspace)
            x, y = res.x, res.y
            self.last = (x, y)
        else:  # do not warm-start the next sample from a diverged or infeasible iterate
            x = y = None
            self.cold_start()
        return x, y, info, ok


def terminal_weight(terminal: Any, Ad: np.ndarray, Bd: np.ndarray, Q: np.ndarray, R: np.ndarray, Nx: np.ndarray) -> np.ndarray:
    """The terminal weight ``P`` of the MPC.

    Parameters
    ----------
    terminal : "riccati" or array_like, shape (n, n)
        ``"riccati"``: the stabilizing solution of the discrete algebraic Riccati equation of
        ``(A_d, B_d, Q, R, N)``; else a symmetric positive semidefinite matrix (1/state unit²).
    Ad, Bd : ndarray
        Discrete model.
    Q, R, Nx : ndarray
        Stage state, input and cross weights.

    Returns
    -------
    ndarray, shape (n, n)
        Symmetric ``P``.
    """
    n = Ad.shape[0]
    if not isinstance(terminal, str):
        return check_symmetric_psd("terminal", as_matrix("terminal", terminal, (n, n)))
    if terminal != "riccati":
        raise ParameterError(f"`terminal` must be 'riccati' or an (n, n) matrix; got {terminal!r}.")
    try:
        P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R, s=Nx)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ControlDesignError(
            "`terminal`='riccati' needs a stabilizing solution of the discrete Riccati equation "
            f"(A_d, B_d stabilizable, no unobservable mode of (A_d, Q) on the unit circle); scipy: {exc}. "
            "Hint: pass a terminal matrix."
        ) from exc
    return 0.5 * (P + P.T)


@dataclass
class QPData:
    """The assembled problems of one MPC (the result of :func:`build_qp`).

    Attributes
    ----------
    relaxed : QP
        The problem without the state-bound rows.
    full : QP or None
        The problem with them (None without state bounds).
    bounded : ndarray of int
        Indices of the bounded states at k = 1..N in the primal vector.
    bounded_lo, bounded_hi : ndarray or None
        Their deviation bounds widened by ``eps_abs`` (state units; None when all infinite).
    input_index : ndarray of int
        The bounded inputs.
    q_zero : ndarray
        The read-only linear cost without references.
    """

    relaxed: QP
    full: QP | None
    bounded: np.ndarray
    bounded_lo: np.ndarray | None
    bounded_hi: np.ndarray | None
    input_index: np.ndarray
    q_zero: np.ndarray


def _hessian(Q, R, Nx, P, horizon: int, cross: bool) -> sp.csc_matrix:
    """Upper triangle of H for z = [δx_0..δx_N, δu_0..δu_{N-1}] (½ zᵀH z = J/2 without linear terms)."""
    H = sp.block_diag([sp.kron(sp.eye(horizon), Q), P, sp.kron(sp.eye(horizon), R)], format="csc")
    if cross:
        c = sp.kron(sp.vstack([sp.eye(horizon), sp.csc_matrix((1, horizon))]), Nx)  # (nx, nu)
        H = (H + sp.bmat([[None, c], [c.T, None]])).tocsc()
    return sp.triu(H, format="csc")


def build_qp(Ad, Bd, Q, R, Nx, P, horizon: int, x_eq, u_eq, u_bounds, x_bounds, *, cross: bool,
             settings: dict) -> QPData:
    """Assemble and set up the MPC's OSQP problems (the QP of the :mod:`tether_ocp.mpc` docstring).

    Parameters
    ----------
    Ad, Bd : ndarray
        Discrete model.
    Q, R, Nx, P : ndarray
        Stage state, input and cross weights, terminal weight.
    horizon : int
        Number of moves N.
    x_eq, u_eq : ndarray
        Operating point (absolute, SI units).
    u_bounds, x_bounds : tuple of ndarray
        Absolute ``(lo, hi)`` of the inputs and states (±inf for none).
    cross : bool
        Whether the cross weight enters the Hessian (given by the caller).
    settings : dict
        From :func:`osqp_settings`.

    Returns
    -------
    QPData
    """
    n, m = Bd.shape
    nx, nu = (horizon + 1) * n, horizon * m
    H = _hessian(Q, R, Nx, P, horizon, cross)
    rows = [sp.hstack([  # δx_0 = x − x_eq (bounds set per step), δx_{k+1} = A_d δx_k + B_d δu_k
        sp.kron(sp.eye(horizon + 1), -sp.eye(n)) + sp.kron(sp.eye(horizon + 1, k=-1), Ad),
        sp.kron(sp.vstack([sp.csc_matrix((1, horizon)), sp.eye(horizon)]), Bd),
    ])]
    lo, hi = [np.zeros(nx)], [np.zeros(nx)]
    (u_lo, u_hi), (x_lo, x_hi) = u_bounds, x_bounds
    ui = np.flatnonzero(np.isfinite(u_lo) | np.isfinite(u_hi))
    if ui.size:
        rows.append(sp.hstack([sp.csc_matrix((horizon * ui.size, nx)), sp.kron(sp.eye(horizon), sp.eye(m, format="csr")[ui])]))
        lo.append(np.tile(u_lo[ui] - u_eq[ui], horizon))
        hi.append(np.tile(u_hi[ui] - u_eq[ui], horizon))
    input_rows = (nx, ui.size)
    q_zero = np.zeros(nx + nu)  # q without references
    q_zero.flags.writeable = False
    relaxed = QP(H, q_zero, sp.vstack(rows, format="csc"), np.concatenate(lo), np.concatenate(hi), input_rows, (0, 0), settings)
    full = None
    xi = np.flatnonzero(np.isfinite(x_lo) | np.isfinite(x_hi))
    if xi.size:  # the same QP with the state-bound rows appended (k = 1..N)
        sel = sp.kron(sp.hstack([sp.csc_matrix((horizon, 1)), sp.eye(horizon)]), sp.eye(n, format="csr")[xi])
        rows.append(sp.hstack([sel, sp.csc_matrix((horizon * xi.size, nu))]))
        lo.append(np.tile(x_lo[xi] - x_eq[xi], horizon))
        hi.append(np.tile(x_hi[xi] - x_eq[xi], horizon))
        full = QP(H, q_zero, sp.vstack(rows, format="csc"), np.concatenate(lo), np.concatenate(hi), input_rows,
                  (relaxed.n_rows, xi.size), settings)
    # flat indices into z of the bounded states at k = 1..N, and their deviation bounds ± eps_abs
    eps_abs = settings["eps_abs"]
    bounded = (np.arange(1, horizon + 1)[:, None] * n + xi[None, :]).ravel()
    b_lo = np.tile(x_lo[xi] - x_eq[xi], horizon) - eps_abs
    b_hi = np.tile(x_hi[xi] - x_eq[xi], horizon) + eps_abs
    return QPData(relaxed, full, bounded, b_lo if np.isfinite(b_lo).any() else None,  # one-sided: skip the vacuous side
                  b_hi if np.isfinite(b_hi).any() else None, ui, q_zero)


class ShiftedStart:
    """The last solution of a :class:`QP` advanced one stage, as a primal-dual warm start.

    Stages 1..N become 0..N-1; the appended move is ``δu_N = −K δx_N`` (clipped to the input
    bounds), the appended state its successor, and the appended multipliers satisfy the
    stationarity conditions of that last stage for the linear cost `q` of this solve:
    dynamics ``y = P x_{N+1} + q_N`` and input bounds ``−(R δu + Nᵀδx_N + q_u + B_dᵀy)``
    (zero unless the move was clipped), state bounds zero. For the nominal model and an
    unclipped tail move this is the exact optimum of the shifted QP (principle of optimality
    with the Riccati terminal cost), so ADMM stops at its first termination check.

    Parameters
    ----------
    Ad, Bd : ndarray
        Discrete model.
    R, Nx, P : ndarray
        Stage input and cross weights, terminal weight.
    horizon : int
        Number of moves N.
    du_bounds : tuple of ndarray
        Deviation bounds ``(u_min − u_eq, u_max − u_eq)`` of the inputs.
    input_index : ndarray of int
        The bounded inputs (the input-bound rows of each stage).
    q_zero : ndarray
        The linear cost without references (identity-compared: no reference terms to add).
    """

    def __init__(self, Ad, Bd, R, Nx, P, horizon: int, du_bounds, input_index, q_zero) -> None:
        # the move appended: the one-step optimum for the terminal cost, δu = −K δx_N with
        # K = (R + B_dᵀP B_d)⁻¹(B_dᵀP A_d + Nᵀ) (the LQR gain when P is Riccati's)
        G = R + Bd.T @ P @ Bd
        self.gain = -np.linalg.solve(G, Bd.T @ P @ Ad + Nx.T)  # −K
        self._G = G  # the multipliers of a clipped move are −(G (δu − δu_unclipped) + B_dᵀq_N + q_u)
        self._next = (np.vstack([Ad, P @ Ad]), np.vstack([Bd, P @ Bd]))  # (x_{N+1}, P x_{N+1}) of (δx_N, δu)
        self._closed = self._next[0] + self._next[1] @ self.gain  # the same for δu = −K δx_N
        self._BdT = Bd.T
        self._du_lo, self._du_hi = du_bounds
        self._ui, self._q_zero = input_index, q_zero
        self.n, self.m, self.horizon = Bd.shape[0], Bd.shape[1], horizon

    def _views(self, qp: QP) -> tuple:
        """Views into `qp`'s warm-start buffers and source slices of a solution (built once per problem)."""
        n, m, N = self.n, self.m, self.horizon
        nx = (N + 1) * n
        e = nx - n  # offset of δx_N in z (and of the last dynamics multipliers in y)
        zs, ys = qp.warm_x, qp.warm_y
        blocks = []  # (destination of the shifted stages, source slice, destination of the last stage) per dual block
        for o, w in (qp.input_rows, qp.state_rows):
            blocks.append((ys[o : o + (N - 1) * w], slice(o + w, o + N * w), ys[o + (N - 1) * w : o + N * w]) if w else None)
        v = (zs[:e], zs[nx : nx + (N - 1) * m], ys[:e], zs[e:nx], zs[-m:], ys[e:nx],
             slice(n, nx), slice(nx + m, None), slice(e, nx), blocks[0], blocks[1])
        qp.shift_views = v
        return v

    def __call__(self, qp: QP, q: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The shifted ``(x, y)`` of `qp`'s last solution for the linear cost `q` (None if none).

        Parameters
        ----------
        qp : QP
            The problem whose last solution is shifted (its buffers are filled and returned).
        q : ndarray
            Linear cost of the coming solve.

        Returns
        -------
        tuple of ndarray or None
        """
        if qp.last is None:
            return None
        z, y = qp.last
        zx, zu, yx, zxN, zuN, yxN, stages, moves, last, inputs, states = qp.shift_views or self._views(qp)
        n = self.n
        zx[:] = z[stages]  # stages 1..N -> 0..N-1; the new last stage is set below
        zu[:] = z[moves]
        yx[:] = y[stages]
        xN = z[last]
        v = self.gain @ xN  # the unclipped move −K δx_N
        du = np.minimum(np.maximum(v, self._du_lo), self._du_hi)
        clipped = not (du == v).all()
        if clipped:
            Wx, Wu = self._next
            nxt = Wx @ xN + Wu @ du  # [x_{N+1}; P x_{N+1}]
        else:
            nxt = self._closed @ xN
        zxN[:] = nxt[:n]
        zuN[:] = du
        yxN[:] = nxt[n:]
        referenced = q is not self._q_zero
        if referenced:
            yxN += q[last]
        if inputs is not None:
            shifted, source, tail = inputs
            shifted[:] = y[source]
            if clipped or referenced:
                g = self._G @ (du - v)  # R δu + Nᵀδx_N + B_dᵀP x_{N+1}, zero for an unclipped move
                if referenced:
                    g += self._BdT @ q[last] + q[-self.m :]
                tail[:] = -g[self._ui]
            else:
                tail.fill(0.0)
        if states is not None:
            shifted, source, tail = states
            shifted[:] = y[source]
            tail.fill(0.0)
        return qp.warm_x, qp.warm_y
