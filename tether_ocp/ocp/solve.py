"""Solving the OCP: a model and an :class:`~tether_ocp.ocp.spec.OCPSpec` in, an
:class:`~tether_ocp.ocp.spec.OCPResult` out (a failed solve is a result, never a traceback).

The steps of :func:`solve_ocp`: validate the spec against the model, build the transcription
(:mod:`tether_ocp.ocp.transcription`), create the CasADi solver (Ipopt or fatrop, optionally
JIT-compiled; with ``derivatives="interval"`` the Jacobian and Hessian assembled interval by interval,
:mod:`tether_ocp.ocp._derivatives`), make the initial guess (warm start, replay, stage values), call the solver, unpack the
solution, report each named constraint (violation, multipliers, activity) and, on an infeasible
problem, diagnose which constraints conflict. :func:`integrate_controls` replays controls through the
same discretized dynamics.
"""

from __future__ import annotations

import contextlib
import tempfile
import time
from dataclasses import replace

import casadi as ca
import numpy as np

from ..errors import ParameterError, SolverError
from ..linearization import LinearSystem
from ..model import TetherModel
from ..validation import as_matrix
from ._derivatives import call_derivatives
from .constraints import AngleOfAttackBounds
from .inner import inner_law
from .integrators import _interval, dynamics, replay
from .spec import ConstraintReport, OCPResult, OCPSpec, check_spec
from .transcription import _STRUCTURAL, Transcription, bound_conflicts, transcribe

__all__ = ["solve_ocp", "integrate_controls", "resolve_inner_gain"]


def resolve_inner_gain(model: TetherModel | LinearSystem, spec: OCPSpec) -> np.ndarray | None:
    """The inner gain K (nu, nx) of `spec` (SI), or None: ``"lqr"`` resolved to the LQR gain of the linearization at
    (x_eq, u_eq) with Bryson's weights of :func:`tether_ocp.weights.maneuver_weights` (``lqr(A, B, Q_bryson, R).K``).

    Parameters
    ----------
    model : TetherModel or LinearSystem
        The dynamics ("lqr" needs a TetherModel: Bryson's bounds are the model's).
    spec : OCPSpec
        The problem (``inner_gain``, ``x_eq``, ``u_eq``).
    """
    K = spec.inner_gain
    if not (isinstance(K, str) and K == "lqr"):
        return K
    if not isinstance(model, TetherModel):
        raise ParameterError("`spec.inner_gain='lqr'` needs a TetherModel (Bryson's bounds); give a gain matrix for a LinearSystem.")
    from ..lqr import lqr
    from ..weights import maneuver_weights
    A, B = (np.array(m_) for m_ in model.jacobians()(np.asarray(spec.x_eq, float), np.asarray(spec.u_eq, float), 0.0))
    Qb, R, _ = maneuver_weights(model, np.asarray(spec.x_eq, float))
    return np.asarray(lqr(A, B, Qb, R).K, float)


def _aoa_function(model) -> ca.Function:
    """(x, u, t) -> (alpha, beta) (rad) from the model's outputs."""
    x, u, t = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu), ca.SX.sym("t")
    out = model.outputs(x=x, u=u, t=t)
    return ca.Function("alpha_beta", [x, u, t], [ca.vertcat(out["alpha"], out["beta"])])


