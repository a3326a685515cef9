"""Constraint ablation: what the deflection limits and eps >= 0 cost, and what a constrained OCP or MPC recovers.

Question: the paper sets aside that a tether cannot push (eps_j >= 0) and that controls have limits. On the
nonlinear model, how do the terminal LQ law (ideal, saturated), the OCP (no constraints, limits, eps >= 0, both,
both and |alpha|, |beta| <= 20 deg) and a pre-stabilised shrinking-horizon MPC compare, and how far can a maneuver
go where the limits make it impossible?

Setup: faithful Table 1 preset, n = 1, the index of Eq. 20 (maneuvers study's weights). Maneuvers: the paper's two
(+1 deg in 2000 s, +2 deg in 3000 s in theta_1 and phi_1), a fast +2 deg in 1000 s, a radial reel-in 1.8 km in 400 s
(the linear law flies it slack); aerodynamic control at 10 and 20 deg, reaction at 20 N / 1 N m (200 N for the
reel-in). The OCP pre-stabilises the attitude (u = u_eq - K (x - x_eq) + c, LQR gain, c piecewise linear, Radau
collocation; its one-interval defects are recorded) and is flown by a TVLQR along its plan; the MPC predicts with
the same inner loop every `mpc_dt` s. A reachability OCP gives the largest theta_1 change, and `reachable_fraction`
of it is flown too. `success`: completed, within its claims (limits, eps >= 0, alpha-beta bound), every final miss
within 10 % of the change, and (OCP) flown cost within 10 % of the predicted.

Reproduces: no figure of the paper (it drops both constraints); the maneuvers of Figs. 12-18 and a radial one, with the
constraints put back. Writes ``results/constraint_ablation/`` (summary.json with ``cases``, ``reachability``, table.md, figures).
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace
from functools import lru_cache

import numpy as np

from tether_ocp import ActuatorLimits, TimeVaryingFeedback, build_model, find_equilibrium, finite_horizon_lq, linearize, paper_1994, simulate
from tether_ocp.metrics import constraint_metrics, quadratic_index
from tether_ocp.ocp import AngleOfAttackBounds, ControlBounds, OCPOptions, OCPSpec, TetherSlack, interval_defects, refine_substeps, solve_ocp
from tether_ocp.plotting import Curve, Panel, ratio_table, symbol, time_histories
from tether_ocp.prestabilised_mpc import PrestabilisedMPC
from tether_ocp.studies import Summary, SweepOptions, main
from tether_ocp.sweep import run_cases
from tether_ocp.tvlqr import tvlqr
from tether_ocp.weights import TERMINAL_LIMITS, maneuver_weights, max_control_vector, max_state_vector, target_weighted

NAME, VERSION = "constraint_ablation", 5
DEG = np.degrees(1.0)
#: maneuver -> (state changes, duration s, the control sets flown)
MANEUVERS = {
    "maneuver_1": ({"theta_1": np.radians(1.0), "phi_1": np.radians(1.0)}, 2000.0, ("aero_10deg", "aero_20deg", "thrust_20N")),
    "maneuver_2": ({"theta_1": np.radians(2.0), "phi_1": np.radians(2.0)}, 3000.0, ("aero_10deg", "aero_20deg", "thrust_20N")),
    "fast_2deg": ({"theta_1": np.radians(2.0), "phi_1": np.radians(2.0)}, 1000.0, ("aero_10deg", "aero_20deg", "thrust_20N")),
    # 1.8 km up the tether in 400 s: 63 m more than the equilibrium stretch, so the linear law goes slack.
    # It needs ~170 N radial thrust, hence its own 200 N limit (a 20 N thruster cannot fly it at all)
    "radial_reel_in": ({"eps_1": -1800.0}, 400.0, ("thrust_200N",)),
}
CONTROLS = {"aero_10deg": ("aero", np.radians([10.0] * 3)), "aero_20deg": ("aero", np.radians([20.0] * 3)),
            "thrust_20N": ("thrust", np.array([20.0, 20.0, 20.0, 1.0, 1.0, 1.0])),
            "thrust_200N": ("thrust", np.array([200.0, 200.0, 200.0, 1.0, 1.0, 1.0]))}
#: controller -> (kind, respects the limits, respects eps >= 0, respects |alpha|, |beta| <= AOA_LIMIT)
CONTROLLERS = {"LQ ideal": ("lq", False, False, False), "LQ saturated": ("lq", True, False, False),
               "OCP unconstrained": ("ocp", False, False, False), "OCP limits": ("ocp", True, False, False),
               "OCP slack": ("ocp", False, True, False), "OCP limits+slack": ("ocp", True, True, False),
               "OCP limits+slack+AoA": ("ocp", True, True, True), "MPC limits+slack": ("mpc", True, True, False)}
#: words for the figures: maneuver and control set
WORDS = {"maneuver_1": "maneuver 1 (+1 deg in 2000 s)", "maneuver_2": "maneuver 2 (+2 deg in 3000 s)",
         "fast_2deg": "fast maneuver (+2 deg in 1000 s)", "radial_reel_in": "radial reel-in (1.8 km in 400 s)",
         "aero_10deg": "aerodynamic, limits 10 deg", "aero_20deg": "aerodynamic, limits 20 deg",
         "thrust_20N": "reaction, limits 20 N / 1 N m", "thrust_200N": "reaction, limits 200 N / 1 N m"}
AOA_LIMIT = float(np.radians(20.0))
MISS_SHARE, COST_SHARE = 0.10, 0.10  # the final miss allowed on each target state (share of its change); the OCP's flown cost off its prediction
DEFECT_MAX = {"attitude": 0.01, "body_rates": 0.01, "tether": 0.001}  # issue 12 item 1: an aero plan above these is refined
DEFECT_GROUPS = {"attitude": ("Phi", "Theta", "Psi"), "body_rates": ("p", "q", "r"), "tether": ("phi_1", "theta_1", "eps_1", "v1_1", "v2_1", "v3_1")}
DEFECT_LIMITS, MAX_SUBSTEPS, REPLAY_DRIFT = {n: DEFECT_MAX[g] for g, names in DEFECT_GROUPS.items() for n in names}, 8, 0.05  # drift: tracking_law
CLAIM_TOL = {"limits": 1e-9, "eps_m": 0.05, "aoa_rad": float(np.radians(0.5))}  # what "within" tolerates on the closed loop (eps: a 5 cm dip where the plan rides eps = 0 at its nodes)


@dataclass(frozen=True)
class Config:
    maneuvers: tuple[str, ...] = tuple(MANEUVERS); controls: tuple[str, ...] = tuple(CONTROLS); controllers: tuple[str, ...] = tuple(CONTROLLERS)  # noqa: E702
    N: int = 100  # OCP intervals (piecewise-constant corrections)
    ocp_integrator: str = "radau"; ocp_degree: int = 3  # Radau, points per step  # noqa: E702
    ocp_substeps: int = 2  # Radau steps per interval (1 x 4 points leaves 2.2 % in the rates on maneuver 2 at +-20 deg)
    ocp_max_iter: int = 300
    mpc_dt: float = 2.0  # MPC inner-loop sample time, s (well below the 18 s pitch period)
    mpc_blocks: int = 30  # correction blocks per maneuver (the correction is held over t_f / 30)
    # the MPC's terminal weight / S_f: at 1 x its miss is 4-12 % above the saturated LQ law's, at 2 x half of it (cost +0.3-1.3 %)
    mpc_terminal_scale: float = 2.0
    mpc_target_scale: float = 5.0  # x more on the target states (README, ablation: at 1 fast +-10 deg misses 1.457 deg, LQ saturated 1.451; at 5 1.430)
    dt_output: float = 0.25  # the closed loop's samples: the cost's trapezoid (maneuver 2, OCP unconstrained: 355 at 5 s, 324 at 1 s, 319 at 0.25 s)
    reach_maneuver: str = "fast_2deg"  # the maneuver the reachability search scales (aero control sets only)
    reach_target: float = 2.0  # the reachability OCP's theta_1 target, x the maneuver's change (beyond reach)
    reachable_fraction: float = 0.9  # the largest feasible version flown: this share of the reachable change


QUICK = Config(maneuvers=("radial_reel_in",), controls=("thrust_200N",), controllers=("LQ ideal", "OCP limits+slack", "MPC limits+slack"),
               N=20, reach_maneuver="")


@dataclass(frozen=True)
class Case:
    """One controller on one maneuver (scaled by `scale`) and control set, with the discretization it uses."""
    maneuver: str; control: str; controller: str; scale: float  # noqa: E702 (the case, one line per topic)
    N: int; ocp_integrator: str; ocp_degree: int; ocp_substeps: int; ocp_max_iter: int  # noqa: E702
    mpc_dt: float; mpc_blocks: int; dt_output: float; mpc_terminal_scale: float; mpc_target_scale: float  # noqa: E702


@dataclass(frozen=True)
class Reach:
    """The reachability search of one maneuver and control set (see :func:`reach_record`)."""
    maneuver: str; control: str; reach_target: float; reachable_fraction: float  # noqa: E702
    N: int; ocp_integrator: str; ocp_degree: int; ocp_substeps: int; ocp_max_iter: int  # noqa: E702


def run(cfg: Config = Config(), options: SweepOptions = SweepOptions()) -> Summary:
    started = time.perf_counter()
    knobs = {k: getattr(cfg, k) for k in ("N", "ocp_integrator", "ocp_degree", "ocp_substeps", "ocp_max_iter")}
    reach = [Reach(cfg.reach_maneuver, ck, cfg.reach_target, cfg.reachable_fraction, **knobs) for ck in cfg.controls
             if cfg.reach_maneuver and CONTROLS[ck][0] == "aero" and ck in MANEUVERS[cfg.reach_maneuver][2]]
    reached = run_cases(NAME + "_reach", VERSION, reach_record, reach, options, label=lambda r: f"reach: {r.maneuver}, {r.control}")
    reach_records = [r for r in reached.records if "error_type" not in r]
    scales = {(r["maneuver"], r["control"]): r["flown_scale"] for r in reach_records if 0.0 < r["flown_scale"] < 1.0}
    cases = [Case(mv, ck, ct, 1.0, mpc_dt=cfg.mpc_dt, mpc_blocks=cfg.mpc_blocks, dt_output=cfg.dt_output,
                  mpc_terminal_scale=cfg.mpc_terminal_scale, mpc_target_scale=cfg.mpc_target_scale, **knobs)
             for mv in cfg.maneuvers for ck in cfg.controls if ck in MANEUVERS[mv][2] for ct in cfg.controllers]
    cases += [replace(c, scale=scales[(c.maneuver, c.control)]) for c in cases if (c.maneuver, c.control) in scales]
    # beyond reach, the OCPs without the alpha-beta bound head for alpha ~ 90 deg (~20 min each); the bounded one is flown
    beyond = [c for c in cases if c.scale == 1.0 and (c.maneuver, c.control) in scales and CONTROLLERS[c.controller][0] == "ocp"
              and not CONTROLLERS[c.controller][3]]
    cases = [c for c in cases if c not in beyond]
    sweep = run_cases(NAME, VERSION, case_record, cases, options, label=lambda c: f"{c.maneuver} x{c.scale:.2f}, {c.control}, {c.controller}")
    # a record with completed = False is a case that ran and did not finish its flight; one with "error_type" raised
    records = [r for r in sweep.records if "error_type" not in r]
    figures = {i: rec.pop("figure") for i, rec in enumerate(records) if "figure" in rec}
    raised = [r for r in sweep.records + reached.records if "error_type" in r]
    rule = {"final_miss_share_of_change": MISS_SHARE, "ocp_cost_share_off_prediction": COST_SHARE, "claims_tolerance":
            {"limits_share": CLAIM_TOL["limits"], "eps_m": CLAIM_TOL["eps_m"], "aoa_deg": float(np.degrees(CLAIM_TOL["aoa_rad"]))}}
    record = {"config": asdict(cfg), "success_rule": rule, "reachability": reach_records, "cases": records,
              "mpc_vs_saturated_lq": mpc_vs_lq(records, scales), "not_flown_beyond_reach": [asdict(c) for c in beyond],
              **({"failed_cases": raised} if raised else {})}
    return Summary(NAME, record, {"figures": figures}, started=started, sweep=sweep.info)


@dataclass(frozen=True)
class Setup:
    """One maneuver and control set: model, operating point, linear model, the index of Eq. 20 and the limits."""

    model: object; eq: object; lin: object  # noqa: E702
    Qb: np.ndarray  # Bryson state weight (the LQR and TVLQR weight; the index uses 1e-3 of it)
    Q: np.ndarray; R: np.ndarray; S_f: np.ndarray; z_f: np.ndarray; changes: dict; t_f: float; limits: ActuatorLimits  # noqa: E702


@lru_cache(maxsize=8)
def setup(maneuver: str, control_key: str, scale: float = 1.0) -> Setup:
    control, umax = CONTROLS[control_key]
    model = build_model(paper_1994(), 1, control, tether_mass="none")  # the paper's massless, drag-free tether
    eq = find_equilibrium(model)
    lin, (changes, t_f, _) = linearize(model, eq), MANEUVERS[maneuver]
    changes, z_f = {k: scale * v for k, v in changes.items()}, np.zeros(model.nx)
    z_f[[model.state_names.index(name) for name in changes]] = list(changes.values())
    Qb, R, S_f = maneuver_weights(model, eq.x, TERMINAL_LIMITS)
    if maneuver == "radial_reel_in":
        R = 1e-2 * R  # a reel-in by thrust needs ~170 N at the end; the default 2 N Bryson scale would refuse to move
    return Setup(model, eq, lin, Qb, 1e-3 * Qb, R, S_f, z_f, changes, t_f, ActuatorLimits.symmetric(umax))


def terminal_lq(s: Setup):
    return finite_horizon_lq(s.lin.A, s.lin.B, s.Q, s.R, S_f=s.S_f, z_f=s.z_f, t_f=s.t_f, grid_step=s.t_f / 400)


def ocp_spec(s: Setup, knobs, constraints, warm=None, z_f=None) -> OCPSpec:
    """The OCP of one case: pre-stabilised (inner LQR gain), Radau collocation with a continuous piecewise-linear
    correction (a held one kicks the fast attitude modes at every node: rate defects 26-54 %), warm-started from `warm`."""
    opts = OCPOptions(integrator=knobs.ocp_integrator, degree=knobs.ocp_degree, substeps=knobs.ocp_substeps, control_hold="linear",
                      max_iter=knobs.ocp_max_iter)
    return OCPSpec(t_f=s.t_f, n_intervals=knobs.N, x0=s.eq.x, x_eq=s.eq.x, u_eq=s.eq.u, Q=s.Q, R=s.R, S_f=s.S_f,
                   z_f=s.z_f if z_f is None else z_f, constraints=tuple(constraints), inner_gain="lqr", options=opts,
                   state_scale=max_state_vector(s.model, s.eq.x), control_scale=max_control_vector(s.model), warm_start=warm)


def warm_start(s: Setup, knobs, saturated: bool):
    """The terminal-LQ closed loop (saturated when the OCP has limits) at the OCP's nodes, or None if it failed."""
    law = TimeVaryingFeedback.from_lq(terminal_lq(s), s.eq, limits=s.limits if saturated else None)
    tr = simulate(s.model, s.eq.x, s.t_f, law, t_eval=np.linspace(0.0, s.t_f, knobs.N + 1))
    return (tr.x, tr.u_applied[:-1]) if tr.success else None  # None: the solver's own guess (x0, u_eq)


