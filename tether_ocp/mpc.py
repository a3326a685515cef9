"""Linear MPC with OSQP on the zero-order-hold discretization of a linear model.

In: a continuous linear model ``ẋ = A x + B u`` about an operating point ``(x_eq, u_eq)``, stage
weights, a sample time, a horizon and bounds on the *absolute* inputs and states. Out: a stateful
controller :class:`LinearMPC` whose :meth:`~LinearMPC.step` returns an :class:`MPCStep` (first move,
status, plan) and whose ``__call__(t, x)`` plugs into the nonlinear closed-loop simulation.

The discretization helpers are pure functions: :func:`discretize_zoh` (exact zero-order hold via
the augmented matrix exponential) and :func:`discretize_cost` (the exactly sampled quadratic cost,
Van Loan 1978), so that an MPC with ``Q, R, N = discretize_cost(...)`` minimizes the same integral
cost as the continuous LQR for piecewise-constant inputs.

The QP is the sparse OSQP form with the deviations ``δx_0..δx_N, δu_0..δu_{N-1}`` as variables,

    minimize    Σ_k (δx_k − r_k)ᵀQ(δx_k − r_k) + 2(δx_k − r_k)ᵀN(δu_k − s_k) + (δu_k − s_k)ᵀR(δu_k − s_k)
                + (δx_N − r_N)ᵀP(δx_N − r_N)
    subject to  δx_0 = x − x_eq,   δx_{k+1} = A_d δx_k + B_d δu_k,
                u_min ≤ u_eq + δu_k ≤ u_max   (k = 0..N−1),
                x_min ≤ x_eq + δx_k ≤ x_max   (k = 1..N; the measured δx_0 is not constrained),

built and factorized once in the constructor. A step changes only the vectors ``l, u`` (the
initial state) and ``q`` (the references), and OSQP warm-starts from the previous solution
advanced one stage. State bounds are handled lazily: the QP without their rows is solved first,
and the QP with them (also set up once) only when that plan violates them (see
:class:`LinearMPC`).

References: C. F. Van Loan, "Computing integrals involving the matrix exponential", IEEE TAC 23(3),
1978; B. Stellato et al., "OSQP: an operator splitting solver for quadratic programs", Math. Prog.
Comp. 12, 2020 (the MPC example of the OSQP documentation uses the same sparse form).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import osqp
import scipy.linalg
import scipy.sparse as sp
from numpy.typing import ArrayLike

from ._checks import as_matrix, check_finite, check_square, check_symmetric_pd, check_symmetric_psd
from .errors import ControlDesignError, ParameterError, ShapeError

__all__ = ["discretize_zoh", "discretize_cost", "MPCStep", "LinearMPC"]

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
# adaptive_rho stays on with OSQP 1.x's interval of 50 iterations: a warm-started step rarely
# reaches 50, so rho (and the KKT factorization) change only in the long solves that need it.
_CHECK_TERMINATION = 4
_CHECK_DUALGAP = False
_OSQP_SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)

Reference = Callable[[float], tuple[ArrayLike | None, ArrayLike | None]]


# ---------------------------------------------------------------- argument checks
def _check_ab(A: ArrayLike, B: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    A = check_square("A", as_matrix("A", A))
    n = A.shape[0]
    try:
        B = np.asarray(B, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"`B` must be a real 2-D array; got {type(B).__name__}.") from exc
    if B.ndim == 1 and n == B.shape[0]:
        B = B.reshape(n, 1)
    B = as_matrix("B", B, (n, None))
    return A, B


def _check_dt(dt: float) -> float:
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)):
        raise ParameterError(f"`dt` must be a positive finite number of seconds; got {dt!r}.")
    if not (math.isfinite(dt) and dt > 0):
        raise ParameterError(f"`dt` must be a positive finite number of seconds; got {dt!r}.")
    return float(dt)


def _check_vector(name: str, v: ArrayLike, n: int, *, allow_inf: bool = False) -> np.ndarray:
    """A length-`n` float vector (a scalar is broadcast); NaN always rejected, ±inf only if allowed."""
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"`{name}` must be a real array of shape ({n},); got {type(v).__name__}.") from exc
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise ShapeError(f"`{name}` must have shape ({n},); got shape {a.shape}.")
    if allow_inf:
        if np.any(np.isnan(a)):
            raise ParameterError(f"`{name}` must not hold NaN (use ±inf for no bound); NaN at index {int(np.argmax(np.isnan(a)))}.")
    else:
        check_finite(name, a)
    return a


def _check_bounds(lo_name: str, lo, hi_name: str, hi, eq_name: str, eq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = eq.shape[0]
    lo = np.full(n, -np.inf) if lo is None else _check_vector(lo_name, lo, n, allow_inf=True)
    hi = np.full(n, np.inf) if hi is None else _check_vector(hi_name, hi, n, allow_inf=True)
    if np.any(lo == np.inf) or np.any(hi == -np.inf):
        raise ParameterError(f"`{lo_name}` may not be +inf and `{hi_name}` may not be -inf.")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise ParameterError(f"`{lo_name}` must be <= `{hi_name}` entrywise; got {lo[i]:.6g} > {hi[i]:.6g} at index {i}.")
    bad = np.flatnonzero((eq < lo) | (eq > hi))
    if bad.size:
        i = int(bad[0])
        raise ParameterError(
            f"`{eq_name}` must lie within [`{lo_name}`, `{hi_name}`]; got {eq[i]:.6g} outside "
            f"[{lo[i]:.6g}, {hi[i]:.6g}] at index {i} (bounds are on absolute values, not deviations)."
        )
    return lo, hi


def _check_positive_int(name: str, v) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
        raise ParameterError(f"`{name}` must be an integer >= 1; got {v!r}.")
    return int(v)


def _check_tolerance(name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not (math.isfinite(v) and v >= 0):
        raise ParameterError(f"`{name}` must be a finite number >= 0; got {v!r}.")
    return float(v)


# ---------------------------------------------------------------- discretization
def discretize_zoh(A: ArrayLike, B: ArrayLike, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization of ``ẋ = A x + B u``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (1/s).
    B : array_like, shape (n, m)
        Input matrix.
    dt : float
        Sample time (s), > 0; ``u`` is held constant over each sample.

    Returns
    -------
    Ad : ndarray, shape (n, n)
        ``expm(A dt)``.
    Bd : ndarray, shape (n, m)
        ``∫_0^dt expm(A s) ds B``.

    Notes
    -----
    Both come from one exponential of the augmented matrix ``[[A, B], [0, 0]] dt``, which is exact
    also for singular ``A`` (no ``A⁻¹`` appears).
    """
    A, B = _check_ab(A, B)
    dt = _check_dt(dt)
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A * dt, B * dt
    E = scipy.linalg.expm(M)
    return E[:n, :n], E[:n, n:]