def _ipopt_options(opts, verbose: bool) -> dict:
    out = {"ipopt.print_level": 5 if verbose else 0, "print_time": False, "ipopt.max_iter": opts.max_iter, "ipopt.tol": opts.tol,
           "ipopt.sb": "yes", "error_on_fail": False, "expand": True,
           "record_time": True,  # t_wall_total in the stats (the solve's wall time, for OCPResult.timing)
           # MUMPS' default pivot tolerance (1e-6) misjudges the KKT inertia of these problems (the node
           # states carry no curvature), so Ipopt regularizes a convex QP by 1e4 and crawls: measured
           # 100+ iterations on the linear model where 1e-4 gives the one-step QP solution
           "ipopt.mumps_pivtol": 1e-4,
           # MUMPS' fill-reducing ordering: AMD (0) instead of its automatic choice (7). The KKT matrices are banded
           # interval by interval, and AMD orders them in less time: measured on bench/ocp.py (N = 100, the 2-core
           # machine, 2 solves each) 4.16 s against 5.34 s, the same 51 iterations and cost to 9 digits (QAMD 4.26,
           # PORD 4.67, METIS 4.84, AMF 4.89 s)
           "ipopt.mumps_pivot_order": 0,
           # Ipopt relaxes variable bounds by 1e-8 of their (scaled) size; project the answer back onto them
           "ipopt.honor_original_bounds": "yes"}
    out.update({f"ipopt.{k}": v for k, v in opts.ipopt_options.items()})
    return out


def _solver_options(tr: Transcription, opts, verbose: bool) -> dict:
    if opts.solver == "fatrop":
        out = {"fatrop": {"print_level": 10 if verbose else 0, "max_iter": opts.max_iter, "tol": opts.tol, **opts.fatrop_options},
               "structure_detection": "auto", "equality": tr.equality, "print_time": False, "error_on_fail": False, "expand": True,
               "record_time": True}
    else:
        out = _ipopt_options(opts, verbose)
    if opts.hessian == "limited-memory":
        out["ipopt.hessian_approximation"] = "limited-memory"
    return out


def _derivative_options(tr: Transcription, opts) -> dict:
    """nlpsol's options for ``opts.derivatives`` (without JIT): "interval": the Jacobian and Hessian assembled from the
    mapped interval functions' own SX derivatives on the unexpanded MX NLP (:mod:`tether_ocp.ocp._derivatives`; the whole
    NLP expanded instead if it lacks that structure, or with fatrop, whose CasADi interface takes no derivative functions);
    "graph": CasADi's AD of the MX graph; "expand": one SX graph."""
    if opts.derivatives == "expand" or (opts.derivatives == "interval" and opts.solver == "fatrop"):
        return {"expand": True}
    if opts.derivatives == "graph":
        return {"expand": False}
    custom = call_derivatives(tr, opts.threads)
    if opts.hessian != "exact":
        custom.pop("hess_lag", None)
    return {"expand": False, **custom} if custom else {"expand": True}


def _make_solver(tr: Transcription, opts, verbose: bool):
    """CasADi's nlpsol for the transcription (JIT-compiled in a scratch directory when ``opts.jit``)."""
    sopts = _solver_options(tr, opts, verbose)
    if not opts.jit:
        sopts.update(_derivative_options(tr, opts))
    try:
        if opts.jit:
            # keep the mapped interval functions (not one expanded graph) and compile them with the C compiler;
            # CasADi writes the generated C sources to the working directory, so compile in a scratch one
            sopts.update({"expand": False, "jit": True, "compiler": "shell", "jit_cleanup": True,
                          "jit_options": {"flags": ["-O1"], "verbose": False}})
            with tempfile.TemporaryDirectory(prefix="tether_ocp_jit_") as scratch, contextlib.chdir(scratch):
                return ca.nlpsol("ocp", opts.solver, tr.nlp, sopts)
        return ca.nlpsol("ocp", opts.solver, tr.nlp, sopts)
    except RuntimeError as err:
        if not opts.jit:
            raise
        raise SolverError(f"`spec.jit=True` needs a working C compiler (CasADi's 'shell' JIT, gcc or cc on the PATH); "
                          f"compiling the NLP failed: {str(err).splitlines()[-1][:300]}") from err


