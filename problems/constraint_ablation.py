"""Constraint ablation: what the paper's unconstrained laws lose or violate, case by case.

Question: the paper states two constraints and then sets them aside: a tether cannot push
(eps_j >= 0) and control surfaces and thrusters have limits. On the nonlinear model, how do the
unconstrained terminal LQ law (ideal actuators, and with realistic saturation in the simulation), the
multiple-shooting OCP (Ipopt) without constraints, with deflection/thrust limits, with the slack
constraint, with both, and a shrinking-horizon linear MPC (OSQP) with both compare?

Setup: faithful Table 1 preset, n = 1, the index of Eq. 20 with the maneuvers study's weights (1e-3 x
Bryson Q, Bryson R, S_f from the terminal sizes of weights.TERMINAL_LIMITS: 0.01 deg, 5 m, 1 deg). The paper's two
maneuvers (+1 deg in 2000 s, +2 deg in 3000 s in theta_1 and phi_1), a fast one (+2 deg in 1000 s) that makes the
deflection limits bite, and a radial reel-in 1.8 km up the tether in 400 s (63 m more than the
equilibrium stretch, so the linear law, whose tether can push, flies it slack; R / 100 and a 200 N
thruster since it needs ~170 N). Controls: aerodynamic at 10 and 20 deg limits, reaction at 20 N /
1 N m. The OCP uses N = 100 intervals and 20 s collocation steps, warm-started from the terminal-LQ
closed loop (saturated when the OCP has any constraint); its open-loop solution is replayed on the nonlinear
model with an LQR correcting around it (u = u_ocp - K (x - x_ocp), saturated when limited). The MPC
re-solves the remaining maneuver every 20 s. Every metric is measured on the nonlinear closed loop.

Reproduces: no figure of the paper (it drops both constraints); the maneuvers of Figs. 12-18 and a
radial one, with the constraints put back. Writes ``results/constraint_ablation/`` (summary.json
with a ``cases`` list, table.md, figures).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np

from tether_ocp import (ActuatorLimits, TimeVaryingFeedback, build_model, find_equilibrium, finite_horizon_lq, linearize,
                        lqr, paper_1994, simulate)
from tether_ocp.metrics import constraint_metrics, quadratic_index
from tether_ocp.ocp import ControlBounds, OCPSpec, TetherSlack, solve_ocp
from tether_ocp.plotting import BarPanel, Curve, Panel, bar_grid, time_histories
from tether_ocp.shrinking_mpc import ShrinkingHorizonMPC
from tether_ocp.studies import Progress, Summary, main
from tether_ocp.weights import TERMINAL_LIMITS, maneuver_weights, max_control_vector, max_state_vector

NAME = "constraint_ablation"
TERMINAL = TERMINAL_LIMITS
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


@dataclass(frozen=True)
class ControllerSpec:
    """One controller of the ablation: its kind and which of the paper's two constraints it respects.

    kind "lq": the terminal LQ law (`limits`: saturated in the simulation); "ocp": the OCP replayed with an LQR
    around it (`limits`: ControlBounds and a saturated replay, `slack`: eps >= 0 at every collocation point);
    "mpc": the shrinking-horizon linear MPC (`limits`: input bounds, `slack`: eps >= 0 on every predicted state).
    """

    kind: Literal["lq", "ocp", "mpc"]
    limits: bool = False
    slack: bool = False


CONTROLLERS = {
    "LQ ideal": ControllerSpec("lq"),
    "LQ saturated": ControllerSpec("lq", limits=True),
    "OCP unconstrained": ControllerSpec("ocp"),
    "OCP limits": ControllerSpec("ocp", limits=True),
    "OCP slack": ControllerSpec("ocp", slack=True),
    "OCP limits+slack": ControllerSpec("ocp", limits=True, slack=True),
    "MPC limits+slack": ControllerSpec("mpc", limits=True, slack=True),
}


@dataclass(frozen=True)
class Config:
    maneuvers: tuple[str, ...] = tuple(MANEUVERS)
    controls: tuple[str, ...] = tuple(CONTROLS)
    controllers: tuple[str, ...] = tuple(CONTROLLERS)
    N: int = 100  # OCP intervals (piecewise-constant controls)
    collocation_step_s: float = 20.0  # Gauss-Legendre collocation step of the OCP (3 points), s
    ocp_max_iter: int = 150
    mpc_dt: float = 20.0  # MPC sample time, s (the horizon shrinks to the end of the maneuver)
    dt_output: float = 5.0


QUICK = Config(maneuvers=("radial_reel_in",), controls=("thrust_200N",), controllers=("LQ ideal", "OCP limits+slack", "MPC limits+slack"), N=20)


def run(cfg: Config = Config()) -> Summary:
    started = time.perf_counter()
    combos = [(mv, ck, ct) for mv in cfg.maneuvers for ck in cfg.controls if ck in MANEUVERS[mv][2] for ct in cfg.controllers]
    prog = Progress(NAME, len(combos))
    cases, trajs = [], {}
    for mv, ck, ct in combos:
        prog.step(f"{mv}, {ck}, {ct}")
        rec, tr = run_case(mv, ck, ct, cfg)
        cases.append(rec)
        if tr is not None and tr.success:
            trajs[(mv, ck, ct)] = tr
    return Summary(NAME, {"config": asdict(cfg), "cases": cases}, trajs, started=started)


@dataclass(frozen=True)
class Case:
    """One maneuver and control set: model, operating point, linear model and the index of Eq. 20."""

    model: object
    eq: object
    lin: object
    Q: np.ndarray
    R: np.ndarray
    S_f: np.ndarray
    z_f: np.ndarray
    t_f: float
    limits: ActuatorLimits
    K_hold: np.ndarray  # the LQR that corrects around an OCP solution on replay


def setup(maneuver, control_key) -> Case:
    control, umax = CONTROLS[control_key]
    model = build_model(paper_1994(), 1, control)
    eq = find_equilibrium(model)
    lin = linearize(model, eq)
    changes, t_f, _ = MANEUVERS[maneuver]
    z_f = np.zeros(model.nx)
    for name, v in changes.items():
        z_f[model.state_names.index(name)] = v
    Qb, R, S_f = maneuver_weights(model, eq.x, TERMINAL)
    if maneuver == "radial_reel_in":
        R = 1e-2 * R  # a reel-in by thrust needs ~170 N at the end; the default 2 N Bryson scale would refuse to move
    return Case(model, eq, lin, 1e-3 * Qb, R, S_f, z_f, t_f, ActuatorLimits.symmetric(umax), lqr(lin.A, lin.B, Qb, R).K)


def run_case(maneuver, control_key, controller, cfg):
    """One controller on one maneuver: its law, the nonlinear closed loop, and the metrics measured on it."""
    case = setup(maneuver, control_key)
    spec = CONTROLLERS[controller]
    rec = {"maneuver": maneuver, "control": control_key, "control_kind": case.model.control, "controller": controller,
           "limits": dict(zip(case.model.input_names, case.limits.u_max)), "t_f_s": case.t_f, "active_constraints": []}
    t0 = time.perf_counter()
    lq = finite_horizon_lq(case.lin.A, case.lin.B, case.Q, case.R, S_f=case.S_f, z_f=case.z_f, t_f=case.t_f, grid_step=case.t_f / 400)
    fly = {"lq": fly_lq, "ocp": fly_ocp, "mpc": fly_mpc}[spec.kind]
    traj, solver, active = fly(case, spec, lq, cfg, t0)
    rec["active_constraints"] = active
    rec["solver"] = solver
    rec["wall_time_s"] = time.perf_counter() - t0
    rec["simulation_success"] = bool(traj is not None and traj.success)
    rec["success"] = bool(solver["success"] and rec["simulation_success"])
    if traj is not None and traj.success:
        rec["metrics"] = metrics(case, traj, MANEUVERS[maneuver][0])
    return rec, traj


def fly_lq(case: Case, spec: ControllerSpec, lq, cfg: Config, t0: float):
    """The terminal LQ law, saturated in the simulation when `spec.limits`."""
    law = TimeVaryingFeedback.from_lq(lq, case.eq, limits=case.limits if spec.limits else None)
    solver = {"success": True, "status": "n/a", "message": "", "solve_time_s": time.perf_counter() - t0}
    return simulate(case.model, case.eq.x, case.t_f, law, dt_output=min(cfg.dt_output, case.t_f / 100)), solver, []


def fly_ocp(case: Case, spec: ControllerSpec, lq, cfg: Config, t0: float):
    """The OCP (warm-started from the LQ closed loop), replayed on the nonlinear model with the LQR correcting around it."""
    model, eq, t_f = case.model, case.eq, case.t_f
    cons = ([ControlBounds(case.limits.u_min, case.limits.u_max)] if spec.limits else []) + ([TetherSlack(intermediate=True)] if spec.slack else [])
    warm = simulate(model, eq.x, t_f, TimeVaryingFeedback.from_lq(lq, eq, limits=case.limits if cons else None), t_eval=np.linspace(0.0, t_f, cfg.N + 1))
    spec_ocp = OCPSpec(t_f=t_f, N=cfg.N, x0=eq.x, x_eq=eq.x, u_eq=eq.u, Q=case.Q, R=case.R, S_f=case.S_f, z_f=case.z_f, constraints=tuple(cons),
                       substeps=max(1, int(round(t_f / cfg.N / cfg.collocation_step_s))), state_scale=max_state_vector(model, eq.x),
                       control_scale=max_control_vector(model), warm_start=(warm.x, warm.u_applied[:-1]) if warm.success else None,
                       max_iter=cfg.ocp_max_iter)
    res = solve_ocp(model, spec_ocp)
    solver = {"success": res.success, "status": res.status, "message": res.message, "solve_time_s": res.solve_time,
              "iterations": res.iterations, "predicted_cost": res.cost, "activity": res.activity}
    active = [a["name"] for a in res.activity if a["n_active"] > 0]
    if not res.success:
        return None, solver, active
    law = TimeVaryingFeedback.tracking(res.trajectory, case.K_hold, eq.x, eq.u, limits=case.limits if spec.limits else None)
    return simulate(model, eq.x, t_f, law, dt_output=min(5.0, t_f / 100)), solver, active


def fly_mpc(case: Case, spec: ControllerSpec, lq, cfg: Config, t0: float):
    """The shrinking-horizon linear MPC on the index of Eq. 20, re-solved every `cfg.mpc_dt`."""
    model = case.model
    x_min = np.full(model.nx, -np.inf)
    if spec.slack:
        x_min[model.idx_eps_all] = 0.0
    limits = case.limits if spec.limits else ActuatorLimits.symmetric(np.full(model.nu, np.inf))
    mpc = ShrinkingHorizonMPC(case.lin, case.Q, case.R, case.S_f, case.z_f, case.eq, case.t_f, cfg.mpc_dt, limits, x_min)
    traj = simulate(model, case.eq.x, case.t_f, mpc, dt_output=min(cfg.dt_output, case.t_f / 100), limits=limits)
    steps = mpc.steps
    solver = {"success": bool(steps and all(s.success for s in steps)), "status": ",".join(sorted({s.status for s in steps})),
              "message": f"{sum(not s.success for s in steps)} of {len(steps)} steps not solved",
              "solve_time_s": float(sum(s.solve_time for s in steps)), "median_step_s": float(np.median([s.solve_time for s in steps])),
              "setup_time_s": mpc.setup_time}
    return traj, solver, sorted({name for s in steps for name in mpc.active(s)})


def metrics(case: Case, traj, changes: dict) -> dict:
    """Cost, miss, control use and the two constraints' violations on the nonlinear closed loop."""
    model, eq = case.model, case.eq
    dx, du = traj.x - eq.x, traj.u_applied - eq.u
    return {
        "cost": quadratic_index(traj.t, dx, du, case.Q, case.R, case.S_f, case.z_f),
        "final_miss": {n: float(dx[-1, model.state_names.index(n)] - v) for n, v in changes.items()},
        "max_abs_u": dict(zip(model.input_names, np.max(np.abs(traj.u_applied), axis=0))),
        "max_abs_u_commanded": dict(zip(model.input_names, np.max(np.abs(traj.u_commanded), axis=0))),
        **constraint_metrics(traj, case.limits.u_max),
    }


