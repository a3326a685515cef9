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
closed loop (saturated when the OCP has limits); its open-loop solution is replayed on the nonlinear
model with an LQR correcting around it (u = u_ocp - K (x - x_ocp), saturated when limited). The MPC
re-solves the remaining maneuver every 20 s. Every metric is measured on the nonlinear closed loop.
Writes ``results/constraint_ablation/`` (summary.json with a ``cases`` list, table.md, figures).
"""

from __future__ import annotations

import sys
import time
from dataclasses import asdict, dataclass

import numpy as np

from tether_ocp import (ActuatorLimits, TimeVaryingFeedback, bryson, build_model, find_equilibrium, finite_horizon_lq, linearize, lqr,
                        paper_1994, simulate)
from tether_ocp.mpc import LinearMPC, discretize_cost
from tether_ocp.ocp import ControlBounds, OCPSpec, TetherSlack, solve_ocp
from tether_ocp.plotting import BarPanel, Curve, Panel, bar_grid, time_histories
from tether_ocp.studies import Progress, provenance, write_results
from tether_ocp.weights import TERMINAL_LIMITS, max_control_vector, max_state_vector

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
CONTROLLERS = ("LQ ideal", "LQ saturated", "OCP unconstrained", "OCP limits", "OCP slack", "OCP limits+slack", "MPC limits+slack")


@dataclass(frozen=True)
class Config:
    maneuvers: tuple[str, ...] = tuple(MANEUVERS)
    controls: tuple[str, ...] = tuple(CONTROLS)
    controllers: tuple[str, ...] = CONTROLLERS
    N: int = 100  # OCP intervals (piecewise-constant controls)
    collocation_step_s: float = 20.0  # Gauss-Legendre collocation step of the OCP (3 points), s
    ocp_max_iter: int = 150
    mpc_dt: float = 20.0  # MPC sample time, s (the horizon shrinks to the end of the maneuver)
    dt_output: float = 5.0


QUICK = Config(maneuvers=("radial_reel_in",), controls=("thrust_200N",), controllers=("LQ ideal", "OCP limits+slack", "MPC limits+slack"), N=20)


#: OSQP settings of the maneuver MPC. The terminal weight S_f (1/(0.01 deg)^2-type) makes these QPs badly scaled:
#: at LinearMPC's default eps 3e-5 the first moves are inaccurate enough that even on the nominal linear plant the
#: closed loop ends at half the target angle; tight tolerances with polishing follow the plan
MPC_ACCURACY = dict(eps_abs=1e-9, eps_rel=1e-9, polish=True, max_iter=200000)


class ShrinkingHorizonMPC:
    """Linear MPC (OSQP) on the terminal index of Eq. 20: at sample k the horizon is the rest of the maneuver.

    Stage cost on deviations from the equilibrium (z_r = 0, the sampled Q and R of the terminal LQ), terminal
    cost S_f on the miss at t_f, deflection/thrust bounds and eps >= 0 on every predicted state. A receding
    horizon that tracks a path to the target fails here: holding a displaced tether needs a steady force that
    aerodynamic control cannot produce (the maneuvers study), so the MPC must, like the terminal LQ, aim at t_f
    and let the tether swing. LinearMPC fixes its horizon at construction, so one is built per horizon length
    (setup time reported separately).
    """

    def __init__(self, lin, Q, R, S_f, z_f, eq, t_f, dt, limits, x_min):
        self.sample_time, self.t_f, self.eq, self.z_f = dt, t_f, eq, z_f
        self.n_steps = int(round(t_f / dt))
        self.Qd, self.Rd, self.Nd = discretize_cost(lin.A, lin.B, Q + 1e-9 * np.eye(lin.A.shape[0]), R, dt)
        self.args = dict(dt=dt, x_eq=eq.x, u_eq=eq.u, u_min=limits.u_min, u_max=limits.u_max, x_min=x_min, terminal=S_f, **MPC_ACCURACY)
        self.lin, self.steps, self.setup_time = lin, [], 0.0

    def __call__(self, t, x):
        k = min(int(round(t / self.sample_time)), self.n_steps - 1)
        H = self.n_steps - k
        t0 = time.perf_counter()
        mpc = LinearMPC(self.lin.A, self.lin.B, self.Qd, self.Rd, N=self.Nd, horizon=H, **self.args)
        self.setup_time += time.perf_counter() - t0
        x_ref = np.tile(self.eq.x, (H + 1, 1))
        x_ref[-1] += self.z_f
        st = mpc.step(np.asarray(x, float), x_ref)
        self.steps.append(st)
        return st.u

    def active(self, st):
        names = []
        if np.any(np.isclose(st.u, self.args["u_min"]) | np.isclose(st.u, self.args["u_max"])):
            names.append("control_bounds")
        if st.success and np.any(st.predicted_x[:, np.isfinite(self.args["x_min"])] <= 1e-6):
            names.append("slack")
        return names


def setup(maneuver, control_key):
    control, umax = CONTROLS[control_key]
    model = build_model(paper_1994(), 1, control)
    eq = find_equilibrium(model)
    lin = linearize(model, eq)
    changes, t_f, _ = MANEUVERS[maneuver]
    z_f = np.zeros(model.nx)
    for name, v in changes.items():
        z_f[model.state_names.index(name)] = v
    Qb, R = bryson(max_state_vector(model, eq.x), max_control_vector(model))
    if maneuver == "radial_reel_in":
        R = 1e-2 * R  # a reel-in by thrust needs ~170 N at the end; the default 2 N Bryson scale would refuse to move
    S_f = np.diag(1.0 / max_state_vector(model, eq.x, TERMINAL) ** 2)
    limits = ActuatorLimits.symmetric(umax)
    K_hold = lqr(lin.A, lin.B, Qb, R).K  # the LQR that corrects around an OCP solution on replay
    return model, eq, lin, 1e-3 * Qb, R, S_f, z_f, t_f, limits, K_hold


def index_cost(t, dx, du, Q, R, S_f, z_f):
    run = np.einsum("ti,ij,tj->t", dx, Q, dx) + np.einsum("ti,ij,tj->t", du, R, du)
    miss = dx[-1] - z_f
    return float(0.5 * miss @ S_f @ miss + 0.5 * np.trapezoid(run, t))


def metrics(model, eq, traj, Q, R, S_f, z_f, t_f, limits, changes):
    t = traj.t
    dx, du = traj.x - eq.x, traj.u_applied - eq.u
    eps = traj.x[:, model.idx_eps_all]
    T = traj.outputs["tensions"]
    at_limit = np.any(np.abs(traj.u_applied) >= limits.u_max * (1 - 1e-6), axis=1)
    over = np.maximum(np.abs(traj.u_commanded) - limits.u_max, 0.0).sum(axis=1)
    return {
        "cost": index_cost(t, dx, du, Q, R, S_f, z_f),
        "final_miss": {n: float(dx[-1, model.state_names.index(n)] - v) for n, v in changes.items()},
        "max_abs_u": dict(zip(model.input_names, np.max(np.abs(traj.u_applied), axis=0))),
        "max_abs_u_commanded": dict(zip(model.input_names, np.max(np.abs(traj.u_commanded), axis=0))),
        "time_at_limit_s": float(np.trapezoid(at_limit.astype(float), t)),
        "min_eps_m": float(eps.min()), "min_tension_N": float(T.min()),
        "slack_violation_m_s": float(np.trapezoid(np.maximum(-eps, 0.0).sum(axis=1), t)),
        "limit_violation_commanded_u_s": float(np.trapezoid(over, t)),
    }


def replay(model, eq, t_nodes, x_nodes, u_nodes, K, limits, T):
    """The OCP solution on the nonlinear model: u = u_ocp(t) - K (x - x_ocp(t)), saturated by `limits`."""
    u_ext = np.vstack([u_nodes, u_nodes[-1:]])
    k = u_ext - eq.u + (x_nodes - eq.x) @ K.T
    law = TimeVaryingFeedback(t_nodes, np.repeat(K[None], t_nodes.size, axis=0), k, eq.x, eq.u, limits=limits)
    return simulate(model, eq.x, T, law, dt_output=min(5.0, T / 100))


def run_case(maneuver, control_key, controller, cfg):
    model, eq, lin, Q, R, S_f, z_f, t_f, limits, K_hold = setup(maneuver, control_key)
    changes = MANEUVERS[maneuver][0]
    rec = {"maneuver": maneuver, "control": control_key, "control_kind": model.control, "controller": controller,
           "limits": dict(zip(model.input_names, limits.u_max)), "t_f_s": t_f, "active_constraints": []}
    t0 = time.perf_counter()
    lq = finite_horizon_lq(lin.A, lin.B, Q, R, S_f=S_f, z_f=z_f, t_f=t_f, grid_step=t_f / 400)
    traj, solver = None, {"success": True, "status": "n/a", "message": "", "solve_time_s": 0.0}
    if controller in ("LQ ideal", "LQ saturated"):
        lim = limits if controller == "LQ saturated" else None
        law = TimeVaryingFeedback(lq.t, lq.K_grid, lq.k_grid, eq.x, eq.u, limits=lim)
        solver["solve_time_s"] = time.perf_counter() - t0
        traj = simulate(model, eq.x, t_f, law, dt_output=min(cfg.dt_output, t_f / 100))
    elif controller.startswith("OCP"):
        cons = []
        if "limits" in controller:
            cons.append(ControlBounds(limits.u_min, limits.u_max))
        if "slack" in controller:
            cons.append(TetherSlack(intermediate=True))
        nodes = np.linspace(0.0, t_f, cfg.N + 1)
        warm = simulate(model, eq.x, t_f, TimeVaryingFeedback(lq.t, lq.K_grid, lq.k_grid, eq.x, eq.u, limits=limits if cons else None),
                        t_eval=nodes)
        ws = (warm.x, warm.u_applied[:-1]) if warm.success else None
        sub = max(1, int(round(t_f / cfg.N / cfg.collocation_step_s)))
        spec = OCPSpec(t_f=t_f, N=cfg.N, x0=eq.x, x_eq=eq.x, u_eq=eq.u, Q=Q, R=R, S_f=S_f, z_f=z_f, constraints=tuple(cons), substeps=sub,
                       state_scale=max_state_vector(model, eq.x), control_scale=max_control_vector(model), warm_start=ws,
                       max_iter=cfg.ocp_max_iter)
        res = solve_ocp(model, spec)
        solver = {"success": res.success, "status": res.status, "message": res.message, "solve_time_s": res.solve_time,
                  "iterations": res.iterations, "predicted_cost": res.cost, "activity": res.activity}
        rec["active_constraints"] = [a["name"] for a in res.activity if a["n_active"] > 0]
        if res.success:
            traj = replay(model, eq, res.t, res.x, res.u, K_hold, limits if "limits" in controller else None, t_f)
    else:  # shrinking-horizon linear MPC with both constraints on the index of Eq. 20 (see ShrinkingHorizonMPC)
        x_min = np.full(model.nx, -np.inf)
        x_min[model.idx_eps_all] = 0.0
        mpc = ShrinkingHorizonMPC(lin, Q, R, S_f, z_f, eq, t_f, cfg.mpc_dt, limits, x_min)
        traj = simulate(model, eq.x, t_f, mpc, dt_output=min(cfg.dt_output, t_f / 100), limits=limits)
        steps = mpc.steps
        solver = {"success": bool(steps and all(s.success for s in steps)), "status": ",".join(sorted({s.status for s in steps})),
                  "message": f"{sum(not s.success for s in steps)} of {len(steps)} steps not solved",
                  "solve_time_s": float(sum(s.solve_time for s in steps)), "median_step_s": float(np.median([s.solve_time for s in steps])),
                  "setup_time_s": mpc.setup_time}
        rec["active_constraints"] = sorted({name for s in steps for name in mpc.active(s)})
    rec["solver"] = solver
    rec["wall_time_s"] = time.perf_counter() - t0
    rec["simulation_success"] = bool(traj is not None and traj.success)
    rec["success"] = bool(solver["success"] and rec["simulation_success"])
    if traj is not None and traj.success:
        rec["metrics"] = metrics(model, eq, traj, Q, R, S_f, z_f, t_f, limits, changes)
    return rec, traj


def run(cfg: Config = Config(), progress: Progress | None = None):
    started = time.perf_counter()
    combos = [(mv, ck, ct) for mv in cfg.maneuvers for ck in cfg.controls if ck in MANEUVERS[mv][2] for ct in cfg.controllers]
    prog = progress or Progress(NAME, len(combos))
    cases, trajs = [], {}
    for mv, ck, ct in combos:
        prog.step(f"{mv}, {ck}, {ct}")
        rec, tr = run_case(mv, ck, ct, cfg)
        cases.append(rec)
        if tr is not None and tr.success:
            trajs[(mv, ck, ct)] = tr
    return {"config": asdict(cfg), "cases": cases, "provenance": provenance(started)}, trajs


def table_markdown(s) -> str:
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
    return "\n".join(L) + "\n"


def figures(s, trajs, cfg):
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


def main(cfg: Config = Config()) -> None:
    prog = Progress(NAME)
    summary, trajs = run(cfg, prog)
    write_results(NAME, summary, figures(summary, trajs, cfg), {"table.md": table_markdown(summary)}, prog)


if __name__ == "__main__":
    main(QUICK if "--quick" in sys.argv else Config())