def _solves_stages(opts) -> bool:
    """stage_guess "auto": solved stage values for fatrop, interpolated for Ipopt (measured on maneuver 1, N = 50 /
    100 / 200: fatrop 18 / 28 / - iterations against 19 / 45 / -; Ipopt 24 / 52 / 216 against 45 / 47 / 104)."""
    return opts.stage_guess == "solve" or (opts.stage_guess == "auto" and opts.solver == "fatrop")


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


def _warm_start(spec: OCPSpec, tr: Transcription):
    """(x (N+1, nx), decision inputs (N, nu)): with an interval law, the warm start's total inputs as corrections (and a
    linear hold's correction states and rates)."""
    if spec.warm_start is None:
        xw, uw = np.tile(np.asarray(spec.x0, float), (spec.N + 1, 1)), np.tile(np.asarray(spec.u_eq, float), (spec.N, 1))
    else:
        xw, uw = (np.asarray(a, float) for a in spec.warm_start)
    return (xw, uw) if tr.law is None else tr.law.to_decision(xw, uw, spec.t_f / spec.N)


def _initial_guess(tr: Transcription, spec: OCPSpec, nx: int):
    """(w0 in the solver's order, warm-start x, warm-start u): nodes, controls and stage values, scaled and clipped to the bounds."""
    N, h, opts = spec.N, spec.t_f / spec.N, spec.options
    xw, uw = _warm_start(spec, tr)
    zw, nx_m, nx = None, nx, tr.nX // (N + 1)  # the decision states: the model's, or augmented by a linear hold
    if opts.warm_start_replay:
        x0 = np.concatenate([np.asarray(spec.x0, float), xw[0, nx_m:]])
        xr, zr_, ok = replay(tr.F, tr.stage_solver, x0, uw, h, N, nx, tr.n_in)
        if ok:
            xw, zw = xr, zr_
    w0 = [((xw - tr.xe) / tr.Dx).ravel(), ((uw - tr.ue) / tr.Du).ravel()]
    if tr.stage_solver is not None:
        if zw is None:
            zw = _stage_guess(tr.F, tr.stage_solver if _solves_stages(opts) else None, xw, uw, h, N, nx, tr.n_in, tr.stage_t)
        w0.append(((zw - tr.xe) / tr.Dx).ravel())
    w0 = np.clip(np.concatenate(w0), tr.bounds.lo, tr.bounds.hi)
    return w0[tr.inv], xw, uw


def _report(tr: Transcription, wv, gv, lam, lam_x):
    """(multipliers, reports, violations) of every named row group and variable bound."""
    lam_max = max(1.0, float(np.max(np.abs(lam), initial=0.0)), float(np.max(np.abs(lam_x), initial=0.0)))
    multipliers, reports, violations = {}, [], {}

    def one(name, val, blo, bhi, lam_test, mult, times, own=True):
        viol = np.maximum(blo - val, 0) + np.maximum(val - bhi, 0)
        violations[name] = float(np.max(viol)) if val.size else 0.0
        multipliers[name] = mult
        if name in _STRUCTURAL:
            return
        span = np.where(np.isfinite(bhi - blo), bhi - blo, np.maximum(1.0, np.abs(val)))
        near = np.minimum(np.abs(val - blo), np.abs(val - bhi)) <= 1e-6 * np.maximum(span, 1e-12)
        act = own & ((np.abs(lam_test) > 1e-8 * lam_max) | near)
        reports.append(ConstraintReport(name=name, n_active=int(act.sum()), n_total=int(val.size),
                                        active_times_s=tuple(sorted({round(float(t_), 3) for t_ in times[act]})),
                                        multiplier_sum=float(np.sum(np.abs(mult))), max_violation=violations[name]))

    for name, (a, b, times) in tr.groups.items():
        one(name, gv[a:b], tr.lbg[a:b], tr.ubg[a:b], lam[a:b], lam[a:b], times)
    for name, (idx, blo, bhi, off, scl, times) in tr.bounds.items.items():
        # a bound's multiplier belongs to this constraint where its own bound is the one in force (lam < 0: lower, > 0: upper)
        lam_i = lam_x[idx]
        own_lo = np.isclose((blo - off) / scl, tr.bounds.lo[idx], rtol=1e-12, atol=0.0)
        own_hi = np.isclose((bhi - off) / scl, tr.bounds.hi[idx], rtol=1e-12, atol=0.0)
        own = np.where(lam_i < 0, own_lo, np.where(lam_i > 0, own_hi, own_lo | own_hi))
        # physical value of the bounded variable; multipliers as cost per unit of the constraint (SI)
        one(name, off + scl * wv[idx], blo, bhi, lam_i, np.where(own, lam_i, 0.0) / scl, times, own)
    return multipliers, tuple(reports), violations