def case_record(case: Case) -> dict:
    """One controller on one maneuver: its law, the nonlinear closed loop, the metrics and the verdict."""
    s = setup(case.maneuver, case.control, case.scale)
    kind, lim, slack, aoa = CONTROLLERS[case.controller]
    rec = {"maneuver": case.maneuver, "scale": case.scale, "control": case.control, "control_kind": s.model.control,
           "controller": case.controller, "claims": {"limits": lim, "slack": slack, "angle_of_attack": aoa},
           "changes": s.changes, "limits": dict(zip(s.model.input_names, s.limits.u_max)), "t_f_s": s.t_f, "active_constraints": []}
    t0 = time.perf_counter()
    traj, solver = {"lq": fly_lq, "ocp": fly_ocp, "mpc": fly_mpc}[kind](s, case, lim, slack, aoa)
    rec["solver"] = solver
    rec["active_constraints"] = solver.pop("active", [])
    rec["predicted_cost"] = solver.get("predicted_cost")
    rec["wall_time_s"] = time.perf_counter() - t0
    rec["completed"] = bool(solver["success"] and traj is not None and traj.success)
    if traj is not None and traj.t.size > 1:
        rec["metrics"] = metrics(s, traj)
        rec["cost"] = rec["metrics"]["cost"]
        rec["figure"] = figure_data(s, traj)
    rec["success"], rec["message"] = verdict(rec, solver, traj)
    return rec


