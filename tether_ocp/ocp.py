"""Constrained optimal control by direct multiple shooting on the nonlinear model (CasADi + Ipopt or fatrop).

In: a :class:`~tether_ocp.model.TetherModel` (or a :class:`~tether_ocp.linearization.LinearSystem`,
for checks against the linear theory) and an :class:`OCPSpec`: horizon, N intervals with
piecewise-constant controls, the quadratic index of Eq. 16/20 on deviations from an operating
point, and named constraints that a study switches on and off. Out: an :class:`OCPResult` with
``success``, the solver's ``status``, ``message``, iterations, solve time, the trajectory, the
multipliers per named constraint and an activity report; ``check()`` raises with the worst-violated
named constraints. A failed solve is a result, never a traceback.

Integrators (``OCPSpec.integrator``; the accuracy of both against the CVODES simulator is checked in
the tests):

* ``"collocation"`` (default): on each shooting interval, `substeps` Gauss–Legendre collocation
  steps of `degree` points (A-stable, order 2·degree, no numerical damping of the lightly damped
  pitch mode). The stage values are lifted into the NLP (Albersmeyer & Diehl's lifted multiple
  shooting; algebraically the same as direct collocation), so every derivative Ipopt needs is a
  derivative of the 452-instruction right-hand side at one point. This is what makes the nonlinear
  OCP fast: the RK4 alternative differentiates a chain of 4·substeps right-hand sides per interval
  twice, which costs about 100x more per Ipopt iteration.
* ``"exponential"``: exponential collocation (Hochbruck & Ostermann 2010): the linearization at the
  operating point is integrated exactly by matrix exponentials (phi-functions), and only the
  remainder f - A (x - x_eq), which carries the controls and the nonlinearity, is interpolated at
  the Gauss points; the stage values are lifted as for collocation. The 18 s pitch mode, which
  20 s collocation steps cannot resolve, is then exact in its linear part: measured against the
  simulator, pitch attitude and rate within 1-2 % of their excursion at 25-50 s steps, where
  collocation is off by 60-70 % at 12.5 s and 260-470 % at 50 s (tests/test_ocp.py).
* ``"rk4"``: `substeps` classical RK4 steps per interval, the state and running cost integrated
  together (the shooting map is explicit; only the nodes are variables).

Solvers (``OCPSpec.solver``): ``"ipopt"`` (default, MUMPS sparse LDLᵀ) or ``"fatrop"`` (Vanroye et
al. 2023, shipped in the CasADi wheel): the same primal-dual interior point with filter line search,
but its Newton systems are solved by a Riccati recursion over the intervals. For that the variables
are ordered stage by stage (x_k, u_k, Z_k) and each interval's gap-closing rows x_{k+1} - F(...)
come first among its constraints; fatrop detects the structure from the Jacobian's sparsity. Its
cost per iteration grows with the cube of the variables per interval (controls plus lifted stage
values), so it pays off with few substeps per interval. Both return the same optimum (tested).
``OCPSpec.jit`` compiles the NLP's functions with the system C compiler (CasADi's JIT): measured 2-2.6x
faster derivatives at one collocation step per interval (none at two), for a build of 35-160 s.

The running cost is integrated by the integrator's own quadrature (Gauss weights, or RK4 on the
cost as an extra state). The slack constraint can also be imposed at the integrator's interior
points (collocation points or RK4 substeps). Bounds on single variables (control bounds, slack,
tension bounds at the nodes and at collocation points) are passed to Ipopt as variable bounds,
everything else as constraints. Variables are scaled by the Bryson-type sizes in
``OCPSpec.state_scale`` / ``control_scale``.
"""

from __future__ import annotations

import contextlib
import math
import tempfile
import time
from dataclasses import dataclass, field, replace
from typing import Literal, Sequence

import casadi as ca
import numpy as np

from .errors import ParameterError, SolverError
from .linearization import LinearSystem
from .model import TetherModel