def _status(stats: dict, opts) -> tuple[bool, str, int]:
    success = bool(stats.get("success", False))
    iterations = int(stats.get("iter_count", -1))
    if opts.solver == "fatrop":  # fatrop reports an integer flag; name the two cases we can tell apart for sure
        flag = int(stats.get("fatrop", {}).get("return_flag", -1))
        status = ("Solve_Succeeded" if success else "Maximum_Iterations_Exceeded"
                  if iterations >= opts.fatrop_options.get("max_iter", opts.max_iter)
                  else f"fatrop_return_flag_{flag}")
    else:
        status = str(stats.get("return_status", "unknown"))
    return success, status, iterations


def _timing(stats: dict, opts, build_time: float) -> dict:
    timing = {k: float(stats[k]) for k in ("t_wall_total", "t_wall_nlp_f", "t_wall_nlp_g", "t_wall_nlp_grad_f", "t_wall_nlp_jac_g",
                                           "t_wall_nlp_hess_l") if k in stats}
    timing["build_s"] = build_time
    if opts.solver == "fatrop":  # fatrop's own split: the Riccati-based search direction and the function evaluations
        fs = stats.get("fatrop", {})
        timing.update({f"fatrop_{k}": float(fs[k]) for k in ("compute_sd_time", "eval_hess_time", "eval_jac_time", "time_total") if k in fs})
    return timing


def _worst(violations: dict) -> tuple[float, str]:
    """The worst-violated user constraint; the structural rows only if nothing else is violated."""
    named = {k: v for k, v in violations.items() if k not in _STRUCTURAL}
    return max(((v, k) for k, v in named.items() if v > 0), default=None) or max(((v, k) for k, v in violations.items()),
                                                                                 default=(0.0, ""))


def _diagnose(model, spec: OCPSpec, status: str, violations: dict, message: str) -> tuple[str, dict]:
    """Drop each named constraint in turn and re-solve: name those whose removal makes the problem feasible."""
    worst = _worst(violations)
    culprits = []
    for c in spec.constraints:
        rest = tuple(o for o in spec.constraints if o is not c)
        probe = solve_ocp(model, replace(spec, constraints=rest, options=replace(spec.options, max_iter=min(spec.max_iter, 200))),
                          diagnose=False)
        if probe.success:
            culprits.append(c.name)
    if not culprits:
        return message, violations
    message = (f"{status}; the constraints cannot all hold: dropping {' or '.join(culprits)} makes the problem feasible "
               f"(worst violation at the solver's point: {worst[1]}, {worst[0]:.3g})")
    return message, {**violations, **{f"conflict:{name}": max(worst[0], 1.0) for name in culprits}}


#: Ipopt statuses after which the solver's point says which constraint would not hold (the iteration limit
#: included: the point is not converged, and its worst violation is what a user needs to see first)
_INFEASIBLE = ("Infeasible_Problem_Detected", "Restoration_Failed", "Maximum_Iterations_Exceeded", "Maximum_CpuTime_Exceeded",
               "Maximum_WallTime_Exceeded", "Search_Direction_Becomes_Too_Small")