def verdict(rec: dict, solver: dict, traj) -> tuple[bool, str]:
    """(success, message): completed, within its claims, on target, and (OCP) flown as predicted."""
    if not solver["success"]:
        return False, f"solver: {solver['message'] or solver['status']}"
    if traj is None or not traj.success:
        return False, f"simulation: {traj.message if traj is not None else 'not run'}"
    m, why = rec["metrics"], []
    for name, miss in m["final_miss"].items():
        change = rec["changes"][name]
        if abs(miss) > MISS_SHARE * abs(change):
            show = (lambda v: f"{np.degrees(v):+.3f} deg") if name != "eps_1" else (lambda v: f"{v:+.1f} m")
            why.append(f"missed {name} by {show(miss)} (allowed {show(MISS_SHARE * abs(change))[1:]})")
    if rec["claims"]["limits"] and m["max_limit_share"] > 1 + CLAIM_TOL["limits"]:
        why.append(f"input at {m['max_limit_share']:.3f} of its limit")
    if rec["claims"]["slack"] and m["min_eps_m"] < -CLAIM_TOL["eps_m"]:
        why.append(f"tether slack (min eps {m['min_eps_m']:.2f} m)")
    if rec["claims"]["angle_of_attack"] and m["max_aero_angle_deg"] > np.degrees(AOA_LIMIT + CLAIM_TOL["aoa_rad"]):
        why.append(f"|alpha| or |beta| reached {m['max_aero_angle_deg']:.1f} deg (bound {np.degrees(AOA_LIMIT):.0f} deg)")
    if rec.get("predicted_cost") is not None:
        ratio = rec["cost_over_predicted"] = rec["cost"] / rec["predicted_cost"]
        if abs(ratio - 1) > COST_SHARE:
            why.append(f"flown cost {rec['cost']:.4g} is {ratio:.2f} x the predicted {rec['predicted_cost']:.4g}")
    return (not why), ("; ".join(why) if why else "met: on target, within its claims")