__all__ = ["ControlBounds", "TetherSlack", "TensionBounds", "TerminalTarget", "OCPSpec", "OCPResult", "solve_ocp", "integrate_controls",
           "gauss_legendre", "rk4_step"]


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
    substeps : integration steps per interval (collocation steps, or RK4 steps).
    integrator : "collocation" (lifted Gauss–Legendre, the default), "exponential" (exponential collocation, the
        linearization integrated exactly) or "rk4" (explicit shooting map).
    degree : collocation points per collocation step (1..9; order 2·degree).
    state_scale, control_scale : (nx,), (nu,) typical deviation sizes used to scale the variables.
    warm_start : (x (N+1, nx), u (N, nu)) or None (then u_eq).
    stage_guess : how the collocation stage values of the initial guess are made from the warm-start nodes:
        "interpolate" (linearly between the nodes), "solve" (each interval's collocation equations solved
        from its warm-start node under its control, not chained, so the guess has zero collocation
        residuals and only the gaps between intervals open), or "auto" (default): "solve" for fatrop,
        "interpolate" for Ipopt. Measured on maneuver 1 at N = 50 / 100 / 200: fatrop 18 / 28 / (fails)
        iterations with "solve" against 19 / 45 / (fails); Ipopt 24 / 52 / 216 against 45 / 47 / 104.
    warm_start_replay : False (default): the warm-start node states are used as given. True: the initial guess is the warm-start
        controls replayed open loop from x0 through the OCP's own integrator, which satisfies the
        discretized dynamics exactly; use it for controls that are already piecewise constant on the
        same grid (a previous OCP solution). Controls sampled from a continuous feedback law drift
        open loop (measured on maneuver 1: 118 Ipopt iterations with replay against 32 without).
    max_iter, tol : the solver's iteration limit and tolerance.
    hessian : "exact" (CasADi second derivatives) or "limited-memory" (Ipopt's L-BFGS).
    ipopt_options : extra Ipopt options (names without the "ipopt." prefix), applied last.
    solver : "ipopt" (default) or "fatrop" (structure-exploiting, Riccati-based; exact Hessian and a lifted integrator only).
    fatrop_options : extra fatrop options (e.g. {"mu_init": 1e-2}), applied last.
    jit : compile the NLP functions with the C compiler before solving (needs gcc/cc; build time grows by tens of seconds).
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
    warm_start_replay: bool = False
    max_iter: int = 500
    tol: float = 1e-8
    hessian: Literal["exact", "gauss-newton", "limited-memory"] = "exact"
    integrator: Literal["exponential", "collocation", "rk4"] = "collocation"
    degree: int = 3
    ipopt_options: dict = field(default_factory=dict)
    solver: Literal["ipopt", "fatrop"] = "ipopt"
    fatrop_options: dict = field(default_factory=dict)
    jit: bool = False
    stage_guess: Literal["auto", "interpolate", "solve"] = "auto"


@dataclass(frozen=True, eq=False)
class OCPResult:
    """Result of :func:`solve_ocp`.

    Attributes
    ----------
    success : bool.  status : Ipopt's return status (fatrop: "Solve_Succeeded", "Maximum_Iterations_Exceeded" or
        "fatrop_return_flag_<k>").  message : str.  iterations : int.
    solve_time : s (solver, wall).  t : (N+1,) node times.  x : (N+1, nx).  u : (N, nu).  cost : float.
    multipliers : dict name -> array of the constraint's multipliers.
    activity : list of dict (name, n_active, active_times_s, multiplier_sum, max_violation).
    violations : dict name -> max violation (constraint units).
    timing : dict with the split between function evaluations and the solver (t_wall_*, s), build_s (the NLP
        construction, including any JIT compilation) and, for fatrop, fatrop_compute_sd_time (the Riccati solves) etc.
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
            raise SolverError(f"OCP not solved: solver status {self.status!r}; worst constraints: {names}.")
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


def gauss_legendre(degree: int):
    """Collocation coefficients on [0, 1] with the start point as node 0 and `degree` Gauss–Legendre points.

    Returns (tau (d,), C (d+1, d), D (d+1,), B (d+1,)): the interpolating polynomial through the
    start x_0 and the stage values Z_1..Z_d has derivative sum_r C[r, j] Z_r / h at tau_j, end value
    sum_r D[r] Z_r, and integral h sum_r B[r] g(Z_r) of a function g sampled at the points (B[0] = 0).
    """
    if not (isinstance(degree, int) and 1 <= degree <= 9):
        raise ParameterError(f"`degree` must be an integer in 1..9; got {degree!r}.")
    tau = np.concatenate([[0.0], (np.polynomial.legendre.leggauss(degree)[0] + 1.0) / 2.0])
    d = degree
    C, D, B = np.zeros((d + 1, d)), np.zeros(d + 1), np.zeros(d + 1)
    for j in range(d + 1):
        others = np.delete(tau, j)
        p = np.poly1d(np.poly(others)) / np.prod(tau[j] - others)
        D[j], C[j], B[j] = p(1.0), p.deriv()(tau[1:]), p.integ()(1.0)
    return tau[1:], C, D, B


def _validate(spec: OCPSpec, nx: int, nu: int):
    if not (np.isfinite(spec.t_f) and spec.t_f > 0):
        raise ParameterError(f"`spec.t_f` must be positive (s); got {spec.t_f!r}.")
    if not (isinstance(spec.N, int) and spec.N >= 1):
        raise ParameterError(f"`spec.N` must be an integer >= 1; got {spec.N!r}.")
    if not (isinstance(spec.substeps, int) and spec.substeps >= 1):
        raise ParameterError(f"`spec.substeps` must be an integer >= 1; got {spec.substeps!r}.")
    if spec.integrator not in ("exponential", "collocation", "rk4"):
        raise ParameterError(f"`spec.integrator` must be 'exponential', 'collocation' or 'rk4'; got {spec.integrator!r}.")
    if spec.hessian not in ("exact", "gauss-newton", "limited-memory"):
        raise ParameterError(f"`spec.hessian` must be 'exact', 'gauss-newton' or 'limited-memory'; got {spec.hessian!r}.")
    if not (isinstance(spec.degree, int) and 1 <= spec.degree <= 9):
        raise ParameterError(f"`spec.degree` must be an integer in 1..9; got {spec.degree!r}.")
    for name, shape in (("x0", (nx,)), ("x_eq", (nx,)), ("u_eq", (nu,)), ("z_f", (nx,)), ("Q", (nx, nx)), ("R", (nu, nu)), ("S_f", (nx, nx))):
        a = np.asarray(getattr(spec, name), dtype=float)
        if a.shape != shape:
            raise ParameterError(f"`spec.{name}` must have shape {shape}; got {a.shape}.")
        if not np.all(np.isfinite(a)):
            raise ParameterError(f"`spec.{name}` must be finite.")
    for name, size in (("state_scale", nx), ("control_scale", nu)):
        a = getattr(spec, name)
        if a is not None:
            a = np.asarray(a, dtype=float)
            if a.shape != (size,) or not np.all(np.isfinite(a) & (a > 0)):
                raise ParameterError(f"`spec.{name}` must be positive and finite, shape ({size},); got {a}.")
    for c in spec.constraints:
        if not isinstance(c, (ControlBounds, TetherSlack, TensionBounds, TerminalTarget)):
            raise ParameterError(f"`spec.constraints` items must be ControlBounds, TetherSlack, TensionBounds or TerminalTarget; got {type(c).__name__}.")
        if isinstance(c, ControlBounds):
            lo, hi = np.asarray(c.u_min, float), np.asarray(c.u_max, float)
            if lo.shape != (nu,) or hi.shape != (nu,) or np.any(lo > hi):
                raise ParameterError(f"`ControlBounds` must give u_min <= u_max of shape ({nu},); got {lo} and {hi}.")
        if isinstance(c, TensionBounds) and not c.t_min <= c.t_max:
            raise ParameterError(f"`TensionBounds` must give t_min <= t_max (N); got {c.t_min} and {c.t_max}.")
    for name in ("ipopt_options", "fatrop_options"):
        if not isinstance(getattr(spec, name), dict):
            raise ParameterError(f"`spec.{name}` must be a dict; got {type(getattr(spec, name)).__name__}.")
    if spec.stage_guess not in ("auto", "interpolate", "solve"):
        raise ParameterError(f"`spec.stage_guess` must be 'auto', 'interpolate' or 'solve'; got {spec.stage_guess!r}.")
    if spec.solver not in ("ipopt", "fatrop"):
        raise ParameterError(f"`spec.solver` must be 'ipopt' or 'fatrop'; got {spec.solver!r}.")
    if spec.solver == "fatrop" and not ca.has_nlpsol("fatrop"):
        raise ParameterError(f"`spec.solver='fatrop'` needs CasADi's fatrop plugin, which this casadi {ca.__version__} lacks.")
    if spec.solver == "fatrop" and spec.integrator == "rk4":  # measured: fatrop ran for many minutes on the RK4 NLP
        raise ParameterError("`spec.integrator` must be 'collocation' or 'exponential' with solver 'fatrop'; got 'rk4'.")
    if spec.solver == "fatrop" and spec.hessian != "exact":
        raise ParameterError(f"`spec.hessian` must be 'exact' with solver 'fatrop'; got {spec.hessian!r}.")


def _jacobian_at(f, nx, nu, xe, ue):
    """df/dx at the operating point (x_eq, u_eq, t = 0), by CasADi AD (exact)."""
    xs, us, ts = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("t")
    J = ca.Function("dfdx", [xs, us, ts], [ca.jacobian(f(xs, us, ts), xs)])
    return np.array(J(xe, ue, 0.0))


def phi_functions(M: np.ndarray, k: int) -> list[np.ndarray]:
    """[e^M, phi_1(M), ..., phi_k(M)], phi_j(z) = sum_i z^i / (i + j)!, from one exponential of the augmented
    block matrix [[M, I, 0, ...], [0, 0, I, ...], ..., [0, ...]] (Saad 1992; Sidje 1998, Expokit), whose
    first block row is exactly that list."""
    from scipy.linalg import expm

    n = M.shape[0]
    big = np.zeros((n * (k + 1), n * (k + 1)))
    big[:n, :n] = M
    for i in range(k):
        big[i * n:(i + 1) * n, (i + 1) * n:(i + 2) * n] = np.eye(n)
    top = expm(big)[:n]
    return [top[:, i * n:(i + 1) * n] for i in range(k + 1)]


def _exponential_collocation(A, Dx, hs, tau):
    """Coefficients of exponential collocation (Hochbruck & Ostermann, Acta Numerica 2010, Sec. 2.3) on one step hs.

    x(t_k + s) - x_eq = e^{A s} (x_k - x_eq) + int_0^s e^{A (s - r)} g(r) dr, with g = f - A (x - x_eq) (the
    control's effect and the nonlinear remainder) replaced by its polynomial interpolant through the d
    points t_k + tau_l hs. At s = tau_j hs (j < d) and s = hs (j = d): x - x_eq = E[j] (x_k - x_eq) + sum_l
    W[j][l] g_l. The linear part, including the lightly damped 18 s pitch mode, is integrated exactly
    whatever the step; only the interpolation of g is approximate. Computed in the scaled coordinates
    x / Dx (A's entries span many decades in SI) and returned in SI.
    """
    d = tau.size
    a = np.linalg.inv(np.vander(tau, d, increasing=True))  # l-th Lagrange basis polynomial: sum_m a[m, l] sigma^m
    As = A * (1.0 / Dx)[:, None] * Dx[None, :]
    E, W = [], []
    for T in list(tau * hs) + [hs]:
        ph = phi_functions(As * T, d)
        # int_0^T e^{A (T - r)} (r / hs)^m dr = m! T^{m+1} / hs^m phi_{m+1}(A T)
        mom = [math.factorial(m) * T ** (m + 1) / hs**m * ph[m + 1] for m in range(d)]
        E.append(Dx[:, None] * ph[0] / Dx[None, :])
        W.append([Dx[:, None] * sum(a[m, l] * mom[m] for m in range(d)) / Dx[None, :] for l in range(d)])
    return E, W


def _interval(f, nx, nu, spec, xe, ue, Q, R, Dx):
    """One shooting interval: (F, stage_solver, interior offsets (s), Dx as DM).

    Collocation: F(x_k, Z (nx, n_in), u, t_k, z_r at the stage points) -> (x_end, running cost, scaled
    collocation residuals (nx, n_in)); stage_solver solves the residuals for Z given (x_k, u, t_k).
    RK4: F(x_k, u, t_k, z_r) -> (x_end, running cost, substep states (nx, S - 1)); stage_solver None.
    """
    colloc = spec.integrator != "rk4"  # lifted stage values (collocation or exponential collocation)
    h, S = spec.t_f / spec.N, spec.substeps
    hs = h / S
    # interior times of one interval (collocation points, or RK4 substep ends before the interval end)
    if colloc:
        tau, C, Dc, Bq = gauss_legendre(spec.degree)
        offsets = np.array([(i + tj) * hs for i in range(S) for tj in tau])
    else:
        offsets = np.arange(1, S) * hs
    n_in = offsets.size
    xs, us, ts = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("t")
    Qd, Rd, xed, ued, Dxd = ca.DM(Q), ca.DM(R), ca.DM(xe), ca.DM(ue), ca.DM(Dx)

    def running(x, u, zr):
        dx, du = x - xed - zr, u - ued
        return 0.5 * (ca.dot(dx, Qd @ dx) + ca.dot(du, Rd @ du))

    if colloc:
        d = spec.degree
        Zs, ZRs = ca.SX.sym("z", nx, n_in), ca.SX.sym("zr", nx, n_in)
        res, L, xa = [], 0, xs
        if spec.integrator == "exponential":
            A = _jacobian_at(f, nx, nu, xe, ue)
            E, W = _exponential_collocation(A, np.asarray(Dx, float), hs, tau)
            A, E, W = ca.DM(A), [ca.DM(e) for e in E], [[ca.DM(w) for w in row] for row in W]
        for i in range(S):
            pts = [xa] + [Zs[:, i * d + j] for j in range(d)]
            tj = [ts + (i + tau[j]) * hs for j in range(d)]
            if spec.integrator == "exponential":
                # the linearization integrated exactly, the remainder f - A (x - x_eq) interpolated at the points
                g = [f(pts[j + 1], us, tj[j]) - A @ (pts[j + 1] - xed) for j in range(d)]
                ends = [xed + E[j] @ (xa - xed) + sum(W[j][l] @ g[l] for l in range(d)) for j in range(d + 1)]
                res.extend((pts[j + 1] - ends[j]) / Dxd for j in range(d))
                x_next = ends[d]
            else:
                for j in range(d):
                    slope = sum(C[r, j] * pts[r] for r in range(d + 1))
                    res.append((slope - hs * f(pts[j + 1], us, tj[j])) / Dxd)
                x_next = sum(Dc[r] * pts[r] for r in range(d + 1))
            for j in range(d):
                L = L + hs * Bq[j + 1] * running(pts[j + 1], us, ZRs[:, i * d + j])
            xa = x_next
        F = ca.Function("F", [xs, Zs, us, ts, ZRs], [xa, L, ca.horzcat(*res)]).expand()
        zv = ca.SX.sym("zv", nx * n_in)
        Rz = ca.Function("Rz", [zv, xs, us, ts], [ca.vec(F(xs, ca.reshape(zv, nx, n_in), us, ts, ca.DM.zeros(nx, n_in))[2])])
        stage_solver = ca.rootfinder("collocation_step", "newton", Rz, {"error_on_fail": False, "abstol": 1e-10, "max_iter": 50})
    else:
        zr = ca.SX.sym("zr", nx)

        def aug(z, u, t):
            return ca.vertcat(f(z[:nx], u, t), running(z[:nx], u, zr))

        zend, zmid = rk4_step(aug, ca.vertcat(xs, 0), us, ts, h, S)
        mids = ca.horzcat(*[zz[:nx] for zz in zmid[:-1]]) if S > 1 else ca.SX(nx, 0)
        F = ca.Function("F", [xs, us, ts, zr], [zend[:nx], zend[nx], mids]).expand()
    if not colloc:
        stage_solver = None
    return F, stage_solver, offsets, Dxd


def _variable_order(solver: str, nx: int, nu: int, N: int, n_in: int) -> np.ndarray:
    """`pos`: position in the solver's variable vector of each logical variable [nodes (nx, N+1), controls (nu, N),
    stage values (nx, N n_in)], column-major. Ipopt: the identity. fatrop: stage by stage, x_k, u_k, Z_k, ..., x_N
    (its Riccati recursion reads the stages from this order; everything but x_k in a stage is a "control")."""
    n = nx * (N + 1) + nu * N + nx * N * n_in
    if solver != "fatrop":
        return np.arange(n)
    nX, nU = nx * (N + 1), nu * N
    order = []  # logical indices in solver order
    for k in range(N):
        order += list(range(k * nx, (k + 1) * nx)) + list(range(nX + k * nu, nX + (k + 1) * nu))
        order += list(range(nX + nU + k * nx * n_in, nX + nU + (k + 1) * nx * n_in))
    order += list(range(N * nx, (N + 1) * nx))
    pos = np.empty(n, int)
    pos[np.asarray(order)] = np.arange(n)  # solver[j] = logical[order[j]]  <=>  logical[i] = solver[pos[i]]
    return pos


def _ipopt_options(spec: OCPSpec, verbose: bool) -> dict:
    opts = {"ipopt.print_level": 5 if verbose else 0, "print_time": False, "ipopt.max_iter": spec.max_iter, "ipopt.tol": spec.tol,
            "ipopt.sb": "yes", "error_on_fail": False, "expand": True,
            # MUMPS' default pivot tolerance (1e-6) misjudges the KKT inertia of these problems (the node
            # states carry no curvature), so Ipopt regularizes a convex QP by 1e4 and crawls: measured
            # 100+ iterations on the linear model where 1e-4 gives the one-step QP solution
            "ipopt.mumps_pivtol": 1e-4,
            # Ipopt relaxes variable bounds by 1e-8 of their (scaled) size; project the answer back onto them
            "ipopt.honor_original_bounds": "yes"}
    opts.update({f"ipopt.{k}": v for k, v in spec.ipopt_options.items()})
    return opts


def _solves_stages(spec: OCPSpec) -> bool:
    """stage_guess "auto": solved stage values for fatrop, interpolated for Ipopt (measured on maneuver 1, N = 50 /
    100 / 200: fatrop 18 / 28 / - iterations against 19 / 45 / -; Ipopt 24 / 52 / 216 against 45 / 47 / 104)."""
    return spec.stage_guess == "solve" or (spec.stage_guess == "auto" and spec.solver == "fatrop")


def _stage_guess(F, stage_solver, xw, uw, h, N, nx, n_in, stage_t):
    """Stage values for the initial guess: on each interval, the collocation equations solved from the warm-start
    node x_k under u_k (not chained from interval to interval, so no open-loop drift); where a solve fails, the
    nodes linearly interpolated. Starts Ipopt/fatrop with zero collocation residuals and only the gaps open."""
    tn = np.arange(N + 1) * h
    zw = np.column_stack([np.interp(stage_t, tn, xw[:, i]) for i in range(nx)])
    for k in range(N if stage_solver is not None else 0):
        try:
            zk = np.array(stage_solver(zw[k * n_in:(k + 1) * n_in].ravel(), xw[k], uw[k], k * h)).reshape(n_in, nx)
        except RuntimeError:
            continue
        if stage_solver.stats().get("success", False) and np.all(np.isfinite(zk)):
            zw[k * n_in:(k + 1) * n_in] = zk
    return zw


def _replay(F, stage_solver, x0, u, h, N, nx, n_in):
    """Integrate the discretized dynamics from x0 with the controls u: (x (N+1, nx), stage values (N n_in, nx), ok)."""
    x = np.empty((N + 1, nx))
    z = np.empty((N * n_in, nx)) if stage_solver is not None else None
    x[0] = x0
    try:
        for k in range(N):
            if stage_solver is not None:
                zk = np.array(stage_solver(np.tile(x[k], n_in), x[k], u[k], k * h)).reshape(n_in, nx)
                if not stage_solver.stats().get("success", False):
                    return x, z, False
                z[k * n_in:(k + 1) * n_in] = zk
                x[k + 1] = np.array(F(x[k], zk.T, u[k], k * h, np.zeros((nx, n_in)))[0]).ravel()
            else:
                x[k + 1] = np.array(F(x[k], u[k], k * h, np.zeros(nx))[0]).ravel()
    except RuntimeError:
        return x, z, False
    ok = bool(np.all(np.isfinite(x)) and (z is None or np.all(np.isfinite(z))))
    return x, z, ok


class _Bounds:
    """Variable bounds lbx/ubx (scaled variables) built from named constraints; remembers who set what."""

    def __init__(self, n):
        self.lo, self.hi = np.full(n, -np.inf), np.full(n, np.inf)
        self.items = {}  # name -> (indices, lo, hi (physical), scale, times)

    def add(self, name, idx, lo, hi, offset, scale, times):
        idx = np.asarray(idx, int)
        lo, hi, offset, scale = (np.broadcast_to(np.asarray(v, float), idx.shape).copy() for v in (lo, hi, offset, scale))
        self.lo[idx] = np.maximum(self.lo[idx], (lo - offset) / scale)
        self.hi[idx] = np.minimum(self.hi[idx], (hi - offset) / scale)
        new = (idx, lo, hi, offset, scale, np.asarray(times, float))
        prev = self.items.get(name)  # the same name twice: one constraint over both sets
        self.items[name] = new if prev is None else tuple(np.concatenate([p, q]) for p, q in zip(prev, new))


def integrate_controls(model: TetherModel | LinearSystem, spec: OCPSpec, u) -> np.ndarray:
    """The OCP's own discretized dynamics: x at the N + 1 nodes from spec.x0 under piecewise-constant `u` (N, nu).

    The same integrator (``spec.integrator``, ``substeps``, ``degree``) that :func:`solve_ocp`
    imposes as constraints; use it to check that integrator against the simulator. Raises
    :class:`SolverError` if a collocation step cannot be solved.
    """
    f, nx, nu, _, _ = _dynamics(model)
    _validate(spec, nx, nu)
    u = np.asarray(u, dtype=float)
    if u.shape != (spec.N, nu) or not np.all(np.isfinite(u)):
        raise ParameterError(f"`u` must be finite with shape (N, nu) = ({spec.N}, {nu}); got {u.shape}.")
    Dx = np.ones(nx) if spec.state_scale is None else np.asarray(spec.state_scale, float)
    F, stage_solver, offsets, _ = _interval(f, nx, nu, spec, np.asarray(spec.x_eq, float), np.asarray(spec.u_eq, float),
                                            np.asarray(spec.Q, float), np.asarray(spec.R, float), Dx)
    x, _, ok = _replay(F, stage_solver, np.asarray(spec.x0, float), u, spec.t_f / spec.N, spec.N, nx,
                       offsets.size if stage_solver is not None else 0)
    if not ok:
        raise SolverError("integrate_controls: a collocation step did not converge (Newton) or the state left the model's range.")
    return x


def solve_ocp(model: TetherModel | LinearSystem, spec: OCPSpec, *, verbose: bool = False, diagnose: bool = True) -> OCPResult:
    """Solve the OCP by direct multiple shooting with Ipopt (or fatrop, ``spec.solver``). See :class:`OCPSpec` and the module docstring.

    When the solver reports an infeasible problem (fatrop: any failure but the iteration limit) and `diagnose` is True, each named constraint is dropped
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
    if spec.warm_start is not None:
        xw, uw = (np.asarray(a, float) for a in spec.warm_start)
        if xw.shape != (N + 1, nx) or uw.shape != (N, nu):
            raise ParameterError(f"`spec.warm_start` must be (x (N+1, nx), u (N, nu)) = ({(N + 1, nx)}, {(N, nu)}); got {xw.shape}, {uw.shape}.")
        if not (np.all(np.isfinite(xw)) and np.all(np.isfinite(uw))):
            raise ParameterError("`spec.warm_start` must be finite.")
    else:
        xw, uw = np.tile(np.asarray(spec.x0, float), (N + 1, 1)), np.tile(ue, (N, 1))
    for c in spec.constraints:
        if isinstance(c, TensionBounds) and sigma is None:
            raise ParameterError("`TensionBounds` needs a TetherModel (segment lengths).")
        if isinstance(c, TerminalTarget):
            bad = [s for s in c.states if s not in xnames]
            if bad:
                raise ParameterError(f"`TerminalTarget.states` must be state names; got {bad} (states: {list(xnames)}).")
    t_build = time.perf_counter()

    colloc = spec.integrator != "rk4"  # lifted stage values
    F, stage_solver, offsets, Dxd = _interval(f, nx, nu, spec, xe, ue, Q, R, Dx)
    n_in = offsets.size
    xed, ued = ca.DM(xe), ca.DM(ue)
    stage_t = (np.arange(N)[:, None] * h + offsets[None, :]).ravel()  # (N * n_in,)
    if spec.z_r is None:
        zr_nodes, zr_stage = np.zeros((nx, N)), np.zeros((nx, N * n_in))
    else:
        zr_nodes = np.column_stack([np.asarray(spec.z_r(k * h), float) for k in range(N)])
        zr_stage = np.column_stack([np.asarray(spec.z_r(t), float) for t in stage_t]) if colloc else np.zeros((nx, 0))
        if zr_nodes.shape != (nx, N):
            raise ParameterError(f"`spec.z_r(t)` must return shape ({nx},); got {zr_nodes.shape[0]} rows.")

    Fm = F.map(N)

    # scaled decision variables: nodes, controls, (collocation) stage values
    nX, nU, nZ = nx * (N + 1), nu * N, (nx * N * n_in if colloc else 0)
    # logical order [nodes, controls, stage values]; the solver's vector is a permutation of it (`pos`):
    # the same for Ipopt, stage by stage (x_k, u_k, Z_k) for fatrop's Riccati structure
    pos = _variable_order(spec.solver, nx, nu, N, n_in if colloc else 0)
    w = ca.MX.sym("w", nX + nU + nZ)
    wl = w[pos.tolist()]
    XI, ETA = ca.reshape(wl[:nX], nx, N + 1), ca.reshape(wl[nX:nX + nU], nu, N)
    ZI = ca.reshape(wl[nX + nU:], nx, N * n_in) if colloc else None
    X = xed + ca.diag(Dxd) @ XI
    U = ued + ca.diag(ca.DM(Du)) @ ETA
    tk = ca.DM(np.arange(N) * h).T
    if colloc:
        Z = ca.repmat(xed, 1, N * n_in) + ca.diag(Dxd) @ ZI
        Xn, L, RES = Fm(X[:, :N], Z, U, tk, ca.DM(zr_stage))
    else:
        Xn, L, M = Fm(X[:, :N], U, tk, ca.DM(zr_nodes))
    miss = X[:, N] - xed - ca.DM(z_f)
    J = ca.sum2(L) + 0.5 * ca.dot(miss, ca.DM(S_f) @ miss)

    g, lbg, ubg, groups, stage_of, gap = [], [], [], {}, [], []

    def add(name, expr, lo, hi, times, stage):
        """A named group of constraint rows; `stage` (per row) is the shooting interval it belongs to (N: the end)."""
        expr = ca.vec(expr)
        start = sum(int(e.numel()) for e in g)
        g.append(expr)
        n = int(expr.numel())
        lbg.append(np.broadcast_to(lo, (n,)).astype(float))
        ubg.append(np.broadcast_to(hi, (n,)).astype(float))
        groups[name] = (start, start + n, np.asarray(times, float))
        stage_of.append(np.broadcast_to(stage, (n,)))
        gap.append(np.full(n, name == "dynamics"))

    # x_{k+1} - F(x_k, ...): identity in the next node (fatrop's gap-closing form)
    add("dynamics", (X[:, 1:] - Xn) / Dxd, 0.0, 0.0, np.repeat(np.arange(1, N + 1) * h, nx), np.repeat(np.arange(N), nx))
    if colloc:
        add("collocation", RES, 0.0, 0.0, np.repeat(stage_t, nx), np.repeat(np.arange(N), nx * n_in))
    add("initial_state", (X[:, 0] - ca.DM(np.asarray(spec.x0, float))) / Dxd, 0.0, 0.0, np.zeros(nx), 0)

    bounds = _Bounds(nX + nU + nZ)
    node_idx = lambda rows, cols: (np.asarray(cols)[None, :] * nx + np.asarray(rows)[:, None]).T.ravel()  # noqa: E731 (column-major)
    eps_nodes = node_idx(eps_idx, np.arange(1, N + 1))
    eps_node_times = np.repeat(np.arange(1, N + 1) * h, len(eps_idx))
    eps_stage = nX + nU + node_idx(eps_idx, np.arange(N * n_in)) if colloc else None
    eps_stage_times = np.repeat(stage_t, len(eps_idx))
    for c in spec.constraints:
        if isinstance(c, ControlBounds):
            idx = nX + np.arange(nU)
            bounds.add(c.name, idx, np.tile(np.asarray(c.u_min, float), N), np.tile(np.asarray(c.u_max, float), N),
                       np.tile(ue, N), np.tile(Du, N), np.repeat(np.arange(N) * h, nu))
        elif isinstance(c, (TetherSlack, TensionBounds)):
            if isinstance(c, TetherSlack):
                lo_t, hi_t, k_ax = 0.0, np.inf, np.ones(len(eps_idx))
            else:  # tension EA eps / sigma between t_min and t_max <=> eps between t_min / k and t_max / k
                k_ax = model.params.tether.EA / np.asarray(sigma, float)
                lo_t, hi_t = c.t_min, c.t_max
            lo_e, hi_e = np.tile(lo_t / k_ax, N), np.tile(hi_t / k_ax, N)
            bounds.add(c.name, eps_nodes, lo_e, hi_e, np.tile(xe[eps_idx], N), np.tile(Dx[eps_idx], N), eps_node_times)
            if isinstance(c, TetherSlack) and c.intermediate and n_in:
                if colloc:
                    lo_s, hi_s = np.tile(lo_t / k_ax, N * n_in), np.tile(hi_t / k_ax, N * n_in)
                    bounds.add(c.name + "_intermediate", eps_stage, lo_s, hi_s, np.tile(xe[eps_idx], N * n_in),
                               np.tile(Dx[eps_idx], N * n_in), eps_stage_times)
                else:
                    add(c.name + "_intermediate", M[eps_idx, :], 0.0, np.inf, eps_stage_times,
                        np.repeat(np.arange(N * (spec.substeps - 1)) // (spec.substeps - 1), len(eps_idx)))
        elif isinstance(c, TerminalTarget):
            idx = [xnames.index(s_) for s_ in c.states]
            add(c.name, (X[idx, N] - ca.DM(xe[idx] + z_f[idx])) / ca.DM(Dx[idx]), 0.0, 0.0, np.full(len(idx), spec.t_f), N)

    # constraint rows in the solver's order: interval by interval, the gap-closing rows x_{k+1} - F first, then
    # the interval's other rows (fatrop's stage structure; a stable sort keeps each group's own order). `row`
    # maps the solver's rows back to the named groups.
    stage_of, gap = np.concatenate(stage_of), np.concatenate(gap)
    row = np.argsort(2 * stage_of + ~gap, kind="stable") if spec.solver == "fatrop" else np.arange(stage_of.size)
    lbg_s, ubg_s = np.concatenate(lbg)[row], np.concatenate(ubg)[row]
    nlp = {"x": w, "f": J, "g": ca.vertcat(*g)[row.tolist()]}
    if spec.solver == "fatrop":
        opts = {"fatrop": {"print_level": 10 if verbose else 0, "max_iter": spec.max_iter, "tol": spec.tol, **spec.fatrop_options},
                "structure_detection": "auto", "equality": [bool(e) for e in lbg_s == ubg_s], "print_time": False,
                "error_on_fail": False, "expand": True}
    else:
        opts = _ipopt_options(spec, verbose)
    if spec.hessian == "limited-memory":
        opts["ipopt.hessian_approximation"] = "limited-memory"
    elif spec.hessian == "gauss-newton":  # the objective's Hessian alone (constraint curvature dropped)
        sigma_f = ca.MX.sym("lam_f")
        H_J = ca.triu(ca.hessian(J, w)[0])
        if colloc:  # the index is quadratic in the variables: its Hessian is a constant, evaluate it once
            H_J = ca.Function("H_J", [w], [H_J]).expand()(ca.DM.zeros(w.numel()))
            H_J = ca.sparsify(H_J)
        opts["hess_lag"] = ca.Function("nlp_hess_l", {"x": w, "lam_f": sigma_f, "hess_gamma_x_x": sigma_f * H_J},
                                       ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
    try:
        if spec.jit:
            # keep the mapped interval functions (not one expanded graph) and compile them with the C compiler;
            # CasADi writes the generated C sources to the working directory, so compile in a scratch one
            opts.update({"expand": False, "jit": True, "compiler": "shell", "jit_cleanup": True,
                         "jit_options": {"flags": ["-O1"], "verbose": False}})
            with tempfile.TemporaryDirectory(prefix="tether_ocp_jit_") as scratch, contextlib.chdir(scratch):
                solver = ca.nlpsol("ocp", spec.solver, nlp, opts)
        else:
            solver = ca.nlpsol("ocp", spec.solver, nlp, opts)
    except RuntimeError as err:
        if not spec.jit:
            raise
        raise SolverError(f"`spec.jit=True` needs a working C compiler (CasADi's 'shell' JIT, gcc or cc on the PATH); "
                          f"compiling the NLP failed: {str(err).splitlines()[-1][:300]}") from err

    zw = None
    if spec.warm_start_replay:
        xr, zr_, ok = _replay(F, stage_solver if colloc else None, np.asarray(spec.x0, float), uw, h, N, nx, n_in)
        if ok:
            xw, zw = xr, zr_
    w0 = [((xw - xe) / Dx).ravel(), ((uw - ue) / Du).ravel()]
    if colloc:
        if zw is None:
            zw = _stage_guess(F, stage_solver if _solves_stages(spec) else None, xw, uw, h, N, nx, n_in, stage_t)
        w0.append(((zw - xe) / Dx).ravel())
    w0 = np.clip(np.concatenate(w0), bounds.lo, bounds.hi)
    inv = np.empty_like(pos)
    inv[pos] = np.arange(pos.size)  # logical vector = solver vector[pos]; solver vector = logical vector[inv]
    build_time = time.perf_counter() - t_build
    t0 = time.perf_counter()
    try:
        sol = solver(x0=w0[inv], lbx=bounds.lo[inv], ubx=bounds.hi[inv], lbg=lbg_s, ubg=ubg_s)
    except RuntimeError as err:  # CasADi raises on evaluation errors (NaN in the model) even with error_on_fail False
        wall = time.perf_counter() - t0
        return OCPResult(success=False, status="Evaluation_Error", message=f"{spec.solver} stopped: {str(err).splitlines()[-1][:300]}",
                         iterations=-1, solve_time=wall, t=np.arange(N + 1) * h, x=xw, u=uw, cost=float("nan"), multipliers={},
                         activity=[], violations={}, timing={"build_s": build_time})
    wall = time.perf_counter() - t0
    stats = solver.stats()
    wv = np.array(sol["x"]).ravel()[pos]
    x = xe + Dx * wv[:nX].reshape(N + 1, nx)
    u = ue + Du * wv[nX:nX + nU].reshape(N, nu)
    gv, lam = np.empty(row.size), np.empty(row.size)
    gv[row], lam[row] = np.array(sol["g"]).ravel(), np.array(sol["lam_g"]).ravel()
    lam_x = np.array(sol["lam_x"]).ravel()[pos]
    lo, hi = np.concatenate(lbg), np.concatenate(ubg)
    lam_max = max(1.0, float(np.max(np.abs(lam), initial=0.0)), float(np.max(np.abs(lam_x), initial=0.0)))
    multipliers, activity, violations = {}, [], {}

    def report(name, val, blo, bhi, lam_test, mult, times, own=True):
        """Record the constraint's worst violation, multipliers and, for a user constraint, its activity."""
        viol = np.maximum(blo - val, 0) + np.maximum(val - bhi, 0)
        violations[name] = float(np.max(viol)) if val.size else 0.0
        multipliers[name] = mult
        if name in ("dynamics", "collocation", "initial_state"):
            return
        span = np.where(np.isfinite(bhi - blo), bhi - blo, np.maximum(1.0, np.abs(val)))
        near = np.minimum(np.abs(val - blo), np.abs(val - bhi)) <= 1e-6 * np.maximum(span, 1e-12)
        act = own & ((np.abs(lam_test) > 1e-8 * lam_max) | near)
        activity.append({"name": name, "n_active": int(act.sum()), "n_total": int(val.size),
                         "active_times_s": sorted({round(float(t_), 3) for t_ in times[act]}),
                         "multiplier_sum": float(np.sum(np.abs(mult))), "max_violation": violations[name]})

    for name, (a, b, times) in groups.items():
        report(name, gv[a:b], lo[a:b], hi[a:b], lam[a:b], lam[a:b], times)
    for name, (idx, blo, bhi, off, scl, times) in bounds.items.items():
        # a bound's multiplier belongs to this constraint where its own bound is the one in force (lam < 0: lower, > 0: upper)
        lam_i = lam_x[idx]
        own_lo = np.isclose((blo - off) / scl, bounds.lo[idx], rtol=1e-12, atol=0.0)
        own_hi = np.isclose((bhi - off) / scl, bounds.hi[idx], rtol=1e-12, atol=0.0)
        own = np.where(lam_i < 0, own_lo, np.where(lam_i > 0, own_hi, own_lo | own_hi))
        # physical value of the bounded variable; multipliers as cost per unit of the constraint (SI)
        report(name, off + scl * wv[idx], blo, bhi, lam_i, np.where(own, lam_i, 0.0) / scl, times, own)
    success = bool(stats.get("success", False))
    iterations = int(stats.get("iter_count", -1))
    if spec.solver == "fatrop":  # fatrop reports an integer flag; name the two cases we can tell apart for sure
        flag = int(stats.get("fatrop", {}).get("return_flag", -1))
        status = ("Solve_Succeeded" if success else "Maximum_Iterations_Exceeded" if iterations >= opts["fatrop"]["max_iter"]
                  else f"fatrop_return_flag_{flag}")
    else:
        status = str(stats.get("return_status", "unknown"))
    # name the worst-violated user constraint (relative to its scale); the dynamics are reported only if nothing else is violated
    named = {k: v for k, v in violations.items() if k not in ("dynamics", "collocation", "initial_state")}
    worst = max(((v, k) for k, v in named.items() if v > 0), default=None) or max(((v, k) for k, v in violations.items()), default=(0.0, ""))
    message = status if success else f"{status}; worst-violated constraint: {worst[1]} (violation {worst[0]:.3g})"
    if not success and diagnose and spec.constraints and (status in ("Infeasible_Problem_Detected", "Restoration_Failed")
                                                          or status.startswith("fatrop_return_flag")):
        culprits = []
        for c in spec.constraints:
            rest = tuple(o for o in spec.constraints if o is not c)
            probe = solve_ocp(model, replace(spec, constraints=rest, max_iter=min(spec.max_iter, 200)), diagnose=False)
            if probe.success:
                culprits.append(c.name)
        if culprits:
            message = (f"{status}; the constraints cannot all hold: dropping {' or '.join(culprits)} makes the problem feasible "
                       f"(worst violation at the solver's point: {worst[1]}, {worst[0]:.3g})")
            violations = {**violations, **{f"conflict:{name}": max(worst[0], 1.0) for name in culprits}}
    timing = {k: float(stats[k]) for k in ("t_wall_total", "t_wall_nlp_f", "t_wall_nlp_g", "t_wall_nlp_grad_f", "t_wall_nlp_jac_g",
                                           "t_wall_nlp_hess_l") if k in stats}
    timing["build_s"] = build_time
    if spec.solver == "fatrop":  # fatrop's own split: the Riccati-based search direction and the function evaluations
        fs = stats.get("fatrop", {})
        timing.update({f"fatrop_{k}": float(fs[k]) for k in ("compute_sd_time", "eval_hess_time", "eval_jac_time", "time_total") if k in fs})
    return OCPResult(success=success, status=status, message=message, iterations=iterations, solve_time=wall,
                     t=np.arange(N + 1) * h, x=x, u=u, cost=float(sol["f"]), multipliers=multipliers, activity=activity,
                     violations=violations, timing=timing)
