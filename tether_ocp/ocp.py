"""Constrained optimal control by direct multiple shooting on the nonlinear model (CasADi + Ipopt).

In: a :class:`~tether_ocp.model.TetherModel` (or a :class:`~tether_ocp.linearization.LinearSystem`,
for checks against the linear theory) and an :class:`OCPSpec`: horizon, N intervals with
piecewise-constant controls, the quadratic index of Eq. 16/20 on deviations from an operating
point, and named constraints that a study switches on and off. Out: an :class:`OCPResult` with
``success``, Ipopt's ``status``, ``message``, iterations, solve time, the trajectory, the
multipliers per named constraint and an activity report; ``check()`` raises with the worst-violated
named constraints. A failed solve is a result, never a traceback.

Integrator: fixed-step RK4 with `substeps` steps per interval (its accuracy against the CVODES
simulator is checked in the tests); the slack constraint can also be imposed at every RK4 substep.
Variables are scaled by the Bryson-type sizes in ``OCPSpec.state_scale`` / ``control_scale``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Literal, Sequence

import casadi as ca
import numpy as np

from .errors import ParameterError, SolverError
from .linearization import LinearSystem
from .model import TetherModel

__all__ = ["ControlBounds", "TetherSlack", "TensionBounds", "TerminalTarget", "OCPSpec", "OCPResult", "solve_ocp", "rk4_step"]


@dataclass(frozen=True)
class ControlBounds:
    """u_min <= u <= u_max on every interval (absolute values, SI). Name: "control_bounds"."""

    u_min: np.ndarray
    u_max: np.ndarray
    name: str = "control_bounds"


@dataclass(frozen=True)
class TetherSlack:
    """eps_j >= 0 on every segment at the nodes (and, with ``intermediate=True``, at every RK4 substep). Name: "slack"."""

    intermediate: bool = False
    name: str = "slack"


@dataclass(frozen=True)
class TensionBounds:
    """t_min <= EA eps_j / sigma_j <= t_max (N) at the nodes. Name: "tension"."""

    t_min: float = 0.0
    t_max: float = np.inf
    name: str = "tension"


@dataclass(frozen=True)
class TerminalTarget:
    """Hard terminal equality on the named states: x_N[name] = x_eq[name] + z_f[name]. Name: "terminal"."""

    states: tuple[str, ...] = ("theta_1", "phi_1")
    name: str = "terminal"


Constraint = ControlBounds | TetherSlack | TensionBounds | TerminalTarget


@dataclass(frozen=True, eq=False)
class OCPSpec:
    """The optimal control problem.

    minimize ½(δx_N − z_f)ᵀ S_f (δx_N − z_f) + ½ ∫ (δx − z_r)ᵀ Q (δx − z_r) + δuᵀ R δu dt, δx = x − x_eq, δu = u − u_eq,
    with u piecewise constant on N equal intervals of [0, t_f], x(0) = x0, and the `constraints`.

    Attributes
    ----------
    t_f : float, s.  N : int.  x0, x_eq : (nx,).  u_eq : (nu,).  Q, S_f : (nx, nx).  R : (nu, nu).  z_f : (nx,).
    z_r : callable t -> (nx,) or None (evaluated at the nodes; the running cost is integrated by RK4 with it held per interval).
    constraints : sequence of ControlBounds, TetherSlack, TensionBounds, TerminalTarget.
    substeps : RK4 steps per interval.
    state_scale, control_scale : (nx,), (nu,) typical deviation sizes used to scale the variables.
    warm_start : (x (N+1, nx), u (N, nu)) or None (then x0 held and u_eq).
    max_iter, tol : Ipopt options.
    hessian : "exact" (CasADi second derivatives) or "limited-memory" (Ipopt's L-BFGS).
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
    substeps: int = 10
    state_scale: np.ndarray | None = None
    control_scale: np.ndarray | None = None
    warm_start: tuple[np.ndarray, np.ndarray] | None = None
    max_iter: int = 500
    tol: float = 1e-8
    hessian: Literal["exact", "limited-memory"] = "exact"


@dataclass(frozen=True, eq=False)
class OCPResult:
    """Result of :func:`solve_ocp`.

    Attributes
    ----------
    success : bool.  status : Ipopt's return status.  message : str.  iterations : int.
    solve_time : s (Ipopt, wall).  t : (N+1,) node times.  x : (N+1, nx).  u : (N, nu).  cost : float.
    multipliers : dict name -> array of the constraint's multipliers.
    activity : list of dict (name, n_active, active_times_s, multiplier_sum, max_violation).
    violations : dict name -> max violation (constraint units).
    timing : dict with Ipopt's split between function evaluations and the solver.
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
    activity: list
    violations: dict
    timing: dict = field(default_factory=dict)

    def check(self, tol: float = 1e-6) -> "OCPResult":
        """Raise :class:`SolverError` naming the worst-violated constraints (or the failed status); else return self."""
        worst = sorted(((v, k) for k, v in self.violations.items() if v > tol), reverse=True)
        if worst or not self.success:
            names = ", ".join(f"{k} (violation {v:.3g})" for v, k in worst[:3]) or "none violated"
            raise SolverError(f"OCP not solved: Ipopt status {self.status!r}; worst constraints: {names}.")
        return self


def rk4_step(f, x, u, t, h, substeps):
    """`substeps` RK4 steps of xdot = f(x, u, t) over h; returns the end state and the intermediate states."""
    dt = h / substeps
    xs = []
    for k in range(substeps):
        tk = t + k * dt
        k1 = f(x, u, tk)
        k2 = f(x + dt / 2 * k1, u, tk + dt / 2)
        k3 = f(x + dt / 2 * k2, u, tk + dt / 2)
        k4 = f(x + dt * k3, u, tk + dt)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs.append(x)
    return x, xs


def _dynamics(model):
    if isinstance(model, TetherModel):
        return model.f_t, model.nx, model.nu, model.state_names, model.input_names
    if isinstance(model, LinearSystem):
        A, B, xe, ue = ca.DM(model.A), ca.DM(model.B), ca.DM(model.x_eq), ca.DM(model.u_eq)
        x, u, t = ca.SX.sym("x", A.shape[0]), ca.SX.sym("u", B.shape[1]), ca.SX.sym("t")
        f = ca.Function("f_lin", [x, u, t], [A @ (x - xe) + B @ (u - ue)])
        return f, A.shape[0], B.shape[1], model.state_names, model.input_names
    raise ParameterError(f"`model` must be a TetherModel or a LinearSystem; got {type(model).__name__}.")


def _validate(spec: OCPSpec, nx: int, nu: int):
    if not (np.isfinite(spec.t_f) and spec.t_f > 0):
        raise ParameterError(f"`spec.t_f` must be positive (s); got {spec.t_f!r}.")
    if not (isinstance(spec.N, int) and spec.N >= 1):
        raise ParameterError(f"`spec.N` must be an integer >= 1; got {spec.N!r}.")
    if not (isinstance(spec.substeps, int) and spec.substeps >= 1):
        raise ParameterError(f"`spec.substeps` must be an integer >= 1; got {spec.substeps!r}.")
    for name, shape in (("x0", (nx,)), ("x_eq", (nx,)), ("u_eq", (nu,)), ("z_f", (nx,)), ("Q", (nx, nx)), ("R", (nu, nu)), ("S_f", (nx, nx))):
        a = np.asarray(getattr(spec, name), dtype=float)
        if a.shape != shape:
            raise ParameterError(f"`spec.{name}` must have shape {shape}; got {a.shape}.")
        if not np.all(np.isfinite(a)):
            raise ParameterError(f"`spec.{name}` must be finite.")
    for c in spec.constraints:
        if not isinstance(c, (ControlBounds, TetherSlack, TensionBounds, TerminalTarget)):
            raise ParameterError(f"`spec.constraints` items must be ControlBounds, TetherSlack, TensionBounds or TerminalTarget; got {type(c).__name__}.")
        if isinstance(c, ControlBounds):
            lo, hi = np.asarray(c.u_min, float), np.asarray(c.u_max, float)
            if lo.shape != (nu,) or hi.shape != (nu,) or np.any(lo > hi):
                raise ParameterError(f"`ControlBounds` must give u_min <= u_max of shape ({nu},); got {lo} and {hi}.")


def solve_ocp(model: TetherModel | LinearSystem, spec: OCPSpec, *, verbose: bool = False, diagnose: bool = True) -> OCPResult:
    """Solve the OCP by direct multiple shooting with Ipopt. See :class:`OCPSpec`.

    When Ipopt reports an infeasible problem and `diagnose` is True, each named constraint is dropped
    in turn and the problem re-solved: the message then names the constraints whose removal makes it
    feasible (the conflicting ones).
    """
    f, nx, nu, xnames, unames = _dynamics(model)
    _validate(spec, nx, nu)
    N, h = spec.N, spec.t_f / spec.N
    xe, ue = np.asarray(spec.x_eq, float), np.asarray(spec.u_eq, float)
    Dx = np.ones(nx) if spec.state_scale is None else np.asarray(spec.state_scale, float)
    Du = np.ones(nu) if spec.control_scale is None else np.asarray(spec.control_scale, float)
    Q, R, S_f, z_f = (np.asarray(a, float) for a in (spec.Q, spec.R, spec.S_f, spec.z_f))
    eps_idx = [i for i, n in enumerate(xnames) if n.startswith("eps_")]
    sigma = model.sigma if isinstance(model, TetherModel) else None

    # one interval: RK4 on the state and the running cost (as an extra quadrature)
    xs, us, ts, zr = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("t"), ca.SX.sym("zr", nx)

    def aug(z, u, t):
        x = z[:nx]
        dx, du = x - xe - zr, u - ue
        return ca.vertcat(f(x, u, t), 0.5 * (ca.dot(dx, ca.DM(Q) @ dx) + ca.dot(du, ca.DM(R) @ du)))

    zend, zmid = rk4_step(aug, ca.vertcat(xs, 0), us, ts, h, spec.substeps)
    mids = ca.horzcat(*[zz[:nx] for zz in zmid[:-1]]) if spec.substeps > 1 else ca.SX(nx, 0)
    F = ca.Function("F", [xs, us, ts, zr], [zend[:nx], zend[nx], mids]).expand()
    Fm = F.map(N)

    # scaled decision variables
    XI = ca.MX.sym("xi", nx, N + 1)
    ETA = ca.MX.sym("eta", nu, N)
    X = ca.DM(xe) + ca.diag(ca.DM(Dx)) @ XI
    U = ca.DM(ue) + ca.diag(ca.DM(Du)) @ ETA
    tk = ca.DM(np.arange(N) * h).T
    ZR = np.zeros((nx, N)) if spec.z_r is None else np.column_stack([np.asarray(spec.z_r(k * h), float) for k in range(N)])
    Xn, L, M = Fm(X[:, :N], U, tk, ca.DM(ZR))
    miss = X[:, N] - ca.DM(xe) - ca.DM(z_f)
    J = ca.sum2(L) + 0.5 * ca.dot(miss, ca.DM(S_f) @ miss)

    g, lbg, ubg, groups = [], [], [], {}

    def add(name, expr, lo, hi, times):
        expr = ca.vec(expr)
        start = sum(int(e.numel()) for e in g)
        g.append(expr)
        n = int(expr.numel())
        lbg.append(np.broadcast_to(lo, (n,)).astype(float))
        ubg.append(np.broadcast_to(hi, (n,)).astype(float))
        groups[name] = (start, start + n, np.asarray(times, float))

    add("dynamics", (Xn - X[:, 1:]) / ca.DM(Dx), 0.0, 0.0, np.repeat(np.arange(1, N + 1) * h, nx))
    add("initial_state", (X[:, 0] - ca.DM(np.asarray(spec.x0, float))) / ca.DM(Dx), 0.0, 0.0, np.zeros(nx))
    for c in spec.constraints:
        if isinstance(c, ControlBounds):
            add(c.name, U, np.tile(np.asarray(c.u_min, float), N), np.tile(np.asarray(c.u_max, float), N), np.repeat(np.arange(N) * h, nu))
        elif isinstance(c, TetherSlack):
            add(c.name, X[eps_idx, 1:], 0.0, np.inf, np.repeat(np.arange(1, N + 1) * h, len(eps_idx)))
            if c.intermediate and spec.substeps > 1:
                sub = M[eps_idx, :]
                times = np.array([k * h + (s + 1) * h / spec.substeps for k in range(N) for s in range(spec.substeps - 1) for _ in eps_idx])
                add(c.name + "_intermediate", sub, 0.0, np.inf, times)
        elif isinstance(c, TensionBounds):
            if sigma is None:
                raise ParameterError("`TensionBounds` needs a TetherModel (segment lengths).")
            k_ax = model.params.tether.EA / sigma
            add(c.name, ca.diag(ca.DM(k_ax)) @ X[eps_idx, 1:], c.t_min, c.t_max, np.repeat(np.arange(1, N + 1) * h, len(eps_idx)))
        elif isinstance(c, TerminalTarget):
            idx = [xnames.index(s) for s in c.states]
            add(c.name, (X[idx, N] - ca.DM(xe[idx] + z_f[idx])) / ca.DM(Dx[idx]), 0.0, 0.0, np.full(len(idx), spec.t_f))

    w = ca.vertcat(ca.vec(XI), ca.vec(ETA))
    nlp = {"x": w, "f": J, "g": ca.vertcat(*g)}
    opts = {"ipopt.print_level": 5 if verbose else 0, "print_time": False, "ipopt.max_iter": spec.max_iter, "ipopt.tol": spec.tol,
            "ipopt.sb": "yes", "error_on_fail": False}
    if spec.hessian == "limited-memory":
        opts["ipopt.hessian_approximation"] = "limited-memory"
    elif spec.hessian != "exact":
        raise ParameterError(f"`spec.hessian` must be 'exact' or 'limited-memory'; got {spec.hessian!r}.")
    solver = ca.nlpsol("ocp", "ipopt", nlp, opts)
    if spec.warm_start is not None:
        xw, uw = (np.asarray(a, float) for a in spec.warm_start)
        if xw.shape != (N + 1, nx) or uw.shape != (N, nu):
            raise ParameterError(f"`spec.warm_start` must be (x (N+1, nx), u (N, nu)) = ({(N + 1, nx)}, {(N, nu)}); got {xw.shape}, {uw.shape}.")
    else:
        xw, uw = np.tile(np.asarray(spec.x0, float), (N + 1, 1)), np.tile(ue, (N, 1))
    w0 = np.concatenate([((xw - xe) / Dx).ravel(), ((uw - ue) / Du).ravel()])
    t0 = time.perf_counter()
    sol = solver(x0=w0, lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
    wall = time.perf_counter() - t0
    stats = solver.stats()
    wv = np.array(sol["x"]).ravel()
    x = xe + Dx * wv[: nx * (N + 1)].reshape(N + 1, nx)
    u = ue + Du * wv[nx * (N + 1):].reshape(N, nu)
    gv, lam = np.array(sol["g"]).ravel(), np.array(sol["lam_g"]).ravel()
    lo, hi = np.concatenate(lbg), np.concatenate(ubg)
    multipliers, activity, violations = {}, [], {}
    for name, (a, b, times) in groups.items():
        viol = np.maximum(lo[a:b] - gv[a:b], 0) + np.maximum(gv[a:b] - hi[a:b], 0)
        violations[name] = float(np.max(viol)) if b > a else 0.0
        multipliers[name] = lam[a:b]
        if name in ("dynamics", "initial_state"):
            continue
        span = np.where(np.isfinite(hi[a:b] - lo[a:b]), hi[a:b] - lo[a:b], np.maximum(1.0, np.abs(gv[a:b])))
        act = (np.abs(lam[a:b]) > 1e-8 * max(1.0, float(np.max(np.abs(lam))))) | (
            (np.minimum(np.abs(gv[a:b] - lo[a:b]), np.abs(gv[a:b] - hi[a:b])) <= 1e-6 * np.maximum(span, 1e-12)))
        activity.append({"name": name, "n_active": int(act.sum()), "n_total": int(b - a),
                         "active_times_s": sorted({round(float(t_), 3) for t_ in times[act]}),
                         "multiplier_sum": float(np.sum(np.abs(lam[a:b]))), "max_violation": violations[name]})
    status = str(stats.get("return_status", "unknown"))
    success = bool(stats.get("success", False))
    # name the worst-violated user constraint (relative to its scale); the dynamics are reported only if nothing else is violated
    named = {k: v for k, v in violations.items() if k not in ("dynamics", "initial_state")}
    worst = max(((v, k) for k, v in named.items() if v > 0), default=None) or max(((v, k) for k, v in violations.items()), default=(0.0, ""))
    message = status if success else f"{status}; worst-violated constraint: {worst[1]} (violation {worst[0]:.3g})"
    if not success and diagnose and spec.constraints and status in ("Infeasible_Problem_Detected", "Restoration_Failed"):
        culprits = []
        for c in spec.constraints:
            rest = tuple(o for o in spec.constraints if o is not c)
            probe = solve_ocp(model, replace(spec, constraints=rest, max_iter=min(spec.max_iter, 200)), diagnose=False)
            if probe.success:
                culprits.append(c.name)
        if culprits:
            message = (f"{status}; the constraints cannot all hold: dropping {' or '.join(culprits)} makes the problem feasible "
                       f"(worst violation at Ipopt's point: {worst[1]}, {worst[0]:.3g})")
            violations = {**violations, **{f"conflict:{name}": max(worst[0], 1.0) for name in culprits}}
    timing = {k: float(stats[k]) for k in ("t_wall_total", "t_wall_nlp_f", "t_wall_nlp_g", "t_wall_nlp_grad_f", "t_wall_nlp_jac_g",
                                           "t_wall_nlp_hess_l") if k in stats}
    return OCPResult(success=success, status=status, message=message, iterations=int(stats.get("iter_count", -1)), solve_time=wall,
                     t=np.arange(N + 1) * h, x=x, u=u, cost=float(sol["f"]), multipliers=multipliers, activity=activity,
                     violations=violations, timing=timing)