def fly_lq(s: Setup, case: Case, lim: bool, slack: bool, aoa: bool):
    """The terminal LQ law, saturated in the simulation when `lim`."""
    t0 = time.perf_counter()
    law = TimeVaryingFeedback.from_lq(terminal_lq(s), s.eq, limits=s.limits if lim else None)
    solver = {"success": True, "status": "n/a", "message": "", "solve_time_s": time.perf_counter() - t0}
    return simulate(s.model, s.eq.x, s.t_f, law, dt_output=min(case.dt_output, s.t_f / 100)), solver


def ocp_constraints(s: Setup, lim: bool, slack: bool, aoa: bool) -> list:
    return (([ControlBounds(s.limits.u_min, s.limits.u_max)] if lim else []) + ([TetherSlack(intermediate=True)] if slack else [])
            + ([AngleOfAttackBounds(AOA_LIMIT)] if aoa else []))


def fly_ocp(s: Setup, case: Case, lim: bool, slack: bool, aoa: bool):
    """The OCP (refined until its plan resolves the attitude), flown on the nonlinear model by a TVLQR along its plan."""
    cons = ocp_constraints(s, lim, slack, aoa)
    spec = ocp_spec(s, case, cons, warm=warm_start(s, case, bool(cons)))
    spec, res, retry = solve_plan(s, spec, retryable=s.model.control == "aero" and not aoa)
    solver = {"success": res.success, "status": res.status, "message": res.message, "solve_time_s": res.solve_time,
              "iterations": res.iterations, "predicted_cost": None, "retry": retry}
    if res.success:  # aero: refined while its defects exceed DEFECT_MAX (thrust plans barely move the attitude)
        spec, res, d, solver["refined"] = refine_substeps(s.model, spec, res, DEFECT_LIMITS if s.model.control == "aero" else {},
                                                          max_substeps=MAX_SUBSTEPS)
        solver.update(success=res.success, status=res.status, message=res.message, iterations=res.iterations, interval_defects=defect_summary(s, d),
                      substeps=spec.options.substeps, solve_time_s=solver["solve_time_s"] + sum(r["solve_time_s"] for r in solver["refined"]))
    solver.update(activity=res.activity, active=[a["name"] for a in res.activity if a["n_active"] > 0], predicted_cost=res.cost if res.success else None)
    law, why = tracking_law(s, res, s.limits if lim else None) if res.success else (None, res.message)
    if law is None:
        return None, {**solver, "success": False, "message": why}
    solver.update(tvlqr_build_s=law.build_time, **({"tvlqr_reference": why} if why else {}))
    return simulate(s.model, s.eq.x, s.t_f, law, dt_output=min(case.dt_output, s.t_f / 100)), solver