def tables(summary: Summary) -> dict[str, str]:
    s = summary.record
    L = ["# Constraint ablation (nonlinear closed loop, faithful Table 1 preset, n = 1)", "",
         "Miss: the largest final miss over the target states (deg for angles, m for stretch). Violations are amount x time: "
         "slack in m s (eps < 0), limits in (commanded - bound) x s.", "",
         "| maneuver | control | controller | success | cost | miss | max u | time at limit (s) | min eps (m) | min tension (N) | "
         "slack viol. (m s) | limit viol. | solver time (s) | active |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in s["cases"]:
        m = c.get("metrics")
        if not m:
            L.append(f"| {c['maneuver']} | {c['control']} | {c['controller']} | no: {c['solver']['message'][:80]} | | | | | | | | | "
                     f"{c['solver']['solve_time_s']:.1f} | |")
            continue
        miss = max(m["final_miss"].items(), key=lambda kv: abs(kv[1]))
        mv = f"{np.degrees(miss[1]):+.3f} deg" if miss[0] != "eps_1" else f"{miss[1]:+.1f} m"
        umax = max(m["max_abs_u"].values())
        ustr = f"{np.degrees(umax):.1f} deg" if c["control_kind"] == "aero" else f"{umax:.1f}"
        L.append(f"| {c['maneuver']} | {c['control']} | {c['controller']} | {'yes' if c['success'] else 'no'} | {m['cost']:.4g} | {mv} | {ustr} | "
                 f"{m['time_at_limit_s']:.0f} | {m['min_eps_m']:.1f} | {m['min_tension_N']:.2f} | {m['slack_violation_m_s']:.3g} | "
                 f"{m['limit_violation_commanded_u_s']:.3g} | {c['solver']['solve_time_s']:.2f} | {', '.join(c['active_constraints']) or '-'} |")
    return {"table.md": "\n".join(L) + "\n"}


def figures(summary: Summary):
    s, trajs = summary.record, summary.data
    deg = np.degrees
    for mv, ck in sorted({(a, b) for a, b, _ in trajs}):
        panels = []
        model_names = next(tr for (a, b, _), tr in trajs.items() if (a, b) == (mv, ck)).state_names
        main = "eps_1" if mv == "radial_reel_in" else "theta_1"
        for state, fn, label in ((main, (lambda v: v) if main == "eps_1" else deg, "eps_1 (m)" if main == "eps_1" else "theta_1 (deg)"),
                                 ("phi_1", deg, "phi_1 (deg)")):
            i = model_names.index(state)
            panels.append(Panel([Curve(tr.t, fn(tr.x[:, i]), ct, "--" if ct.startswith("LQ") else "-") for (a, b, ct), tr in trajs.items()
                                 if (a, b) == (mv, ck)], label, state))
        if main == "eps_1":  # the radial move has no phi_1 motion: show the end of the reel-in, where the tether goes slack
            i = model_names.index("eps_1")
            t_f = MANEUVERS[mv][1]
            panels[1] = Panel([Curve(tr.t[tr.t >= 0.8 * t_f], tr.x[tr.t >= 0.8 * t_f, i], ct, "--" if ct.startswith("LQ") else "-")
                               for (a, b, ct), tr in trajs.items() if (a, b) == (mv, ck)],
                              "eps_1 (m)", "eps_1 in the last 20 % (below 0 = slack tether)")
        conv = deg if CONTROLS[ck][0] == "aero" else (lambda v: v)
        panels.append(Panel([Curve(tr.t, conv(tr.u_applied[:, 0 if CONTROLS[ck][0] == "aero" else (2 if mv == "radial_reel_in" else 0)]), ct)
                             for (a, b, ct), tr in trajs.items() if (a, b) == (mv, ck)],
                            "delta_e (deg)" if CONTROLS[ck][0] == "aero" else ("Tz (N)" if mv == "radial_reel_in" else "Tx (N)"), "applied control"))
        panels.append(Panel([Curve(tr.t, tr.outputs["tensions"][:, 0], ct) for (a, b, ct), tr in trajs.items() if (a, b) == (mv, ck)],
                            "tension (N)", "tether tension (zero = slack)"))
        yield f"{mv}_{ck}.png", time_histories(panels, f"{mv}, {ck}: key controllers on the nonlinear model", xlabel="time (s)", ncols=2, width=12)
    yield "cost_and_miss.png", cost_and_miss_figure(s)


def case_miss(c) -> float:
    """The largest final miss of a case over its target states: deg for angles, m for the stretch."""
    return max(abs(np.degrees(v)) if k != "eps_1" else abs(v) for k, v in c["metrics"]["final_miss"].items())


def cost_and_miss_figure(s):
    """Per maneuver and control set: the nonlinear closed-loop cost and final miss of each controller (log scales)."""
    groups = sorted({(c["maneuver"], c["control"]) for c in s["cases"]}, key=lambda g: (list(MANEUVERS).index(g[0]), g[1]))
    panels = []
    for mv, ck in groups:
        cs = [c for c in s["cases"] if (c["maneuver"], c["control"]) == (mv, ck)]
        names = [c["controller"] for c in cs]
        unit = "m" if mv == "radial_reel_in" else "deg"
        panels.append(BarPanel(names, [c["metrics"]["cost"] if c.get("metrics") else np.nan for c in cs], "cost (Eq. 20 index)",
                               f"{mv}, {ck}: cost", log=True))
        panels.append(BarPanel(names, [case_miss(c) if c.get("metrics") else np.nan for c in cs], f"final miss ({unit})",
                               f"{mv}, {ck}: miss", log=True))
    return bar_grid(panels, "Constraint ablation: cost and final miss per case, nonlinear closed loop (no bar = failed)", ncols=4)


if __name__ == "__main__":
    main(NAME, run, Config(), QUICK, figures=figures, tables=tables)