_NO_POINT = {"Invalid_Option": "Ipopt refused an option value when the solve started (see `spec.ipopt_options`)",
             "Invalid_Number_Detected": "the model or a derivative returned NaN or inf at a trial point (no constraint is to blame)"}


def _message(success: bool, status: str, violations: dict) -> str:
    """The status; on an infeasibility status (any fatrop failure), the worst-violated constraint by name; else why."""
    if success:
        return status
    if status in _INFEASIBLE or status.startswith("fatrop_return_flag"):
        worst = _worst(violations)
        return f"{status}; worst-violated constraint: {worst[1]} (violation {worst[0]:.3g})"
    return f"{status}: {_NO_POINT.get(status, 'the solver stopped without a usable point')}"


def _names(model) -> dict:
    units = isinstance(model, TetherModel)
    return dict(state_names=tuple(model.state_names), input_names=tuple(model.input_names),
                state_units=tuple(model.state_units) if units else (), input_units=tuple(model.input_units) if units else ())


def solve_ocp(model: TetherModel | LinearSystem, spec: OCPSpec, *, verbose: bool = False, diagnose: bool = True) -> OCPResult:
    """Solve the OCP by direct multiple shooting with Ipopt (or fatrop, ``spec.options.solver``).

    When the solver reports an infeasible problem (fatrop: any failure but the iteration limit) and
    `diagnose` is True, each named constraint is dropped in turn and the problem re-solved: the message
    then names the constraints whose removal makes it feasible (the conflicting ones).

    Parameters
    ----------
    model : TetherModel or LinearSystem
        The nonlinear model, or a linearization (checks against the linear theory).
    spec : OCPSpec
        The problem and its solver options.
    verbose : bool
        Print the solver's iteration log.
    diagnose : bool
        On an infeasible problem, find the conflicting constraints (one re-solve per constraint).

    Returns
    -------
    OCPResult
    """
    f, nx, nu, xnames, _, dfdx = dynamics(model)
    opts, N, h = spec.options, spec.N, spec.t_f / spec.N
    check_spec(spec, nx, nu, xnames, isinstance(model, TetherModel))
    K = resolve_inner_gain(model, spec)
    law = None if K is None and opts.control_hold == "zero" else inner_law(f, nx, nu, spec.x_eq, spec.u_eq, K, opts.control_hold)
    k_axial = model.params.tether.EA / np.asarray(model.sigma, float) if isinstance(model, TetherModel) else None
    t_build = time.perf_counter()
    aoa = _aoa_function(model) if any(isinstance(c, AngleOfAttackBounds) for c in spec.constraints) else None
    tr = transcribe(f, nx, nu, xnames, spec, k_axial, dfdx, law, aoa)
    if clash := bound_conflicts(tr, xnames):
        raise ParameterError(f"`spec.constraints`: {clash}")
    solver = _make_solver(tr, opts, verbose)
    w0, xw, uw = _initial_guess(tr, spec, nx)
    build_time = time.perf_counter() - t_build
    names, t_nodes = _names(model), np.arange(N + 1) * h
    nxa = nx if law is None else law.nxa

    def unpack(xa, v):  # (x, total u at the nodes, the inner law's fields of the result)
        if law is None:
            return xa, v, {}
        x_, u_, c_ = law.from_decision(xa, v)
        return x_, u_, dict(inner_gain=K, x_eq=law.xe, u_eq=law.ue, correction=c_, control_hold=opts.control_hold)
    t0 = time.perf_counter()
    try:
        sol = solver(x0=w0, lbx=tr.bounds.lo[tr.inv], ubx=tr.bounds.hi[tr.inv], lbg=tr.lbg[tr.row], ubg=tr.ubg[tr.row])
    except RuntimeError as err:  # CasADi raises on evaluation errors (NaN in the model) even with error_on_fail False
        xw, uw, inner = unpack(xw, uw)
        return OCPResult(success=False, status="Evaluation_Error", message=f"{opts.solver} stopped: {str(err).splitlines()[-1][:300]}",
                         iterations=-1, solve_time=time.perf_counter() - t0, t=t_nodes, x=xw, u=uw,
                         cost=float("nan"), multipliers={}, reports=(), violations={}, timing={"build_s": build_time}, **names,
                         **inner)
    wall = time.perf_counter() - t0
    stats = solver.stats()
    wv = np.array(sol["x"]).ravel()[tr.pos]
    x, u, inner = unpack(tr.xe + tr.Dx * wv[:tr.nX].reshape(N + 1, nxa), tr.ue + tr.Du * wv[tr.nX:tr.nX + tr.nU].reshape(N, nu))
    gv, lam = np.empty(tr.row.size), np.empty(tr.row.size)
    gv[tr.row], lam[tr.row] = np.array(sol["g"]).ravel(), np.array(sol["lam_g"]).ravel()
    multipliers, reports, violations = _report(tr, wv, gv, lam, np.array(sol["lam_x"]).ravel()[tr.pos])
    success, status, iterations = _status(stats, opts)
    message = _message(success, status, violations)
    if not success and diagnose and spec.constraints and (status in ("Infeasible_Problem_Detected", "Restoration_Failed")
                                                          or status.startswith("fatrop_return_flag")):
        message, violations = _diagnose(model, spec, status, violations, message)
    return OCPResult(success=success, status=status, message=message, iterations=iterations, solve_time=wall, t=t_nodes, x=x,
                     u=u, cost=float(sol["f"]), multipliers=multipliers, reports=reports, violations=violations,
                     timing=_timing(stats, opts, build_time), **names, **inner)