def solve_plan(s: Setup, spec, retryable: bool):
    """(spec, result, retry info). An aero OCP without the alpha-beta bound stopped at its iteration limit (its optimum
    heads for large alpha) is re-solved from the same OCP with the bound added, a feasible start; if that stops too and
    eps >= 0 is asked, from the OCP without it (inactive at these optima: min eps ~1640 m). An aero solve still stopped
    there with defects above DEFECT_MAX (its iterate exploits the coarse grid) is re-solved from it at twice the substeps."""
    res = first = solve_ocp(s.model, spec, diagnose=not retryable)
    brief = lambda r: {"status": r.status, "iterations": r.iterations, "solve_time_s": r.solve_time}  # noqa: E731
    info = {"first": {**brief(first), "message": first.message}} if not first.success else None
    if retryable and not first.success and first.status != "Maximum_Iterations_Exceeded":
        res = solve_ocp(s.model, spec)  # with the infeasibility diagnosis the first solve skipped
    elif retryable and not first.success:
        stall = solve_ocp(s.model, replace(spec, constraints=tuple(spec.constraints) + (AngleOfAttackBounds(AOA_LIMIT),)), diagnose=False)
        info["stall_safe"] = brief(stall)
        if stall.success:
            res = solve_ocp(s.model, replace(spec, warm_start=(stall.x, stall.u[: spec.N])))
            info["from_stall_safe"] = brief(res)
        if res.status == "Maximum_Iterations_Exceeded" and any(isinstance(c, TetherSlack) for c in spec.constraints):
            rel = solve_ocp(s.model, replace(spec, constraints=tuple(c for c in spec.constraints if not isinstance(c, TetherSlack))), diagnose=False)
            res = solve_ocp(s.model, replace(spec, warm_start=(rel.x, rel.u[: spec.N])))
            info.update(relaxed_without_slack=brief(rel), from_relaxed=brief(res))
    if res.status == "Maximum_Iterations_Exceeded" and s.model.control == "aero":
        d = defect_summary(s, interval_defects(s.model, spec, res))
        if any(d[k] > DEFECT_MAX[k] for k in d):
            spec = replace(spec, options=replace(spec.options, substeps=2 * spec.options.substeps), warm_start=(res.x, res.u[: spec.N]))
            res = solve_ocp(s.model, spec)
            info["finer_after_max_iter"] = {**brief(res), "substeps": spec.options.substeps, "defects_before": d}
    return spec, res, info


def tracking_law(s: Setup, res, limits):
    """(TVLQR, '') or (None, why): a TVLQR (Bryson weights) along the plan at 1 s, the OCP's own law (inner gain, correction linear
    between nodes) flown from x0: its reference integrated under that law, u* the law's output. Where that replay, open loop in the
    tether states, leaves the model's range or the plan (a tether state off a node by > REPLAY_DRIFT of its excursion: 3e-6 on
    maneuver 1 by thrust, 0.74 on maneuver 2 +-10 deg with the alpha-beta bound, |alpha| 109 deg; the attitude's share is no
    measure: 11 % of q's 3e-5 rad/s there by thrust), the reference is integrated from each OCP node instead. Robustness reuses it."""
    own = TimeVaryingFeedback(res.t, np.repeat(res.inner_gain[None], res.t.size, axis=0), res.correction, s.eq.x, s.eq.u, limits=limits)
    plan = simulate(s.model, s.eq.x, s.t_f, own, dt_output=1.0)
    i = [s.model.state_names.index(n) for n in DEFECT_GROUPS["tether"]]  # the maneuver's states (the attitude: the inner loop's)
    drift = float(np.max(np.abs(plan.x[np.searchsorted(plan.t, res.t - 1e-9)][:, i] - res.x[:, i]) / np.maximum(np.ptp(res.x[:, i], 0), 1e-12))) if plan.success else np.inf
    law = tvlqr(s.model, plan if drift <= REPLAY_DRIFT else res.trajectory, s.Qb, s.R, limits=limits, u_hold="linear", plan_law=own)
    note = "" if drift <= REPLAY_DRIFT else ("reference from the OCP's nodes (the replay from x0: " +
                                            (f"{drift:.3g} x an excursion off the plan's nodes)" if plan.success else f"{plan.message[:90]})"))
    return (law, note) if law.success else (None, f"the TVLQR along the plan failed: {law.message}")


def defect_summary(s: Setup, d: dict) -> dict:  # the worst one-interval defects (shares of each state's excursion): attitude, rates, tether
    return {g: float(max(d[n] for n in names)) for g, names in DEFECT_GROUPS.items()}


