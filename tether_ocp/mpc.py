"""Linear MPC on the zero-order-hold discretization of a linear model, solved by DAQP (condensed) or OSQP (sparse).

In: a continuous linear model ``ẋ = A x + B u`` about an operating point ``(x_eq, u_eq)``, stage
weights, a sample time, a horizon and bounds on the *absolute* inputs and states. Out: a stateful
controller :class:`LinearMPC` whose :meth:`~LinearMPC.step` returns an :class:`MPCStep` (first move,
status, plan) and whose ``__call__(t, x)`` plugs into the nonlinear closed-loop simulation.

The model may also come as a :class:`~tether_ocp.linearization.LinearSystem`
(:meth:`LinearMPC.from_linear_system`). The discretization helpers :func:`discretize_zoh` (exact
zero-order hold) and :func:`discretize_cost` (the exactly sampled quadratic cost, Van Loan 1978, so
that an MPC with ``Q, R, N = discretize_cost(...)`` minimizes the same integral cost as the
continuous LQR for piecewise-constant inputs) live in :mod:`tether_ocp.discretize` and are
re-exported here. The OSQP problems and the shifted warm start are in the private
``tether_ocp._mpc_qp``, the condensed QP and its DAQP solve in ``tether_ocp._condensed_qp``.

The QP has the deviations ``δx_0..δx_N, δu_0..δu_{N-1}`` as variables,

    minimize    Σ_k (δx_k − r_k)ᵀQ(δx_k − r_k) + 2(δx_k − r_k)ᵀN(δu_k − s_k) + (δu_k − s_k)ᵀR(δu_k − s_k)
                + (δx_N − r_N)ᵀP(δx_N − r_N)
    subject to  δx_0 = x − x_eq,   δx_{k+1} = A_d δx_k + B_d δu_k,
                u_min ≤ u_eq + δu_k ≤ u_max   (k = 0..N−1),
                x_min ≤ x_eq + δx_k ≤ x_max   (k = 1..N; the measured δx_0 is not constrained),

built once in the constructor. With ``solver="daqp"`` (default) the states are eliminated
(``δx = Φ δx_0 + Γ δU``: a dense QP in the N m inputs, the state bounds as inequality rows) and
DAQP's dual active-set method solves it exactly, warm-started from the previous working set. With
``solver="osqp"`` the sparse form is factorized once, a step changes only the vectors ``l, u, q``,
and OSQP warm-starts from the previous solution advanced one stage (see :class:`LinearMPC`).

References: C. F. Van Loan, "Computing integrals involving the matrix exponential", IEEE TAC 23(3),
1978; D. Arnström, A. Bemporad, D. Axehill, "A dual active-set solver for embedded quadratic
programming using recursive LDLᵀ updates", IEEE TAC 67(8), 2022 (DAQP); B. Stellato et al., "OSQP:
an operator splitting solver for quadratic programs", Math. Prog. Comp. 12, 2020 (the MPC example
of the OSQP documentation uses the same sparse form).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from ._condensed_qp import CondensedQP, condense
from ._mpc_qp import ShiftedStart, build_qp, check_osqp_options, terminal_weight
from .discretize import discretize_cost, discretize_zoh, zoh
from .errors import ParameterError, ShapeError
from .validation import (as_float, as_int, as_matrix, as_state_space, as_vector, check_bounds, check_choice, check_finite,
                         check_symmetric_pd, check_symmetric_psd, readonly)

if TYPE_CHECKING:
    from .linearization import LinearSystem

__all__ = ["discretize_zoh", "discretize_cost", "MPCStep", "LinearMPC"]

Reference = Callable[[float], tuple[ArrayLike | None, ArrayLike | None]]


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
        True only when the solver reports ``"solved"`` (DAQP: exit flag 1, the optimum).
    status : str
        The solver's status (``"solved"``, ``"primal infeasible"``, ``"maximum iterations reached"``,
        OSQP's ``"solved inaccurate"``, DAQP's ``"cycling"``, ...).
    iterations : int
        ADMM iterations (OSQP) or active-set changes (DAQP) of this solve.
    solve_time : float
        Wall-clock time of the whole :meth:`LinearMPC.step` call (s): vector updates, solve and unpacking.
    predicted_x : ndarray, shape (horizon + 1, n)
        Absolute predicted states ``x_0..x_N`` (``x_0`` is the measured state); NaN if not success.
    predicted_u : ndarray, shape (horizon, m)
        Absolute planned inputs ``u_0..u_{N-1}``; NaN if not success.
    cost : float
        The MPC objective of the plan (the formula in the module docstring, constant terms included);
        NaN if not success.
    state_constrained : bool
        True when the QP with the state-bound rows had to be solved (the QP without them gave a
        plan violating the state bounds, or failed; see :class:`LinearMPC` notes); with DAQP, when a
        state-bound row is active at the optimum.
    message : str
        Empty on success; otherwise the solver, its status and iterations in a sentence.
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
    message: str = ""


# ---------------------------------------------------------------- argument checks and design
def _check_weights(Q: ArrayLike, R: ArrayLike, N: ArrayLike | None, n: int, m: int):
    """Stage weights ``(Q, R, N)``; the cross weight is zeros when `N` is None."""
    Q = check_symmetric_psd("Q", as_matrix("Q", Q, (n, n)))
    R = check_symmetric_pd("R", as_matrix("R", R, (m, m)))
    Nx = np.zeros((n, m)) if N is None else as_matrix("N", N, (n, m))
    if N is not None:
        check_symmetric_psd("[[Q, N], [N^T, R]]", np.block([[Q, Nx], [Nx.T, R]]))
    return Q, R, Nx


def _reference_rows(name: str, value: ArrayLike, width: int, rows: int, eq: np.ndarray, k_range: str) -> np.ndarray:
    """A constant (width,) or per-stage (rows, width) absolute reference as deviations from `eq`."""
    a = np.asarray(value, dtype=float)
    if a.shape not in ((width,), (rows, width)):
        raise ShapeError(f"`{name}` must have shape ({width},) or ({rows}, {width}) (rows k = {k_range}); got shape {a.shape}.")
    return check_finite(name, a) - eq


# ---------------------------------------------------------------- the controller
class LinearMPC:
    """Receding-horizon linear MPC on the ZOH discretization of ``ẋ = A x + B u``, solved by DAQP or OSQP.

    The objective is the plain sum of the module docstring, with no ½ (the LQR convention of
    :func:`tether_ocp.lqr`; the solvers' ``½zᵀHz + qᵀz`` form holds half of it internally, and
    :attr:`MPCStep.cost` reports the sum itself).

    Parameters
    ----------
    A : array_like, shape (n, n)
        Continuous state matrix (1/s) of the model linearized about ``(x_eq, u_eq)``.
    B : array_like, shape (n, m)
        Continuous input matrix (state unit / (s · input unit)).
    Q : array_like, shape (n, n)
        Stage state weight per sample, symmetric positive semidefinite (1/state unit²).
    R : array_like, shape (m, m)
        Stage input weight per sample, symmetric positive definite (1/input unit²).
    dt : float
        Sample time (s); also exposed as :attr:`sample_time`.
    horizon : int
        Number of moves ``N`` >= 1.
    x_eq : array_like, shape (n,)
        Operating-point state (absolute, SI units).
    u_eq : array_like, shape (m,)
        Operating-point input (absolute, SI units).
    u_min, u_max : array_like, shape (m,) or scalar, optional
        Bounds on the absolute input ``u_eq + δu`` (input units); ±inf entries mean no bound. ``u_eq`` must lie
        within them.
    x_min, x_max : array_like, shape (n,) or scalar, optional
        Bounds on the absolute predicted states ``x_1..x_N`` (state units; e.g. ``x_min = 0`` at the tether
        stretch indices ε_j and ``-inf`` elsewhere). ``x_eq`` must lie within them.
    N : array_like, shape (n, m), optional
        Stage cross weight (``2 xᵀN u``; 1/(state unit · input unit)); ``[[Q, N], [Nᵀ, R]]`` must
        be positive semidefinite. Use
        ``Q, R, N = discretize_cost(A, B, Qc, Rc, dt)`` to sample a continuous cost exactly.
    terminal : "riccati" or array_like, shape (n, n)
        Terminal weight ``P`` (1/state unit²): the stabilizing solution of the discrete algebraic Riccati equation
        of ``(A_d, B_d, Q, R, N)`` (default), or a given symmetric positive semidefinite matrix.
    reference : callable, optional
        ``reference(t) -> (x_ref, u_ref)`` used by :meth:`__call__` (either may be None); see
        :meth:`step` for the accepted shapes. Default: regulate to ``(x_eq, u_eq)``.
    solver : {"daqp", "osqp"}
        ``"daqp"`` (default): the condensed QP (inputs only; the state bounds as rows) by DAQP's dual
        active-set method, set up once, each step starting from the last working set; it stops only at
        the optimum, so the first input is exact to round-off. ``"osqp"``: the sparse QP by OSQP (ADMM)
        to `eps_abs`, `eps_rel`. On the one-segment tether model (12 states, 3 saturating inputs,
        ``bench/mpc.py``, 5 scenarios, loaded machine) DAQP's first input is within 0.0001 % of the
        bound range of the exact QP's where OSQP's is up to 67 % away (at every OSQP tolerance tried),
        at 0.22x OSQP's median step time at horizons 20 and 50, 0.56x at 100. The condensed QP is dense
        (``(N m)²`` Hessian): for long horizons of large models OSQP's sparse form may be faster.
    warm_start : {"shift", "previous"}
        OSQP only (DAQP keeps its working set). Initial iterate of each solve after a successful one:
        the last primal-dual solution advanced one stage (the receding-horizon guess, default: drop
        stage 0, append the move ``−K δx_N`` of the terminal cost's one-step optimum, clipped to the
        input bounds, its successor state and the multipliers that make that last stage stationary; for
        the nominal model and an unclipped last move, the exact optimum of the next QP), or the last
        solution as is (best when the same problem is solved again).
    eps_abs, eps_rel : float
        OSQP only: absolute (units of the residuals: states, inputs) and relative (dimensionless)
        termination tolerances of the unscaled residuals; the default is tighter than OSQP's 1e-3,
        but on the tether bench no tolerance tried (1e-3, 1e-5, 3e-5 with polishing) keeps the first
        input within 1 % at the step after a disturbance (see `solver`). ``eps_abs`` also bounds the
        state-bound violation accepted from the QP without state rows.
    polish : bool
        OSQP only: let OSQP polish the ADMM solution (an extra active-set KKT solve; accurate, slower).
    max_iter : int
        Iteration limit per step (OSQP: ADMM iterations; DAQP: active-set changes).

    Attributes
    ----------
    sample_time : float
        ``dt`` (s): the simulation holds the input constant between calls.
    Ad, Bd : ndarray
        The ZOH discretization.
    terminal_cost : ndarray, shape (n, n)
        The terminal weight ``P`` in use.
    state_names, input_names : tuple of str or None
        From the :class:`~tether_ocp.linearization.LinearSystem` of :meth:`from_linear_system`.
    history : tuple of MPCStep
        Every step taken since construction or :meth:`reset`.

    Notes
    -----
    With ``solver="daqp"`` the condensed QP is built and factorized by DAQP once; a step updates only
    its linear cost and the state-bound rows' bounds, and DAQP starts from the last working set.

    With ``solver="osqp"`` the sparse QP is factorized once; a step updates only the vectors ``q, l, u``
    and OSQP warm-starts from the previous primal-dual solution (shifted, see `warm_start`); it may
    refactorize when its adaptive ``rho`` changes (at most every 50 iterations) and checks termination
    every 4 iterations on the residuals only (see the settings comment in ``tether_ocp._mpc_qp``).
    State bounds are handled lazily: the QP without the state-bound rows is solved first; if its plan
    satisfies them (to ``eps_abs``) it is also the full QP's optimum, otherwise the QP with them (also
    set up once) is solved, warm-started from the relaxed solution. On the tether model the inactive
    rows ``ε_k ≥ 0`` (~1.7 km from zero) made ADMM hit its iteration limit on a fifth of the steps.

    A step that the solver does not report as ``"solved"`` does not raise: :meth:`step` returns
    ``success=False`` with its status and message, NaN plans, and the fallback input ``u``: the move of the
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
        solver: Literal["daqp", "osqp"] = "daqp",
        warm_start: Literal["shift", "previous"] = "shift",
        eps_abs: float = 3e-5,
        eps_rel: float = 3e-5,
        polish: bool = False,
        max_iter: int = 4000,
    ) -> None:
        A, B = as_state_space(A, B)
        n, m = B.shape
        Q, R, Nx = _check_weights(Q, R, N, n, m)
        dt = as_float("dt", dt, positive=True, unit="s")
        horizon = as_int("horizon", horizon, minimum=1)
        x_eq = as_vector("x_eq", x_eq, n, broadcast=True)
        u_eq = as_vector("u_eq", u_eq, m, broadcast=True)
        u_lo, u_hi = check_bounds("u_min", u_min, "u_max", u_max, m, inside=("u_eq", u_eq))
        x_lo, x_hi = check_bounds("x_min", x_min, "x_max", x_max, n, inside=("x_eq", x_eq))
        if reference is not None and not callable(reference):
            raise ParameterError(f"`reference` must be a callable t -> (x_ref, u_ref) or None; got {type(reference).__name__}.")
        self.solver = check_choice("solver", solver, ("daqp", "osqp"))
        self.warm_start = check_choice("warm_start", warm_start, ("shift", "previous"))
        settings = check_osqp_options(eps_abs, eps_rel, polish, max_iter)
        Ad, Bd = zoh(A, B, dt)
        P = terminal_weight(terminal, Ad, Bd, Q, R, Nx)

        self.sample_time: float = dt
        self.horizon: int = horizon
        self.n_states, self.n_inputs = n, m
        self.Ad, self.Bd = readonly(Ad), readonly(Bd)
        self.Q, self.R, self.N, self.terminal_cost = readonly(Q), readonly(R), readonly(Nx), readonly(P)
        self.x_eq, self.u_eq = readonly(x_eq), readonly(u_eq)
        self.u_min, self.u_max, self.x_min, self.x_max = map(readonly, (u_lo, u_hi, x_lo, x_hi))
        self.reference = reference
        self.state_names: tuple[str, ...] | None = None
        self.input_names: tuple[str, ...] | None = None

        # the sparse QP, z = [δx_0..δx_N, δu_0..δu_{N-1}], objective ½ zᵀH z + qᵀz = J/2 + const
        self._nx, self._nu = (horizon + 1) * n, horizon * m
        self._relaxed = self._full = self._dense = None
        if self.solver == "daqp":  # the condensed QP (tether_ocp._condensed_qp)
            cond = condense(Ad, Bd, Q, R, Nx, P, horizon, x_eq, u_eq, (u_lo, u_hi), (x_lo, x_hi))
            self._dense = CondensedQP(cond, settings["max_iter"])
            self._q_zero = self._dense.q_zero
        else:
            qp = build_qp(Ad, Bd, Q, R, Nx, P, horizon, x_eq, u_eq, (u_lo, u_hi), (x_lo, x_hi), cross=N is not None,
                          settings=settings)
            self._relaxed, self._full, self._q_zero = qp.relaxed, qp.full, qp.q_zero
            self._bounded, self._bounded_lo, self._bounded_hi = qp.bounded, qp.bounded_lo, qp.bounded_hi
            self._shifted = ShiftedStart(Ad, Bd, R, Nx, P, horizon, (u_lo - u_eq, u_hi - u_eq), qp.input_index, qp.q_zero)
        self.reset()

    @classmethod
    def from_linear_system(cls, lin: LinearSystem, Q: ArrayLike, R: ArrayLike, *, dt: float, horizon: int,
                           **options: Any) -> LinearMPC:
        """The MPC of a :class:`~tether_ocp.linearization.LinearSystem` about its operating point.

        Parameters
        ----------
        lin : LinearSystem
            Linear model ``ẋ = A (x − x_eq) + B (u − u_eq)`` (SI units); its ``A, B, x_eq, u_eq``
            are used, and its ``state_names``, ``input_names`` are kept on the controller.
        Q : array_like, shape (n, n)
            Stage state weight per sample, symmetric positive semidefinite (1/state unit²).
        R : array_like, shape (m, m)
            Stage input weight per sample, symmetric positive definite (1/input unit²).
        dt : float
            Sample time (s).
        horizon : int
            Number of moves ``N`` >= 1.
        **options
            Any other keyword argument of :class:`LinearMPC` (``u_min, u_max, x_min, x_max, N,
            terminal, reference, solver, warm_start, eps_abs, eps_rel, polish, max_iter``); not ``x_eq``
            or ``u_eq``, which come from `lin`.

        Returns
        -------
        LinearMPC
            The same controller as ``LinearMPC(lin.A, lin.B, Q, R, dt=dt, horizon=horizon,
            x_eq=lin.x_eq, u_eq=lin.u_eq, **options)``.
        """
        for name in ("x_eq", "u_eq"):
            if name in options:
                raise ParameterError(f"`{name}` comes from `lin`; do not pass it to from_linear_system.")
        mpc = cls(lin.A, lin.B, Q, R, dt=dt, horizon=horizon, x_eq=lin.x_eq, u_eq=lin.u_eq, **options)
        mpc.state_names, mpc.input_names = tuple(lin.state_names), tuple(lin.input_names)
        return mpc

    # ------------------------------------------------------------ state of the receding horizon
    def reset(self) -> None:
        """Forget the history and the last plan, and cold-start the next solve."""
        self._history: list[MPCStep] = []
        self._times: list[float] = []
        self._plan_u: np.ndarray | None = None  # absolute inputs of the last successful plan
        self._plan_age = 0
        self._full_was_used = False
        for qp in filter(None, (self._relaxed, self._full, self._dense)):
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
            r[:] = _reference_rows("x_ref", x_ref, n, N + 1, self.x_eq, "0..horizon")
        if u_ref is not None:
            s[:] = _reference_rows("u_ref", u_ref, m, N, self.u_eq, "0..horizon-1")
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
            Measured absolute state (SI units of the model's states).
        x_ref : array_like, shape (n,) or (horizon + 1, n), optional
            Absolute state reference, constant or per stage ``k = 0..N`` (state units). Default ``x_eq``.
        u_ref : array_like, shape (m,) or (horizon, m), optional
            Absolute input reference, constant or per stage ``k = 0..N-1`` (input units). Default ``u_eq``.

        Returns
        -------
        MPCStep
            Also appended to :attr:`history`. If the solver does not report ``"solved"`` (infeasible,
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
        if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (n,):  # fast path of as_vector
            dx0 = x - self.x_eq
            if not np.isfinite(dx0).all():
                as_vector("x", x, n)  # raises
        else:
            dx0 = as_vector("x", x, n, broadcast=True) - self.x_eq
        q, c = self._q_vector(x_ref, u_ref)
        solve = self._solve if self._dense is None else self._dense.solve
        x_opt, info, ok, iterations, state_constrained = solve(dx0, q)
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
            u = self._fallback()
        message = "" if ok else getattr(info, "message", f"OSQP status {info.status!r} after {iterations} iterations.")
        out = MPCStep(
            u=u, success=ok, status=str(info.status), iterations=iterations,
            solve_time=time.perf_counter() - t0, predicted_x=pred_x, predicted_u=pred_u, cost=cost,
            state_constrained=state_constrained, message=message,
        )
        self._history.append(out)
        self._times.append(math.nan)
        return out

    def _solve(self, dx0: np.ndarray, q: np.ndarray):
        """The QP without state-bound rows, then, if its plan violates them (or it failed), the full QP.

        Returns ``(z, info, solved, iterations, state_constrained)``.
        """
        shift = self.warm_start == "shift"
        relaxed = self._relaxed
        x_opt, y_opt, info, ok = relaxed.solve(dx0, q, self._shifted(relaxed, q) if shift else None)
        iterations, state_constrained = info.iter, False
        if self._full is not None and not (ok and self._within_state_bounds(x_opt)):
            full = self._full
            if self._full_was_used and full.last is not None:
                warm = self._shifted(full, q) if shift else None
            elif ok:  # start from the relaxed solution, state-bound multipliers zero
                warm = (x_opt, np.concatenate([y_opt, np.zeros(full.n_rows - relaxed.n_rows)]))
            else:
                warm = full.zeros()
            x_opt, _, info, ok = full.solve(dx0, q, warm)
            iterations += info.iter
            state_constrained = True
        self._full_was_used = state_constrained and ok
        return x_opt, info, ok, int(iterations), state_constrained

    def _fallback(self) -> np.ndarray:
        """The input of a failed step: the last plan's move for now, else ``u_eq`` clipped to the bounds."""
        self._plan_age += 1
        if self._plan_u is not None and self._plan_age < self.horizon:
            return self._plan_u[self._plan_age].copy()
        return np.clip(self.u_eq, self.u_min, self.u_max)

    def _within_state_bounds(self, z: np.ndarray) -> bool:
        """Do the predicted x_1..x_N of `z` satisfy the state bounds (to `eps_abs`)?"""
        X = z[self._bounded]
        lo, hi = self._bounded_lo, self._bounded_hi
        return bool((lo is None or (X >= lo).all()) and (hi is None or (X <= hi).all()))

    # ------------------------------------------------------------ as a simulation controller
    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        """Controller interface of the closed-loop simulation: absolute input at sample time `t`.

        Uses ``reference(t)`` when a reference was given to the constructor; records the step and
        `t` in :attr:`history` / :attr:`history_times`.

        Parameters
        ----------
        t : float
            Simulation time (s).
        x : ndarray, shape (n,)
            Measured absolute state (SI units).

        Returns
        -------
        ndarray, shape (m,)
            The absolute input to hold until the next sample (a copy).
        """
        x_ref, u_ref = (None, None) if self.reference is None else self.reference(float(t))
        out = self.step(x, x_ref, u_ref)
        self._times[-1] = float(t)
        return out.u.copy()
