"""The OCP's types: named constraints, the problem (:class:`OCPSpec`), the solver settings
(:class:`OCPOptions`) and the result (:class:`OCPResult` with typed :class:`ConstraintReport` s).

In: numbers and arrays (SI units) describing the problem and how to solve it. Out: validated, frozen
values; :func:`check_spec` checks a spec against a model's sizes and names before any work is done.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from typing import Literal, Sequence

import casadi as ca
import numpy as np

from ..errors import ParameterError, SolverError
from ..trajectory import Trajectory
from ._solver_options import check_solver_options
from .constraints import AngleOfAttackBounds, Constraint, ControlBounds, TensionBounds, TerminalTarget, TetherSlack
from ..validation import (as_bool, as_float, as_int, as_matrix, as_vector, check_bounds, check_choice, check_symmetric_pd,
                          check_symmetric_psd)

__all__ = ["ControlBounds", "TetherSlack", "TensionBounds", "TerminalTarget", "AngleOfAttackBounds", "Constraint", "OCPOptions",
           "OCPSpec", "ConstraintReport", "OCPResult", "check_spec"]



_GAUSS_NEWTON_REMOVED = ("`hessian='gauss-newton'` was removed: the objective-only Hessian cycles on this problem instead of "
                         "converging (README); use 'exact' or 'limited-memory'.")


@dataclass(frozen=True)
class OCPOptions:
    """How the OCP is discretized and solved (none of it changes the continuous problem).

    Attributes
    ----------
    integrator : {"collocation", "radau", "exponential", "rk4"}
        "collocation" (lifted Gauss–Legendre, the default), "radau" (lifted Radau IIA collocation: stiffly
        accurate and L-stable, for a spec with an ``inner_gain``, whose fast well-damped attitude modes it
        follows at long steps), "exponential" (exponential collocation, the linearization integrated
        exactly) or "rk4" (explicit shooting map).
    substeps : int
        Integration steps per interval (collocation steps, or RK4 steps), >= 1.
    degree : int
        Collocation points per collocation step (1..9; order 2·degree).
    solver : {"ipopt", "fatrop"}
        "ipopt" (MUMPS) or "fatrop" (Riccati-based; exact Hessian and a lifted integrator only).
    hessian : {"exact", "limited-memory"}
        "exact" (CasADi second derivatives) or "limited-memory" (Ipopt's L-BFGS). ("gauss-newton" was
        removed: it cycles on this problem.)
    jit : bool
        Compile the NLP functions with the C compiler before solving (needs gcc/cc; tens of seconds more build).
    max_iter : int
        The solver's iteration limit.
    tol : float
        The solver's convergence tolerance (dimensionless, of the scaled NLP).
    ipopt_options : dict
        Extra Ipopt options (names without the "ipopt." prefix), applied last.
    fatrop_options : dict
        Extra fatrop options (e.g. {"mu_init": 1e-2}), applied last.
    stage_guess : {"auto", "interpolate", "solve"}
        How the collocation stage values of the initial guess are made from the warm-start nodes:
        "interpolate" (linearly between the nodes), "solve" (each interval's collocation equations solved
        from its warm-start node under its control, not chained), or "auto": "solve" for fatrop,
        "interpolate" for Ipopt. Measured on maneuver 1 at N = 50 / 100 / 200: fatrop 18 / 28 / (fails)
        iterations with "solve" against 19 / 45 / (fails); Ipopt 24 / 52 / 216 against 45 / 47 / 104.
    control_hold : {"zero", "linear"}
        How the decision input moves within an interval: "zero" (held: the input, or with an inner gain the
        correction c) or "linear" (continuous and piecewise linear, a state driven by its rate held on each
        interval: no jump at the nodes, so the fast modes of a pre-stabilised attitude are not excited there).
    warm_start_replay : bool
        False: the warm-start node states are used as given. True: the warm-start controls are replayed
        open loop from x0 through the OCP's own integrator (exact discretized dynamics); for controls already
        piecewise constant on the same grid. Controls sampled from a continuous feedback law drift open loop
        (measured on maneuver 1: 118 Ipopt iterations with replay against 32 without).
    derivatives : {"interval", "expand", "graph"}
        How the solver's Jacobian and Hessian are built, the same numbers each way to round-off: "interval" (the
        default: each mapped interval function differentiated alone in SX, the blocks assembled on the MX NLP; 1.9 s to
        build at N = 100 on bench/ocp.py, the 2-core machine, the same 51 iterations and cost to 13 digits as "expand"),
        "expand" (the whole NLP expanded into one SX graph and differentiated whole: 13.7 s to build there, 150–200 s
        on a loaded machine) or "graph" (CasADi's AD
        of the MX graph: 2–4 times slower to evaluate). Round-off alone can change Ipopt's path on ill-conditioned
        cases (the ablation's maneuver 1 at +-10 deg once took 300 iterations against 120; now 120 both ways). fatrop
        takes no derivative functions ("interval" expands for it); with ``jit`` CasADi's own are compiled.
    threads : int
        With ``derivatives="interval"``: the mapped interval derivatives are evaluated on this many threads
        (CasADi's thread map; the same numbers as serially), >= 1. Other settings ignore it.
    """

    integrator: Literal["exponential", "collocation", "radau", "rk4"] = "collocation"
    substeps: int = 10
    degree: int = 3
    solver: Literal["ipopt", "fatrop"] = "ipopt"
    hessian: Literal["exact", "limited-memory"] = "exact"
    jit: bool = False
    max_iter: int = 500
    tol: float = 1e-8
    ipopt_options: dict = field(default_factory=dict)
    fatrop_options: dict = field(default_factory=dict)
    stage_guess: Literal["auto", "interpolate", "solve"] = "auto"
    warm_start_replay: bool = False
    control_hold: Literal["zero", "linear"] = "zero"
    derivatives: Literal["expand", "interval", "graph"] = "interval"
    threads: int = 1

    def __post_init__(self) -> None:
        if self.hessian == "gauss-newton":
            raise ParameterError(_GAUSS_NEWTON_REMOVED)
        check_choice("spec.integrator", self.integrator, ("exponential", "collocation", "radau", "rk4"))
        check_choice("spec.hessian", self.hessian, ("exact", "limited-memory"))
        check_choice("spec.solver", self.solver, ("ipopt", "fatrop"))
        check_choice("spec.stage_guess", self.stage_guess, ("auto", "interpolate", "solve"))
        check_choice("spec.control_hold", self.control_hold, ("zero", "linear"))
        check_choice("spec.derivatives", self.derivatives, ("expand", "interval", "graph"))
        for name, lo, hi in (("substeps", 1, None), ("degree", 1, 9), ("max_iter", 0, None), ("threads", 1, None)):
            object.__setattr__(self, name, as_int(f"spec.{name}", getattr(self, name), minimum=lo, maximum=hi))
        object.__setattr__(self, "tol", as_float("spec.tol", self.tol, positive=True))
        for name in ("jit", "warm_start_replay"):
            object.__setattr__(self, name, as_bool(f"spec.{name}", getattr(self, name)))
        for name in ("ipopt_options", "fatrop_options"):
            if not isinstance(getattr(self, name), dict):
                raise ParameterError(f"`spec.{name}` must be a dict; got {type(getattr(self, name)).__name__}.")
        if self.solver == "fatrop":
            if not ca.has_nlpsol("fatrop"):
                raise ParameterError(f"`spec.solver='fatrop'` needs CasADi's fatrop plugin, which this casadi {ca.__version__} lacks.")
            if self.integrator == "rk4":  # measured: fatrop ran for many minutes on the RK4 NLP
                raise ParameterError("`spec.integrator` must be 'collocation', 'radau' or 'exponential' with solver 'fatrop'; got 'rk4'.")
            if self.hessian != "exact":
                raise ParameterError(f"`spec.hessian` must be 'exact' with solver 'fatrop'; got {self.hessian!r}.")
        check_solver_options("ipopt", self.ipopt_options)  # a name or value the solver refuses: named now, not at solve time
        if self.solver == "fatrop":
            check_solver_options("fatrop", self.fatrop_options)


_OPTION_NAMES = tuple(f.name for f in fields(OCPOptions))


@dataclass(frozen=True, eq=False, init=False)
class OCPSpec:
    """The optimal control problem.

    minimize ½(δx_N − z_f)ᵀ S_f (δx_N − z_f) + ½ ∫ (δx − z_r)ᵀ Q (δx − z_r) + δuᵀ R δu dt, δx = x − x_eq, δu = u − u_eq,
    with u piecewise constant on N equal intervals of [0, t_f], x(0) = x0, and the `constraints`.
    With an `inner_gain` K the attitude is pre-stabilised inside the OCP's dynamics: the decision variable
    is the correction c, piecewise constant, and the applied input is u = u_eq − K (x − x_eq) + c (the
    reparametrisation is exact in continuous time; the index is the same one, on the total u).
    How it is discretized and solved is `options`; the earlier keywords (``substeps``, ``integrator``,
    ``degree``, ``solver``, ``hessian``, ``jit``, ``max_iter``, ``tol``, ``ipopt_options``,
    ``fatrop_options``, ``stage_guess``, ``warm_start_replay``) are still accepted, fill `options`, and
    can be read back as attributes (``spec.integrator`` is ``spec.options.integrator``).

    Attributes
    ----------
    t_f : float
        Horizon (s), > 0.
    n_intervals : int
        Number of shooting intervals (Python or numpy integer), >= 1 (keyword and attribute).
    N : int
        The earlier name of `n_intervals`, still accepted as keyword (and positional) and attribute.
    x0 : ndarray, shape (nx,)
        Initial state (SI).
    x_eq : ndarray, shape (nx,)
        Operating point the deviations are taken from (SI).
    u_eq : ndarray, shape (nu,)
        Operating-point input (SI).
    Q : ndarray, shape (nx, nx)
        Running state weight (cost per SI unit squared per s).
    R : ndarray, shape (nu, nu)
        Running input weight (cost per SI unit squared per s).
    S_f : ndarray, shape (nx, nx)
        Terminal weight (cost per SI unit squared).
    z_f : ndarray, shape (nx,)
        Terminal target deviation (SI).
    z_r : callable or None
        t (s) -> (nx,) running reference deviation (SI), evaluated at the nodes (RK4) or the collocation points.
    constraints : sequence of ControlBounds, TetherSlack, TensionBounds, TerminalTarget, AngleOfAttackBounds
        The named constraints (ControlBounds bound the total u, at the nodes and collocation points when
        there is an `inner_gain`).
    inner_gain : ndarray, shape (nu, nx), "lqr" or None
        Pre-stabilising gain K (SI, input unit per state unit) of u = u_eq − K (x − x_eq) + c; "lqr": the LQR
        gain of the linearization at (x_eq, u_eq) with Bryson's weights of
        :func:`tether_ocp.weights.maneuver_weights` (a TetherModel), or of ``bryson`` on unit scales; None: none.
    substeps, integrator, degree, solver, hessian, jit, max_iter, tol, ipopt_options, fatrop_options, stage_guess, warm_start_replay
        Earlier keywords of :class:`OCPOptions` (see there); when given they override `options`.
    state_scale : ndarray, shape (nx,), or None
        Typical state deviation sizes used to scale the variables (SI); None: ones.
    control_scale : ndarray, shape (nu,), or None
        Typical input deviation sizes used to scale the variables (SI); None: ones.
    warm_start : tuple (x (N+1, nx), u (N, nu)) or None
        Initial guess of the node states and the total controls at the nodes (SI); None: x0 and u_eq.
    options : OCPOptions or None
        Solver settings; None: the defaults.
    """

    t_f: float
    N: int
    x0: np.ndarray
    x_eq: np.ndarray
    u_eq: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    S_f: np.ndarray
    z_f: np.ndarray
    z_r: object = None
    constraints: Sequence[Constraint] = ()
    state_scale: np.ndarray | None = None
    control_scale: np.ndarray | None = None
    warm_start: tuple[np.ndarray, np.ndarray] | None = None
    options: OCPOptions = field(default_factory=OCPOptions)
    inner_gain: np.ndarray | str | None = None

    def __init__(self, t_f, N=None, x0=None, x_eq=None, u_eq=None, Q=None, R=None, S_f=None, z_f=None, z_r=None, constraints=(),
                 substeps=None, state_scale=None, control_scale=None, warm_start=None, warm_start_replay=None, max_iter=None, tol=None,
                 hessian=None, integrator=None, degree=None, ipopt_options=None, solver=None, fatrop_options=None, jit=None,
                 stage_guess=None, options=None, *, n_intervals=None, inner_gain=None):
        N = _interval_count(N, n_intervals)
        for name, v in (("x0", x0), ("x_eq", x_eq), ("u_eq", u_eq), ("Q", Q), ("R", R), ("S_f", S_f), ("z_f", z_f)):
            if v is None:
                raise ParameterError(f"`spec.{name}` is required; got None.")
        legacy = dict(substeps=substeps, warm_start_replay=warm_start_replay, max_iter=max_iter, tol=tol, hessian=hessian,
                      integrator=integrator, degree=degree, ipopt_options=ipopt_options, solver=solver,
                      fatrop_options=fatrop_options, jit=jit, stage_guess=stage_guess)
        if options is not None and not isinstance(options, OCPOptions):
            raise ParameterError(f"`spec.options` must be an OCPOptions or None; got {type(options).__name__}.")
        opts = replace(options or OCPOptions(), **{k: v for k, v in legacy.items() if v is not None})
        values = dict(t_f=as_float("spec.t_f", t_f, positive=True, unit="s"), N=as_int("spec.N", N, minimum=1), x0=x0,
                      x_eq=x_eq, u_eq=u_eq, Q=Q, R=R, S_f=S_f, z_f=z_f, z_r=z_r, constraints=tuple(constraints),
                      state_scale=state_scale, control_scale=control_scale, warm_start=warm_start, options=opts,
                      inner_gain=_inner_gain(inner_gain))
        for k, v in values.items():
            object.__setattr__(self, k, v)

    @property
    def n_intervals(self) -> int:
        """The number of shooting intervals (the documented name of ``N``)."""
        return self.N

    def __getattr__(self, name):
        if name in _OPTION_NAMES:  # the earlier flat attributes: spec.integrator, spec.max_iter, ...
            return getattr(self.options, name)
        raise AttributeError(f"'OCPSpec' object has no attribute {name!r}")


def _interval_count(N, n_intervals) -> int:
    """`n_intervals`, or its alias `N` (both given: they must agree)."""
    if N is None and n_intervals is None:
        raise ParameterError("`spec.n_intervals` (or its alias `N`) is required; got None.")
    n = as_int("spec.n_intervals", n_intervals, minimum=1) if n_intervals is not None else None
    m = as_int("spec.N", N, minimum=1) if N is not None else None
    if n is not None and m is not None and n != m:
        raise ParameterError(f"`spec.n_intervals` and its alias `N` must agree when both are given; got {n} and {m}.")
    return n if n is not None else m


def _inner_gain(K):
    """None, "lqr" or a finite float matrix (its shape is checked against the model in :func:`check_spec`)."""
    if K is None or (isinstance(K, str) and K == "lqr"):
        return K
    if isinstance(K, str):
        raise ParameterError(f"`spec.inner_gain` must be a gain matrix (nu, nx), 'lqr' or None; got {K!r}.")
    K = np.atleast_2d(np.asarray(K, dtype=float)) if np.ndim(K) else np.asarray(K, dtype=float)
    if K.ndim != 2 or not np.all(np.isfinite(K)):
        raise ParameterError(f"`spec.inner_gain` must be a finite matrix of shape (nu, nx); got shape {K.shape}"
                             f"{'' if np.all(np.isfinite(K)) else ' with NaN or inf'}.")
    return K


def control_bounds(c: ControlBounds, nu: int) -> tuple[np.ndarray, np.ndarray]:
    """The validated (u_min, u_max) of `c`, shape (nu,) each (±inf allowed, NaN refused, u_min <= u_max)."""
    return check_bounds("ControlBounds.u_min", c.u_min, "ControlBounds.u_max", c.u_max, nu)


def check_spec(spec: OCPSpec, nx: int, nu: int, state_names: Sequence[str], has_segments: bool) -> None:
    """Raise :class:`ParameterError` unless `spec` fits a model of `nx` states and `nu` inputs.

    Parameters
    ----------
    spec : OCPSpec
        The problem.
    nx, nu : int
        The model's numbers of states and inputs.
    state_names : sequence of str
        The model's state names (for :class:`TerminalTarget`).
    has_segments : bool
        Whether the model knows its segment lengths (a TetherModel; needed by :class:`TensionBounds`).
    """
    for name, n in (("x0", nx), ("x_eq", nx), ("u_eq", nu), ("z_f", nx)):
        as_vector(f"spec.{name}", getattr(spec, name), n)
    for name, shape, check in (("Q", (nx, nx), check_symmetric_psd), ("R", (nu, nu), check_symmetric_pd),
                               ("S_f", (nx, nx), check_symmetric_psd)):  # the rules (and messages) of lqr
        check(f"spec.{name}", as_matrix(f"spec.{name}", getattr(spec, name), shape, complex_ok=False))
    for name, size in (("state_scale", nx), ("control_scale", nu)):
        a = getattr(spec, name)
        if a is not None and not np.all(as_vector(f"spec.{name}", a, size) > 0):
            raise ParameterError(f"`spec.{name}` must be positive; got {a}.")
    for c in spec.constraints:
        if isinstance(c, ControlBounds):
            control_bounds(c, nu)
        elif isinstance(c, TensionBounds):
            lo, hi = as_float("TensionBounds.t_min", c.t_min, allow_inf=True), as_float("TensionBounds.t_max", c.t_max, allow_inf=True)
            if not lo <= hi:
                raise ParameterError(f"`TensionBounds` must give t_min <= t_max (N); got {c.t_min} and {c.t_max}.")
            if not has_segments:
                raise ParameterError("`TensionBounds` needs a TetherModel (segment lengths).")
        elif isinstance(c, TerminalTarget):
            bad = [s for s in c.states if s not in state_names]
            if bad:
                raise ParameterError(f"`TerminalTarget.states` must be state names; got {bad} (states: {list(state_names)}).")
        elif isinstance(c, AngleOfAttackBounds):
            as_float("AngleOfAttackBounds.limit", c.limit, positive=True, unit="rad")
            if not has_segments:
                raise ParameterError("`AngleOfAttackBounds` needs a TetherModel (its alpha and beta outputs).")
        elif not isinstance(c, TetherSlack):
            raise ParameterError("`spec.constraints` items must be ControlBounds, TetherSlack, TensionBounds, TerminalTarget or "
                                 f"AngleOfAttackBounds; got {type(c).__name__}.")
    if isinstance(spec.inner_gain, np.ndarray):
        as_matrix("spec.inner_gain", spec.inner_gain, (nu, nx), complex_ok=False)
    if spec.warm_start is not None:
        xw, uw = spec.warm_start
        as_matrix("spec.warm_start[0] (x)", xw, (spec.N + 1, nx))
        as_matrix("spec.warm_start[1] (u)", uw, (spec.N, nu))


@dataclass(frozen=True)
class ConstraintReport:
    """How one named constraint ended up at the solver's point.

    Attributes
    ----------
    name : str
        The constraint's name (e.g. "control_bounds", "slack_intermediate").
    n_active : int
        Rows (or bounded variables) active: multiplier above 1e-8 of the largest, or within 1e-6 of a bound.
    n_total : int
        Rows (or bounded variables) of the constraint.
    active_times_s : tuple of float
        Times of the active rows (s, rounded to 1 ms), sorted, without repeats.
    multiplier_sum : float
        Sum of |multiplier| (cost per SI unit of the constraint).
    max_violation : float
        Worst violation (the constraint's SI unit).
    """

    name: str
    n_active: int
    n_total: int
    active_times_s: tuple[float, ...]
    multiplier_sum: float
    max_violation: float

    def as_dict(self) -> dict:
        """The earlier ``activity`` entry: a dict with the same keys, `active_times_s` a list."""
        d = asdict(self)
        d["active_times_s"] = list(self.active_times_s)
        return d


@dataclass(frozen=True, eq=False)
class OCPResult:
    """Result of :func:`~tether_ocp.ocp.solve_ocp`.

    Attributes
    ----------
    success : bool
        Whether the solver converged.
    status : str
        Ipopt's return status (fatrop: "Solve_Succeeded", "Maximum_Iterations_Exceeded" or "fatrop_return_flag_<k>").
    message : str
        The status, and on failure the worst-violated or conflicting constraints.
    iterations : int
        Solver iterations (-1 if it stopped with an evaluation error).
    solve_time : float
        Solver wall time (s).
    t : ndarray, shape (N+1,)
        Node times (s).
    x : ndarray, shape (N+1, nx)
        Node states (SI).
    u : ndarray, shape (N, nu)
        Controls, u[k] held on [t_k, t_{k+1}) (SI); with an inner gain the total input at the node,
        u_eq − K (x_k − x_eq) + c_k, which then varies over the interval with the state.
    cost : float
        Optimal index value: the J of :class:`OCPSpec`, with its ½ factors (half the sum that
        :func:`tether_ocp.lqr` and :class:`tether_ocp.mpc.LinearMPC` minimize for the same weights).
    multipliers : dict of str -> ndarray
        Each named constraint's multipliers (cost per SI unit of the constraint).
    reports : tuple of ConstraintReport
        Activity of each user constraint (not of dynamics, collocation, initial_state).
    violations : dict of str -> float
        Max violation per named constraint (its SI unit).
    timing : dict of str -> float
        Split between function evaluations and the solver (t_wall_*, s), build_s (NLP construction,
        including any JIT, s) and, for fatrop, fatrop_compute_sd_time (the Riccati solves) etc.
    state_names, input_names : tuple of str
        The model's names, for :attr:`trajectory`.
    state_units, input_units : tuple of str
        The model's units (empty for a LinearSystem).
    correction : ndarray, shape (N, nu) or (N+1, nu), or None
        With an inner gain: the optimised correction c_k, held on [t_k, t_{k+1}) (SI), or with the linear hold its
        node values (linear in between); with the linear hold and no gain the input at the nodes; else None.
    control_hold : str
        "zero" or "linear" (``OCPOptions.control_hold``).
    inner_gain : ndarray, shape (nu, nx), or None
        The inner gain K used (SI); None without one.
    x_eq, u_eq : ndarray or None
        The operating point of the inner law (SI).
    """

    success: bool
    status: str
    message: str
    iterations: int
    solve_time: float
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    cost: float
    multipliers: dict
    reports: tuple[ConstraintReport, ...]
    violations: dict
    timing: dict = field(default_factory=dict)
    state_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()
    state_units: tuple[str, ...] = ()
    input_units: tuple[str, ...] = ()
    correction: np.ndarray | None = None
    inner_gain: np.ndarray | None = None
    x_eq: np.ndarray | None = None
    u_eq: np.ndarray | None = None
    control_hold: str = "zero"

    def total_input(self, k: int, x, s: float = 0.0) -> np.ndarray:
        """The plan's input on interval `k` at state `x`, `s` into the interval (SI): u[k] held, or with an inner gain
        u_eq − K (x − x_eq) + c (c_k held, or with the linear hold interpolated between the nodes).

        Parameters
        ----------
        k : int
            Interval index, 0..N-1.
        x : array_like, shape (nx,)
            State (SI).
        s : float
            Time since the interval's start (s), in [0, t_{k+1} - t_k] (used by the linear hold).
        """
        c = self.correction
        if c is not None and self.control_hold == "linear":
            c = c[k] + (c[k + 1] - c[k]) * s / (self.t[k + 1] - self.t[k])
        elif c is not None:
            c = c[k]
        if self.inner_gain is None:
            return np.asarray(self.u[k] if c is None else c, float)
        return self.u_eq + c - self.inner_gain @ (np.asarray(x, float) - self.x_eq)

    @property
    def activity(self) -> list[dict]:
        """The reports as the earlier list of dicts (keys name, n_active, n_total, active_times_s, multiplier_sum, max_violation)."""
        return [r.as_dict() for r in self.reports]

    @property
    def constraints(self) -> dict[str, ConstraintReport]:
        """The reports by constraint name."""
        return {r.name: r for r in self.reports}

    @property
    def trajectory(self) -> Trajectory:
        """The node states and the controls at the nodes as a :class:`~tether_ocp.trajectory.Trajectory` (last control row repeated)."""
        u = np.vstack([self.u, self.u[-1:]]) if len(self.u) else np.zeros((len(self.t), len(self.input_names)))
        if self.correction is not None and len(self.u):  # the last node: its state under the last interval's law
            u[-1] = self.total_input(len(self.u) - 1, self.x[-1], self.t[-1] - self.t[-2])
        return Trajectory(self.t, self.x, u, self.state_names, self.input_names, self.state_units, self.input_units,
                          success=self.success, message=self.message or self.status, wall_time=self.solve_time,
                          info={"kind": "OCP", "status": self.status, "iterations": self.iterations, "cost": self.cost})

    def check(self, tol: float = 1e-6) -> "OCPResult":
        """Raise :class:`SolverError` naming the worst-violated constraints (or the failed status); else return self.

        Parameters
        ----------
        tol : float
            Largest violation accepted (the constraints' SI units).
        """
        worst = sorted(((v, k) for k, v in self.violations.items() if v > tol), reverse=True)
        if worst or not self.success:
            names = ", ".join(f"{k} (violation {v:.3g})" for v, k in worst[:3]) or "none violated"
            raise SolverError(f"OCP not solved: solver status {self.status!r}; worst constraints: {names}.")
        return self