def fly_mpc(s: Setup, case: Case, lim: bool, slack: bool, aoa: bool):
    """The pre-stabilised shrinking-horizon MPC, inner loop every `mpc_dt` s, correction re-planned every block."""
    limits = s.limits if lim else ActuatorLimits.symmetric(np.full(s.model.nu, np.inf))
    mpc = mpc_law(s, case, limits, slack)
    traj = simulate(s.model, s.eq.x, s.t_f, mpc, dt_output=min(case.dt_output, s.t_f / 100), limits=limits)
    steps, bad = mpc.steps, sum(not st.success for st in mpc.steps)
    solver = {"success": bool(steps) and bad == 0, "status": ",".join(sorted({st.status for st in steps})),
              "message": f"{bad} of {len(steps)} QPs not solved" if bad else "", "solve_time_s": float(sum(st.solve_time for st in steps)),
              "median_step_s": float(np.median(mpc.cpu_times)) if mpc.cpu_times else None, "setup_time_s": mpc.setup_time,
              "dt_s": case.mpc_dt, "block_s": mpc.block * case.mpc_dt, "active": sorted({n for st in steps for n in mpc.active(st)})}
    return traj, solver


def mpc_law(s: Setup, case, limits, slack: bool):
    """The MPC (also flown by robustness). Inner gain: sampled LQR, Bryson on attitude and rates, 1e-3 x on the
    tether (bench/mpc.py: 1e-3 x everywhere tumbles fast_2deg +-20 deg in 110 s; Bryson everywhere misses maneuver_2 +-10 by 0.37 deg)"""
    x_min = np.full(s.model.nx, -np.inf)
    x_min[s.model.idx_eps_all] = 0.0 if slack else -np.inf
    Q_inner = s.Q.copy()
    att = [s.model.state_names.index(n) for n in ("Phi", "Theta", "Psi", "p", "q", "r")]
    Q_inner[att, att] = s.Qb[att, att]
    block = max(1, int(round(s.t_f / case.mpc_dt / case.mpc_blocks)))
    S_f = case.mpc_terminal_scale * target_weighted(s.S_f, np.isin(s.model.state_names, list(s.changes)), case.mpc_target_scale)
    return PrestabilisedMPC(s.lin, s.Q, s.R, S_f, s.z_f, s.eq, s.t_f, case.mpc_dt, limits, x_min, block=block, inner_weights=(Q_inner, s.R))


def metrics(s: Setup, traj) -> dict:
    """Cost, miss, control use and the constraints' use on the nonlinear closed loop."""
    model, eq = s.model, s.eq
    dx, du = traj.x - eq.x, traj.u_applied - eq.u
    aero = np.max(np.abs(np.concatenate([traj.outputs["alpha"], traj.outputs["beta"]])))
    return {"cost": quadratic_index(traj.t, dx, du, s.Q, s.R, s.S_f, s.z_f),
            "final_miss": {n: float(dx[-1, model.state_names.index(n)] - v) for n, v in s.changes.items()},
            "max_abs_u": dict(zip(model.input_names, np.max(np.abs(traj.u_applied), axis=0))),
            "max_abs_u_commanded": dict(zip(model.input_names, np.max(np.abs(traj.u_commanded), axis=0))),
            "max_limit_share": float(np.max(np.abs(traj.u_applied) / s.limits.u_max)), "max_aero_angle_deg": float(np.degrees(aero)),
            "t_end_s": float(traj.t[-1]), **constraint_metrics(traj, s.limits.u_max)}


def figure_data(s: Setup, traj, every: float = 10.0) -> dict:
    """The few histories the figures plot, every `every` s (kept in the case cache, not in summary.json)."""
    keep = np.unique(np.searchsorted(traj.t, np.arange(0.0, traj.t[-1] + 1e-9, every)).clip(0, traj.t.size - 1))
    main_inputs = (0, 1) if s.model.control == "aero" else ((2,) if "eps_1" in s.changes else (0, 1))
    return {"t": traj.t[keep].tolist(), "theta_1": traj.state("theta_1")[keep].tolist(), "phi_1": traj.state("phi_1")[keep].tolist(),
            "eps_1": traj.state("eps_1")[keep].tolist(), "tension": traj.outputs["tensions"][keep, 0].tolist(),
            "inputs": {s.model.input_names[i]: traj.u_applied[keep, i].tolist() for i in main_inputs}}


def reach_record(r: Reach) -> dict:
    """The largest theta_1 change reachable in t_f within the limits, eps >= 0 and |alpha|, |beta| <= 20 deg, by one OCP
    that maximises it: theta_1's target is put beyond reach (`reach_target` x the change), where ½ S (theta_1 - target)^2
    falls as theta_1(t_f) grows (the running cost shifts the optimum slightly); phi_1 keeps its target. Binding: the
    plan's active constraints. (A bisection on a hard target without the alpha-beta bound stopped at 300 iterations
    from 0.5 deg on, identically at +-10 and +-20 deg: the optimum heads for alpha near 90 deg, where no stall limits lift.)"""
    s = setup(r.maneuver, r.control)
    i_th = s.model.state_names.index("theta_1")
    z_f = s.z_f.copy()
    z_f[i_th] = r.reach_target * s.z_f[i_th]
    cons = ocp_constraints(s, True, True, True)
    res = solve_ocp(s.model, ocp_spec(s, r, cons, warm=warm_start(s, r, True), z_f=z_f))
    full = float(np.degrees(s.z_f[i_th]))
    out = {"maneuver": r.maneuver, "control": r.control, "t_f_s": s.t_f, "success": res.success, "status": res.status,
           "message": res.message, "iterations": res.iterations, "solve_time_s": res.solve_time, "reach_target_deg": r.reach_target * full,
           "reachable_fraction": 0.0, "reachable_change_deg": 0.0, "flown_scale": 0.0, "binding": res.message}
    if res.success:
        reached = res.x[-1] - s.eq.x
        frac = float(reached[i_th] / s.z_f[i_th])
        flown = 1.0 if frac >= 1.0 else float(np.floor(r.reachable_fraction * frac * 100) / 100)
        active = [a["name"] for a in res.activity if a["n_active"] > 0]
        out.update(reachable_fraction=frac, reachable_change_deg=frac * full, flown_scale=flown, binding=", ".join(active) or "-",
                   phi_1_reached_deg=float(np.degrees(reached[s.model.state_names.index("phi_1")])), predicted_cost=res.cost)
    return out