def discretize_cost(
    A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exactly sampled quadratic cost for a zero-order-hold input (Van Loan's method).

    For ``u(t) = u_k`` on ``[k dt, (k+1) dt)``, the integral ``∫ xᵀQ x + uᵀR u dt`` over one sample
    equals ``x_kᵀQd x_k + 2 x_kᵀNd u_k + u_kᵀRd u_k``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (1/s).
    B : array_like, shape (n, m)
        Input matrix.
    Q : array_like, shape (n, n)
        Continuous state weight, symmetric positive semidefinite.
    R : array_like, shape (m, m)
        Continuous input weight, symmetric positive definite.
    dt : float
        Sample time (s), > 0.

    Returns
    -------
    Qd : ndarray, shape (n, n)
    Rd : ndarray, shape (m, m)
    Nd : ndarray, shape (n, m)
        Pass them to :class:`LinearMPC` as ``Q=Qd, R=Rd, N=Nd`` to make the MPC cost the sampled
        continuous cost (the weights then carry a factor ``dt``).

    Notes
    -----
    With ``F = [[A, B], [0, 0]]`` and ``W = blkdiag(Q, R)``, the exponential of
    ``[[-Fᵀ, W], [0, F]] dt`` has blocks ``G12`` and ``G22 = expm(F dt)``, and
    ``∫_0^dt expm(Fᵀs) W expm(F s) ds = G22ᵀ G12`` (Van Loan 1978, Theorem 1).
    """
    A, B = _check_ab(A, B)
    n, m = B.shape
    Q = check_symmetric_psd("Q", as_matrix("Q", Q, (n, n)))
    R = check_symmetric_pd("R", as_matrix("R", R, (m, m)))
    dt = _check_dt(dt)
    k = n + m
    F = np.zeros((k, k))
    F[:n, :n], F[:n, n:] = A, B
    W = scipy.linalg.block_diag(Q, R)
    C = np.zeros((2 * k, 2 * k))
    C[:k, :k], C[:k, k:], C[k:, k:] = -F.T, W, F
    G = scipy.linalg.expm(C * dt)
    Wd = G[k:, k:].T @ G[:k, k:]
    Wd = 0.5 * (Wd + Wd.T)
    return Wd[:n, :n], Wd[n:, n:], Wd[:n, n:]


# ---------------------------------------------------------------- result of one step
@dataclass(frozen=True)
class MPCStep:
    """The outcome of one MPC sample.

    Attributes
    ----------
    u : ndarray, shape (m,)
        Absolute input to apply now. On success, the first move of the plan; otherwise the fallback
        (see :meth:`LinearMPC.step`).
    success : bool
        True only when OSQP reports ``"solved"``.
    status : str
        OSQP's status string (``"solved"``, ``"primal infeasible"``, ``"maximum iterations reached"``,
        ``"solved inaccurate"``, ...).
    iterations : int
        ADMM iterations of this solve.
    solve_time : float
        Wall-clock time of the whole :meth:`LinearMPC.step` call (s): vector updates, OSQP solve and
        unpacking.
    predicted_x : ndarray, shape (horizon + 1, n)
        Absolute predicted states ``x_0..x_N`` (``x_0`` is the measured state); NaN if not success.
    predicted_u : ndarray, shape (horizon, m)
        Absolute planned inputs ``u_0..u_{N-1}``; NaN if not success.
    cost : float
        The MPC objective of the plan (the formula in the module docstring, constant terms included);
        NaN if not success.
    state_constrained : bool
        True when the QP with the state-bound rows had to be solved (the QP without them gave a
        plan violating the state bounds, or failed); see :class:`LinearMPC` notes.
    """

    u: np.ndarray
    success: bool
    status: str
    iterations: int
    solve_time: float
    predicted_x: np.ndarray
    predicted_u: np.ndarray
    cost: float
    state_constrained: bool = False


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


class _QP:
    """One OSQP problem of the MPC, set up (and factorized) once; per solve only q, l, u change.

    `input_rows` and `state_rows` are ``(offset, width)`` of the stage-major dual blocks of the
    input-bound rows (stages k = 0..N-1) and state-bound rows (k = 1..N), width 0 when absent; the
    rows before them are the initial-state and dynamics rows (``(N + 1) n``).

    Per solve, the compiled solver object of the ``osqp`` package (``OSQP._solver``: the binding's
    ``update_data_vec``, ``warm_start``, ``solve``, ``info``, ``solution``) is called directly when
    it is there; the Python wrapper's ``update``/``solve`` around those same calls cost about a
    tenth of a horizon-20 step (bound clamping and copies, a result namespace built from every
    info field; ~25 us, measured). ``l, u`` are clamped to ``±OSQP_INFTY`` once here, as the
    wrapper would per call. Without that object (another ``osqp`` version), the public
    ``update``/``warm_start``/``solve`` are used: same results, slower. (The wrapper's cache for
    its derivative functions is not kept up to date on the direct path; they are not used here.)
    """

    def __init__(self, H: sp.csc_matrix, q0: np.ndarray, A: sp.csc_matrix, l: np.ndarray, u: np.ndarray,
                 input_rows: tuple[int, int], state_rows: tuple[int, int], settings: dict) -> None:
        self.solver = osqp.OSQP()
        big = float(self.solver.constant("OSQP_INFTY"))
        self.l, self.u, self.n_rows = np.maximum(l, -big), np.minimum(u, big), A.shape[0]
        self.input_rows, self.state_rows = input_rows, state_rows
        self.n_vars = H.shape[0]
        self.solver.setup(H, q0, A, self.l, self.u, **settings)
        ext = getattr(self.solver, "_solver", None)
        self.ext = ext if all(hasattr(ext, a) for a in ("update_data_vec", "warm_start", "solve", "info", "solution")) else None
        self._q_sent = q0  # the q OSQP holds: passed on only when it changes
        self.last: tuple[np.ndarray, np.ndarray] | None = None  # last successful (x, y)
        self.warm_x, self.warm_y = np.zeros(self.n_vars), np.zeros(self.n_rows)  # buffers of the shifted guess

    def zeros(self) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(self.n_vars), np.zeros(self.n_rows)

    def cold_start(self) -> None:
        self.last = None
        self.solver.warm_start(*self.zeros())

    def solve(self, dx0: np.ndarray, q: np.ndarray, warm: tuple[np.ndarray, np.ndarray] | None):
        """Set the initial state and linear cost, warm-start, solve.

        Returns ``(x, y, info, solved)``: the primal and dual solution (fresh arrays; None unless
        solved) and OSQP's info (``iter``, ``status``, ``obj_val``, ...; read it before the next solve).
        """
        n = dx0.size
        np.negative(dx0, out=self.l[:n])
        self.u[:n] = self.l[:n]
        new_q = None
        if q is not self._q_sent and not np.array_equal(q, self._q_sent):
            new_q = self._q_sent = q  # never mutated: a fresh array of LinearMPC._q_vector or its zeros
        ext = self.ext
        if ext is not None:
            ext.update_data_vec(q=new_q, l=self.l, u=self.u)
            if warm is not None:
                ext.warm_start(warm[0], warm[1])
            ext.solve()
            info = ext.info
            ok = int(info.status_val) == _OSQP_SOLVED
            x, y = (ext.solution.x, ext.solution.y) if ok else (None, None)  # the binding copies them out
        else:
            self.solver.update(l=self.l, u=self.u, **({} if new_q is None else {"q": new_q}))
            if warm is not None:
                self.solver.warm_start(x=warm[0], y=warm[1])
            res = self.solver.solve(raise_error=False)
            info = res.info
            ok = int(info.status_val) == _OSQP_SOLVED
            x, y = (np.array(res.x), np.array(res.y)) if ok else (None, None)
        if ok:
            self.last = (x, y)
        else:  # do not warm-start the next sample from a diverged or infeasible iterate
            self.cold_start()
        return x, y, info, ok


# ---------------------------------------------------------------- the controller
class LinearMPC:
    """Receding-horizon linear MPC on the ZOH discretization of ``ẋ = A x + B u``, solved by OSQP.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Continuous state matrix (1/s) of the model linearized about ``(x_eq, u_eq)``.
    B : array_like, shape (n, m)
        Continuous input matrix.
    Q : array_like, shape (n, n)
        Stage state weight per sample, symmetric positive semidefinite.
    R : array_like, shape (m, m)
        Stage input weight per sample, symmetric positive definite.
    dt : float
        Sample time (s); also exposed as :attr:`sample_time`.
    horizon : int
        Number of moves ``N`` >= 1.
    x_eq : array_like, shape (n,)
        Operating-point state (absolute, SI units).
    u_eq : array_like, shape (m,)
        Operating-point input (absolute).
    u_min, u_max : array_like, shape (m,) or scalar, optional
        Bounds on the absolute input ``u_eq + δu``; ±inf entries mean no bound. ``u_eq`` must lie
        within them.
    x_min, x_max : array_like, shape (n,) or scalar, optional
        Bounds on the absolute predicted states ``x_1..x_N`` (e.g. ``x_min = 0`` at the tether
        stretch indices ε_j and ``-inf`` elsewhere). ``x_eq`` must lie within them.
    N : array_like, shape (n, m), optional
        Stage cross weight (``2 xᵀN u``); ``[[Q, N], [Nᵀ, R]]`` must be positive semidefinite. Use
        ``Q, R, N = discretize_cost(A, B, Qc, Rc, dt)`` to sample a continuous cost exactly.
    terminal : "riccati" or array_like, shape (n, n)
        Terminal weight ``P``: the stabilizing solution of the discrete algebraic Riccati equation
        of ``(A_d, B_d, Q, R, N)`` (default), or a given symmetric positive semidefinite matrix.
    reference : callable, optional
        ``reference(t) -> (x_ref, u_ref)`` used by :meth:`__call__` (either may be None); see
        :meth:`step` for the accepted shapes. Default: regulate to ``(x_eq, u_eq)``.
    warm_start : {"shift", "previous"}
        Initial iterate of each solve after a successful one: the last primal-dual solution
        advanced one stage (the receding-horizon guess, default: drop stage 0, append the move
        ``−K δx_N`` of the terminal cost's one-step optimum, clipped to the input bounds, its
        successor state and the multipliers that make that last stage stationary; for the
        nominal model and an unclipped last move this is the exact optimum of the next QP), or
        the last solution as is (best when the same problem is solved again).
    eps_abs, eps_rel : float
        OSQP absolute and relative termination tolerances (unscaled residuals). The default 3e-5
        is tighter than OSQP's 1e-3: on the one-segment tether model with saturating inputs,
        1e-3 leaves the applied input up to ~5 % of its bound range away from the exact QP
        solution (worst at a cold start; ~8 % with OSQP 1.x's duality-gap test off, as here),
        3e-5 keeps it within 1 % for horizons 20 to 100 at a median of 8 warm-started
        iterations (``bench/mpc.py``). ``eps_abs`` also bounds the state-bound violation
        accepted from the QP without state rows.
    polish : bool
        Let OSQP polish the ADMM solution (an extra active-set KKT solve; accurate, slower).
    max_iter : int
        OSQP iteration limit per step.

    Attributes
    ----------
    sample_time : float
        ``dt`` (s): the simulation holds the input constant between calls.
    Ad, Bd : ndarray
        The ZOH discretization.
    terminal_cost : ndarray, shape (n, n)
        The terminal weight ``P`` in use.
    history : tuple of MPCStep
        Every step taken since construction or :meth:`reset`.

    Notes
    -----
    The QP (see the module docstring) is assembled and factorized once; a step updates only the
    vectors ``q, l, u`` and OSQP warm-starts from the previous primal-dual solution (shifted, see
    `warm_start`). OSQP itself may still refactorize inside a solve when its adaptive step size
    ``rho`` changes (at most every 50 iterations, so not in a typical warm-started step). It
    checks termination every 4 iterations (its default, 25, would be the floor of every
    warm-started solve) on the primal and dual residuals only (``check_dualgap`` off); see the
    settings comment at the top of this module.

    State bounds are handled lazily. Two OSQP problems are set up: the QP without the state-bound
    rows and the QP with them. Each step solves the first; if its plan satisfies the state bounds
    (to ``eps_abs``) it is also the solution of the full QP (a convex problem whose relaxation's
    optimum is feasible), otherwise the full QP is solved, warm-started from the relaxed solution.
    The reason is speed: on the one-segment tether model, the inactive rows ``ε_k ≥ 0`` (the
    stretch is ~1.7 km from zero) made ADMM hit its 4000-iteration limit on a fifth of the steps of
    a saturating run that needs 10-15 iterations per step without them. When a state bound is
    active, the full QP is needed and is much slower (hundreds of iterations; see the bench).

    A step that OSQP does not report as ``"solved"`` does not raise: :meth:`step` returns
    ``success=False`` with OSQP's status, NaN plans, and the fallback input ``u``: the move of the
    last successful plan for the current sample (the plan shifted by the number of samples since
    it was computed), or, when there is none left, ``u_eq`` clipped to the input bounds.

    Examples
    --------
    >>> mpc = LinearMPC(A, B, Q, R, dt=10.0, horizon=20, x_eq=x_eq, u_eq=u_eq,
    ...                 u_min=u_eq - 0.35, u_max=u_eq + 0.35, x_min=x_min)  # doctest: +SKIP
    >>> step = mpc.step(x)                                   # doctest: +SKIP
    >>> u = mpc(t, x)   # as a controller in the simulation  # doctest: +SKIP
    """

    def __init__(
        self,
        A: ArrayLike,
        B: ArrayLike,
        Q: ArrayLike,
        R: ArrayLike,
        *,
        dt: float,
        horizon: int,
        x_eq: ArrayLike,
        u_eq: ArrayLike,
        u_min: ArrayLike | None = None,
        u_max: ArrayLike | None = None,
        x_min: ArrayLike | None = None,
        x_max: ArrayLike | None = None,
        N: ArrayLike | None = None,
        terminal: Literal["riccati"] | ArrayLike = "riccati",
        reference: Reference | None = None,
        warm_start: Literal["shift", "previous"] = "shift",
        eps_abs: float = 3e-5,
        eps_rel: float = 3e-5,
        polish: bool = False,
        max_iter: int = 4000,
    ) -> None:
        # ---- validate
        A, B = _check_ab(A, B)
        n, m = B.shape
        Q = check_symmetric_psd("Q", as_matrix("Q", Q, (n, n)))
        R = check_symmetric_pd("R", as_matrix("R", R, (m, m)))
        Nx = np.zeros((n, m)) if N is None else as_matrix("N", N, (n, m))
        if N is not None:
            check_symmetric_psd("[[Q, N], [N^T, R]]", np.block([[Q, Nx], [Nx.T, R]]))
        dt = _check_dt(dt)
        horizon = _check_positive_int("horizon", horizon)
        x_eq = _check_vector("x_eq", x_eq, n)
        u_eq = _check_vector("u_eq", u_eq, m)
        u_lo, u_hi = _check_bounds("u_min", u_min, "u_max", u_max, "u_eq", u_eq)
        x_lo, x_hi = _check_bounds("x_min", x_min, "x_max", x_max, "x_eq", x_eq)
        if reference is not None and not callable(reference):
            raise ParameterError(f"`reference` must be a callable t -> (x_ref, u_ref) or None; got {type(reference).__name__}.")
        if warm_start not in ("shift", "previous"):
            raise ParameterError(f"`warm_start` must be 'shift' or 'previous'; got {warm_start!r}.")
        eps_abs = _check_tolerance("eps_abs", eps_abs)
        eps_rel = _check_tolerance("eps_rel", eps_rel)
        if eps_abs == 0 and eps_rel == 0:
            raise ParameterError("`eps_abs` and `eps_rel` must not both be 0.")
        if not isinstance(polish, (bool, np.bool_)):
            raise ParameterError(f"`polish` must be a bool; got {polish!r}.")
        max_iter = _check_positive_int("max_iter", max_iter)

        # ---- discretize, terminal weight
        Ad, Bd = discretize_zoh(A, B, dt)
        if isinstance(terminal, str):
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
            P = 0.5 * (P + P.T)
        else:
            P = check_symmetric_psd("terminal", check_square("terminal", as_matrix("terminal", terminal, (n, n))))

        self.sample_time: float = dt
        self.horizon: int = horizon
        self.n_states, self.n_inputs = n, m
        self.Ad, self.Bd = _readonly(Ad), _readonly(Bd)
        self.Q, self.R, self.N, self.terminal_cost = _readonly(Q), _readonly(R), _readonly(Nx), _readonly(P)
        self.x_eq, self.u_eq = _readonly(x_eq), _readonly(u_eq)
        self.u_min, self.u_max, self.x_min, self.x_max = map(_readonly, (u_lo, u_hi, x_lo, x_hi))
        self.reference = reference
        self.warm_start = warm_start

        # ---- the sparse QP: z = [δx_0..δx_N, δu_0..δu_{N-1}], objective ½ zᵀH z + qᵀz = J/2 + const
        nx, nu = (horizon + 1) * n, horizon * m
        self._nx, self._nu = nx, nu
        H = sp.block_diag([sp.kron(sp.eye(horizon), Q), P, sp.kron(sp.eye(horizon), R)], format="csc")
        if N is not None:
            cross = sp.kron(sp.vstack([sp.eye(horizon), sp.csc_matrix((1, horizon))]), Nx)  # (nx, nu)
            H = (H + sp.bmat([[None, cross], [cross.T, None]])).tocsc()
        H = sp.triu(H, format="csc")
        rows = [sp.hstack([  # δx_0 = x − x_eq (bounds set per step), δx_{k+1} = A_d δx_k + B_d δu_k
            sp.kron(sp.eye(horizon + 1), -sp.eye(n)) + sp.kron(sp.eye(horizon + 1, k=-1), Ad),
            sp.kron(sp.vstack([sp.csc_matrix((1, horizon)), sp.eye(horizon)]), Bd),
        ])]
        lo, hi = [np.zeros(nx)], [np.zeros(nx)]
        ui = np.flatnonzero(np.isfinite(u_lo) | np.isfinite(u_hi))
        if ui.size:
            rows.append(sp.hstack([sp.csc_matrix((horizon * ui.size, nx)), sp.kron(sp.eye(horizon), sp.eye(m, format="csr")[ui])]))
            lo.append(np.tile(u_lo[ui] - u_eq[ui], horizon))
            hi.append(np.tile(u_hi[ui] - u_eq[ui], horizon))
        settings = dict(eps_abs=eps_abs, eps_rel=eps_rel, polishing=bool(polish), max_iter=max_iter,
                        warm_starting=True, verbose=False, check_termination=_CHECK_TERMINATION)
        if "check_dualgap" in vars(osqp.OSQP().ext.OSQPSettings):  # OSQP >= 1.0 has it; be safe
            settings["check_dualgap"] = _CHECK_DUALGAP
        input_rows = (nx, ui.size)
        self._q_zero = np.zeros(nx + nu)  # q without references
        self._q_zero.flags.writeable = False
        self._relaxed = _QP(H, self._q_zero, sp.vstack(rows, format="csc"), np.concatenate(lo), np.concatenate(hi),
                            input_rows, (0, 0), settings)
        self._full: _QP | None = None
        xi = np.flatnonzero(np.isfinite(x_lo) | np.isfinite(x_hi))
        if xi.size:  # the same QP with the state-bound rows appended (k = 1..N)
            sel = sp.kron(sp.hstack([sp.csc_matrix((horizon, 1)), sp.eye(horizon)]), sp.eye(n, format="csr")[xi])
            rows.append(sp.hstack([sel, sp.csc_matrix((horizon * xi.size, nu))]))
            lo.append(np.tile(x_lo[xi] - x_eq[xi], horizon))
            hi.append(np.tile(x_hi[xi] - x_eq[xi], horizon))
            self._full = _QP(H, self._q_zero, sp.vstack(rows, format="csc"), np.concatenate(lo), np.concatenate(hi),
                             input_rows, (self._relaxed.n_rows, xi.size), settings)
        # flat indices into z of the bounded states at k = 1..N, and their deviation bounds ± eps_abs
        self._bounded = (np.arange(1, horizon + 1)[:, None] * n + xi[None, :]).ravel()
        self._bounded_lo = np.tile(x_lo[xi] - x_eq[xi], horizon) - eps_abs
        self._bounded_hi = np.tile(x_hi[xi] - x_eq[xi], horizon) + eps_abs
        if not np.isfinite(self._bounded_lo).any():  # one-sided bounds: skip the vacuous comparison
            self._bounded_lo = None
        if not np.isfinite(self._bounded_hi).any():
            self._bounded_hi = None
        # the move appended by the shifted warm start: the one-step optimum for the terminal cost,
        # δu = −K δx_N with K = (R + B_dᵀP B_d)⁻¹(B_dᵀP A_d + Nᵀ) (the LQR gain when P is Riccati's)
        G = R + Bd.T @ P @ Bd
        self._tail_gain = -np.linalg.solve(G, Bd.T @ P @ Ad + Nx.T)  # −K
        self._tail_G = G  # the multipliers of a clipped move are −(G (δu − δu_unclipped) + B_dᵀq_N + q_u)
        self._tail_next = (np.vstack([Ad, P @ Ad]), np.vstack([Bd, P @ Bd]))  # (x_{N+1}, P x_{N+1}) of (δx_N, δu)
        self._tail_closed = self._tail_next[0] + self._tail_next[1] @ self._tail_gain  # the same for δu = −K δx_N
        self._du_lo, self._du_hi = u_lo - u_eq, u_hi - u_eq
        self._ui = ui
        self.reset()

    # ------------------------------------------------------------ state of the receding horizon
    def reset(self) -> None:
        """Forget the history and the last plan, and cold-start the next solve."""
        self._history: list[MPCStep] = []
        self._times: list[float] = []
        self._plan_u: np.ndarray | None = None  # absolute inputs of the last successful plan
        self._plan_age = 0
        self._full_was_used = False
        for qp in (self._relaxed, self._full):
            if qp is not None:
                qp.cold_start()

    @property
    def history(self) -> tuple[MPCStep, ...]:
        """Every :class:`MPCStep` since construction or :meth:`reset`, oldest first."""
        return tuple(self._history)

    @property
    def history_times(self) -> np.ndarray:
        """Time (s) of each history entry as given to :meth:`__call__` (NaN for direct :meth:`step` calls)."""
        return np.array(self._times, dtype=float)

    # ------------------------------------------------------------ references → q
    def _q_vector(self, x_ref, u_ref) -> tuple[np.ndarray, float]:
        """Linear cost term q of the references and the constant c with J = 2 (½zᵀHz + qᵀz + c)."""
        n, m, N = self.n_states, self.n_inputs, self.horizon
        if x_ref is None and u_ref is None:
            return self._q_zero, 0.0
        r = np.zeros((N + 1, n))
        s = np.zeros((N, m))
        if x_ref is not None:
            a = np.asarray(x_ref, dtype=float)
            if a.shape not in ((n,), (N + 1, n)):
                raise ShapeError(f"`x_ref` must have shape ({n},) or ({N + 1}, {n}) (rows k = 0..horizon); got shape {a.shape}.")
            r[:] = check_finite("x_ref", a) - self.x_eq
        if u_ref is not None:
            a = np.asarray(u_ref, dtype=float)
            if a.shape not in ((m,), (N, m)):
                raise ShapeError(f"`u_ref` must have shape ({m},) or ({N}, {m}) (rows k = 0..horizon-1); got shape {a.shape}.")
            s[:] = check_finite("u_ref", a) - self.u_eq
        Qr = r[:N] @ self.Q + s @ self.N.T  # rows (Q r_k + N s_k)ᵀ
        Rs = s @ self.R + r[:N] @ self.N  # rows (R s_k + Nᵀ r_k)ᵀ
        Pr = r[N] @ self.terminal_cost
        c = 0.5 * (np.sum(Qr * r[:N]) + np.sum(Rs * s) + Pr @ r[N])  # ½ (rᵀQr + 2 rᵀNs + sᵀRs) summed
        return -np.concatenate([Qr.ravel(), Pr, Rs.ravel()]), float(c)

    # ------------------------------------------------------------ one sample
    def step(self, x: ArrayLike, x_ref: ArrayLike | None = None, u_ref: ArrayLike | None = None) -> MPCStep:
        """Solve the QP from the measured state `x` and return the first move.

        Parameters
        ----------
        x : array_like, shape (n,)
            Measured absolute state.
        x_ref : array_like, shape (n,) or (horizon + 1, n), optional
            Absolute state reference, constant or per stage ``k = 0..N``. Default ``x_eq``.
        u_ref : array_like, shape (m,) or (horizon, m), optional
            Absolute input reference, constant or per stage ``k = 0..N-1``. Default ``u_eq``.

        Returns
        -------
        MPCStep
            Also appended to :attr:`history`. If OSQP does not report ``"solved"`` (infeasible,
            iteration limit, inaccurate), ``success`` is False, the plans are NaN, and ``u`` is the
            fallback described in the class notes; nothing is raised.

        Raises
        ------
        ParameterError
            If `x`, `x_ref` or `u_ref` has the wrong shape or is not finite (bad input, not a
            solver failure).
        """
        t0 = time.perf_counter()
        n, m, N = self.n_states, self.n_inputs, self.horizon
        if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (n,):  # fast path of _check_vector
            dx0 = x - self.x_eq
            if not np.isfinite(dx0).all():
                _check_vector("x", x, n)  # raises
        else:
            dx0 = _check_vector("x", x, n) - self.x_eq
        q, c = self._q_vector(x_ref, u_ref)

        # ---- the QP without state-bound rows first; its solution is optimal if it respects them
        shift = self.warm_start == "shift"
        relaxed = self._relaxed
        x_opt, y_opt, info, ok = relaxed.solve(dx0, q, self._shifted(relaxed, q) if shift else None)
        iterations, state_constrained = int(info.iter), False
        if self._full is not None and not (ok and self._within_state_bounds(x_opt)):
            full = self._full
            if self._full_was_used and full.last is not None:
                warm = self._shifted(full, q) if shift else None
            elif ok:  # start from the relaxed solution, state-bound multipliers zero
                warm = (x_opt, np.concatenate([y_opt, np.zeros(full.n_rows - relaxed.n_rows)]))
            else:
                warm = full.zeros()
            x_opt, y_opt, info, ok = full.solve(dx0, q, warm)
            iterations += int(info.iter)
            state_constrained = True
        self._full_was_used = state_constrained and ok
        status = str(info.status)

        if ok:
            pred_x = x_opt[: self._nx].reshape(N + 1, n) + self.x_eq
            pred_u = x_opt[self._nx :].reshape(N, m) + self.u_eq
            np.maximum(pred_u, self.u_min, out=pred_u)  # clipping removes only ADMM-tolerance overshoot
            np.minimum(pred_u, self.u_max, out=pred_u)
            u = pred_u[0].copy()
            cost = 2.0 * (float(info.obj_val) + c)
            self._plan_u, self._plan_age = pred_u, 0
        else:
            pred_x = np.full((N + 1, n), np.nan)
            pred_u = np.full((N, m), np.nan)
            cost = math.nan
            self._plan_age += 1
            if self._plan_u is not None and self._plan_age < N:
                u = self._plan_u[self._plan_age].copy()
            else:
                u = np.clip(self.u_eq, self.u_min, self.u_max)

        out = MPCStep(
            u=u, success=ok, status=status, iterations=iterations,
            solve_time=time.perf_counter() - t0, predicted_x=pred_x, predicted_u=pred_u, cost=cost,
            state_constrained=state_constrained,
        )
        self._history.append(out)
        self._times.append(math.nan)
        return out

    def _within_state_bounds(self, z: np.ndarray) -> bool:
        """Do the predicted x_1..x_N of `z` satisfy the state bounds (to `eps_abs`)?"""
        X = z[self._bounded]
        lo, hi = self._bounded_lo, self._bounded_hi
        return bool((lo is None or (X >= lo).all()) and (hi is None or (X <= hi).all()))

    def _shifted(self, qp: _QP, q: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The last solution of `qp` advanced one stage, as a primal-dual warm start (or None).

        Stages 1..N become 0..N-1; the appended move is ``δu_N = −K δx_N`` (clipped to the input
        bounds), the appended state its successor, and the appended multipliers satisfy the
        stationarity conditions of that last stage for the linear cost `q` of this solve:
        dynamics ``y = P x_{N+1} + q_N`` and input bounds ``−(R δu + Nᵀδx_N + q_u + B_dᵀy)``
        (zero unless the move was clipped), state bounds zero. For the nominal model and an
        unclipped tail move this is the exact optimum of the shifted QP (principle of optimality
        with the Riccati terminal cost), so ADMM stops at its first termination check.
        """
        if qp.last is None:
            return None
        z, y = qp.last
        zs, ys = qp.warm_x, qp.warm_y
        n, m, nx = self.n_states, self.n_inputs, self._nx
        e = nx - n  # offset of δx_N in z (and of the last dynamics multipliers in y)
        N = self.horizon
        zs[:e] = z[n:nx]  # stages 1..N -> 0..N-1; the new last stage is set below
        zs[nx : nx + (N - 1) * m] = z[nx + m :]
        ys[:e] = y[n:nx]
        xN = z[e:nx]
        v = self._tail_gain @ xN  # the unclipped move −K δx_N
        du = np.minimum(np.maximum(v, self._du_lo), self._du_hi)
        clipped = not (du == v).all()
        if clipped:
            Wx, Wu = self._tail_next
            nxt = Wx @ xN + Wu @ du  # [x_{N+1}; P x_{N+1}]
        else:
            nxt = self._tail_closed @ xN
        zs[e:nx] = nxt[:n]
        zs[-m:] = du
        ys[e:nx] = nxt[n:]
        referenced = q is not self._q_zero
        if referenced:
            ys[e:nx] += q[e:nx]
        o, w = qp.input_rows
        if w:
            ys[o : o + (N - 1) * w] = y[o + w : o + N * w]
            if clipped or referenced:
                g = self._tail_G @ (du - v)  # R δu + Nᵀδx_N + B_dᵀP x_{N+1}, zero for an unclipped move
                if referenced:
                    g += self.Bd.T @ q[e:nx] + q[-m:]
                ys[o + (N - 1) * w : o + N * w] = -g[self._ui]
            else:
                ys[o + (N - 1) * w : o + N * w] = 0.0
        o, w = qp.state_rows
        if w:
            ys[o : o + (N - 1) * w] = y[o + w : o + N * w]
            ys[o + (N - 1) * w : o + N * w] = 0.0
        return zs, ys

    # ------------------------------------------------------------ as a simulation controller
    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        """Controller interface of the closed-loop simulation: absolute input at sample time `t`.

        Uses ``reference(t)`` when a reference was given to the constructor; records the step and
        `t` in :attr:`history` / :attr:`history_times`.
        """
        x_ref, u_ref = (None, None) if self.reference is None else self.reference(float(t))
        out = self.step(x, x_ref, u_ref)
        self._times[-1] = float(t)
        return out.u.copy()