def integrate_controls(model: TetherModel | LinearSystem, spec: OCPSpec, u) -> np.ndarray:
    """The OCP's own discretized dynamics: x at the N + 1 nodes from spec.x0 under piecewise-constant `u`.

    The same integrator (``spec.options``: integrator, substeps, degree) that :func:`solve_ocp` imposes
    as constraints; use it to check that integrator against the simulator.

    Parameters
    ----------
    model : TetherModel or LinearSystem
        The dynamics.
    spec : OCPSpec
        The problem (x0, x_eq, u_eq, Q, R, scales and the integrator settings are used).
    u : array_like, shape (N, nu)
        Controls, u[k] held on [t_k, t_{k+1}) (SI); with an inner gain the corrections c_k (the linear hold is
        not supported here).

    Returns
    -------
    ndarray, shape (N+1, nx)
        Node states (SI).

    Raises
    ------
    SolverError
        If a collocation step cannot be solved.
    """
    f, nx, nu, xnames, _, dfdx = dynamics(model)
    check_spec(spec, nx, nu, xnames, isinstance(model, TetherModel))
    u = as_matrix("u", u, (spec.N, nu))
    if spec.options.control_hold != "zero":
        raise ParameterError("`integrate_controls` needs `spec.control_hold='zero'` (piecewise-constant controls or corrections).")
    Dx = np.ones(nx) if spec.state_scale is None else np.asarray(spec.state_scale, float)
    xe, ue, K = np.asarray(spec.x_eq, float), np.asarray(spec.u_eq, float), resolve_inner_gain(model, spec)
    law = None if K is None else inner_law(f, nx, nu, xe, ue, K, "zero")
    F, stage_solver, offsets, _ = _interval(law.f_a if law else f, nx, nu, spec, xe, law.ve if law else ue,
                                            np.asarray(spec.Q, float), np.asarray(spec.R, float), Dx, dfdx, law)
    x, _, ok = replay(F, stage_solver, np.asarray(spec.x0, float), u, spec.t_f / spec.N, spec.N, nx,
                      offsets.size if stage_solver is not None else 0)
    if not ok:
        raise SolverError("integrate_controls: a collocation step did not converge (Newton) or the state left the model's range.")
    return x