def mpc_vs_lq(records: list[dict], scaled=()) -> list[dict]:
    """Per aero maneuver (issue 12 item 4): the MPC's final miss and cost against the saturated LQ law's (an unfinished run has no miss)."""
    key = lambda q: (q["maneuver"], q["scale"], q["control"])  # noqa: E731
    lqs = {key(q): q for q in records if q["controller"] == "LQ saturated" and "metrics" in q}
    return [{"maneuver": r["maneuver"], "scale": r["scale"], "control": r["control"], "mpc_miss": case_miss(r), "lq_saturated_miss": case_miss(lq),
             "mpc_not_worse": case_miss(r) <= case_miss(lq) * (1 + 1e-6) or (r["completed"] and not lq["completed"]), "mpc_cost": r["cost"],
             "lq_saturated_cost": lq["cost"], "lq_saturated_completed": lq["completed"], "beyond_reach": r["scale"] == 1.0 and (r["maneuver"], r["control"]) in scaled}
            for r in records if r["controller"] == "MPC limits+slack" and r["control_kind"] == "aero" and "metrics" in r and key(r) in lqs
            for lq in (lqs[key(r)],)]


def case_miss(c) -> float:  # the largest final miss of a case over its target states: deg for angles, m for the stretch
    return max(abs(np.degrees(v)) if k != "eps_1" else abs(v) for k, v in c["metrics"]["final_miss"].items())


def scale_tag(c) -> str:  # '' for the maneuver as specified, ' x0.72' for its scaled (largest feasible) version
    return "" if c["scale"] == 1.0 else " x%.2f" % c["scale"]


def group_name(c, words: bool = False) -> str:  # a figure's group (maneuver, scale, control set), as names or words
    return f"{WORDS[c['maneuver']]}{scale_tag(c).replace(' x', ', scaled by ')}, {WORDS[c['control']]}" if words else f"{c['maneuver']}{scale_tag(c)}, {c['control']}"


def tables(summary: Summary) -> dict[str, str]:
    s = summary.record
    L = ["# Constraint ablation (nonlinear closed loop, faithful Table 1 preset, n = 1)", "",
         f"Success: completed, within its claims (limits, eps >= 0, |alpha|, |beta| <= {np.degrees(AOA_LIMIT):.0f} deg), every final miss "
         f"within {MISS_SHARE:.0%} of the change, and (OCP) flown cost within {COST_SHARE:.0%} of the predicted. Miss: the largest final "
         "miss (deg, or m for the stretch). Defects: the plan's worst one-interval defect, share of the excursion (attitude / rates / tether).", "",
         "| maneuver | control | controller | completed | success | cost | predicted | miss | max u | time at limit (s) | min eps (m) | "
         "max alpha/beta (deg) | defects (%) | solver (s) | active | message |", "|" + "---|" * 16]
    for c in s["cases"]:
        m, sv = c.get("metrics"), c["solver"]
        pred = f"{c['predicted_cost']:.4g}" if c.get("predicted_cost") is not None else "-"
        d = sv.get("interval_defects")
        dstr = f"{100 * d['attitude']:.2g} / {100 * d['body_rates']:.2g} / {100 * d['tether']:.2g}" if d else "-"
        cells = ["-", pred, "-", "-", "-", "-", "-"]
        if m:
            name, miss = max(m["final_miss"].items(), key=lambda kv: abs(kv[1]))
            umax = max(m["max_abs_u"].values())
            cells = [f"{m['cost']:.4g}", pred, f"{np.degrees(miss):+.3f} deg" if name != "eps_1" else f"{miss:+.1f} m",
                     f"{np.degrees(umax):.1f} deg" if c["control_kind"] == "aero" else f"{umax:.1f}", f"{m['time_at_limit_s']:.0f}",
                     f"{m['min_eps_m']:.1f}", f"{m['max_aero_angle_deg']:.1f}"]
        L.append(f"| {c['maneuver']}{scale_tag(c)} | {c['control']} | {c['controller']} | "
                 f"{'yes' if c['completed'] else 'no'} | {'yes' if c['success'] else 'no'} | " + " | ".join(cells) +
                 f" | {dstr} | {sv['solve_time_s']:.1f} | {', '.join(c['active_constraints']) or '-'} | {c['message'][:120]} |")
    L += ["", "## Reachability (an OCP maximising theta_1's change: limits, eps >= 0, |alpha|, |beta| <= 20 deg)", "Not flown, beyond "
          "reach: " + (", ".join(sorted({f"{c['maneuver']} {c['control']} {c['controller']}" for c in s.get("not_flown_beyond_reach", [])})) or "-"), "",
          "| maneuver | control | solver | reachable theta_1 change (deg) | phi_1 reached (deg) | flown version | binding (active) |",
          "|---|---|---|---|---|---|---|"]
    for r in s["reachability"]:
        full = np.degrees(MANEUVERS[r["maneuver"]][0]["theta_1"])
        L.append(f"| {r['maneuver']} | {r['control']} | {r['status']}, {r['iterations']} it | {r['reachable_change_deg']:.3f} | "
                 f"{r.get('phi_1_reached_deg', float('nan')):.3f} | x{r['flown_scale']:.2f} ({r['flown_scale'] * full:.2f} deg) | "
                 f"{r['binding'][:160] or '-'} |")
    return {"table.md": "\n".join(L) + "\n"}


def figures(summary: Summary):
    cases, figs = summary.record["cases"], summary.data["figures"]
    groups = sorted({group_name(c) for c in cases}, key=lambda g: [group_name(c) for c in cases].index(g))
    for g in groups:
        members = [(c, figs[i]) for i, c in enumerate(cases) if group_name(c) == g and i in figs]
        if members:
            yield f"{g.replace(', ', '_').replace(' ', '_')}.png", group_figure(g, members)
    yield "cost_and_miss.png", cost_and_miss_figure(cases)


def group_figure(g: str, members):
    c0 = members[0][0]
    aero, radial = c0["control_kind"] == "aero", "eps_1" in c0["changes"]
    show = [(c, f) for c, f in members if c["controller"] in ("LQ ideal", "LQ saturated", "OCP limits+slack", "OCP limits+slack+AoA", "MPC limits+slack")]
    style = {"LQ ideal": ":", "LQ saturated": "--"}
    panels = []
    for state, label in ((("eps_1", f"stretch {symbol('eps_1')} [m]"),) if radial else
                         (("theta_1", f"{symbol('theta_1')} [deg]"), ("phi_1", f"{symbol('phi_1')} [deg]"))):
        conv = (lambda v: np.asarray(v)) if state == "eps_1" else (lambda v: np.degrees(v))
        x_eq = setup(c0["maneuver"], c0["control"], c0["scale"]).eq.x[setup(c0["maneuver"], c0["control"]).model.state_names.index(state)]
        panels.append(Panel([Curve(np.array(f["t"]), conv(f[state]), c["controller"], style.get(c["controller"], "-")) for c, f in show],
                            label, f"{symbol(state)}: from the equilibrium to the target (dashed)",
                            lines=((float(conv(x_eq + c0["changes"][state])), "target"),)))
    for name in members[0][1]["inputs"]:
        conv = np.degrees if aero else np.asarray
        lim = c0["limits"][name]
        panels.append(Panel([Curve(np.array(f["t"]), conv(f["inputs"][name]), c["controller"], style.get(c["controller"], "-")) for c, f in show],
                            f"{symbol(name)} [{'deg' if aero else ('N' if name in ('Tx', 'Ty', 'Tz') else 'N m')}]", f"applied {symbol(name)} and its limits",
                            lines=((float(conv(lim)), "limit"), (float(-conv(lim)), "-limit"))))
    panels.append(Panel([Curve(np.array(f["t"]), np.array(f["tension"]), c["controller"], style.get(c["controller"], "-")) for c, f in show],
                        "tension [N]", "tether tension (zero = slack)", lines=((0.0, "slack"),)))
    return time_histories(panels, f"Constraint ablation, {group_name(c0, True)}: key controllers on the nonlinear model", xlabel="time [s]",
                          ncols=2, width=14)


def cost_and_miss_figure(cases):
    """Heat table: the flown cost over the LQ ideal law's, per maneuver and controller; failures hatched with the reason."""
    groups = list(dict.fromkeys(group_name(c) for c in cases))
    ctrls = list(dict.fromkeys(c["controller"] for c in cases))
    ratio, notes = np.full((len(groups), len(ctrls)), np.nan), [["not flown\n(beyond reach)" for _ in ctrls] for _ in groups]
    for i, g in enumerate(groups):
        ref = next((c for c in cases if group_name(c) == g and c["controller"] == "LQ ideal" and "metrics" in c), None)
        for c in (c for c in cases if group_name(c) == g):
            j = ctrls.index(c["controller"])
            if "metrics" in c and ref is not None:
                unit = "m" if "eps_1" in c["changes"] else "deg"
                ratio[i, j] = c["metrics"]["cost"] / ref["metrics"]["cost"]
                notes[i][j] = f"{ratio[i, j]:.3g}x\nmiss {case_miss(c):.2g} {unit}" + ("" if c["success"] else "\nFAILED")
            else:
                notes[i][j] = "FAILED\n" + c["message"][:18]
            if "metrics" in c and not c["success"]:
                ratio[i, j] = np.nan if not c["completed"] else ratio[i, j]
    words = [group_name(next(c for c in cases if group_name(c) == g), True) for g in groups]
    return ratio_table(words, ctrls, ratio, notes, "Constraint ablation: flown cost over the LQ ideal law's (color) and final miss; FAILED = goal not met",
                       "flown cost / LQ ideal cost [-]")


if __name__ == "__main__":
    main(NAME, run, Config(), QUICK, figures=figures, tables=tables)
