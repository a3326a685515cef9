"""Maneuvers with the finite-horizon terminal LQ controller (paper Eqs. 20-23, Figs. 12-18).

Question: can the linear terminal controller move the vehicle to a new position on the nonlinear
model? Maneuver 1 changes the in-plane and out-of-plane angles each by 1 deg in 2000 s, maneuver 2
by 2 deg in 3000 s, with every other state kept at its (initial) equilibrium value; equatorial
circular orbit, still air; aerodynamic and reaction control; faithful and calibrated presets. After
t_f the vehicle is held at the target by an LQR about the trim found with the controls free (the
target is not a natural equilibrium). Is the paper's observation (the vehicle first pushed forward,
then rearward) reproduced? And how does the terminal-only index (Eq. 20) compare with a tracking
index (a smooth reference z_r from the initial to the target position)? Writes ``results/maneuvers/``.
"""

from __future__ import annotations

import sys
import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from tether_ocp import (StateFeedback, TimeVaryingFeedback, bryson, build_model, find_equilibrium, finite_horizon_lq, linearize, lqr,
                        paper_1994, paper_1994_calibrated, polynomial_tracking_lq, simulate)
from tether_ocp.plotting import Curve, Panel, bar_chart, time_histories
from tether_ocp.studies import Progress, provenance, write_results
from tether_ocp.weights import DEFAULT_CONTROL_LIMITS, TERMINAL_LIMITS, StateLimits, max_control_vector, max_state_vector

NAME = "maneuvers"
PRESETS = {"faithful": paper_1994, "calibrated": paper_1994_calibrated}
MANEUVERS = {"maneuver_1": (1.0, 2000.0), "maneuver_2": (2.0, 3000.0)}  # (angle change deg, duration s)

MAX_TRIM_ANGLE_DEG = 30.0  # a trim beyond this angle of attack or sideslip is outside the linear aerodynamic model

TERMINAL = TERMINAL_LIMITS


@dataclass(frozen=True)
class Config:
    presets: tuple[str, ...] = ("faithful", "calibrated")
    maneuvers: tuple[str, ...] = ("maneuver_1", "maneuver_2")
    controls: tuple[str, ...] = ("aero", "thrust")
    running_weight: float = 1e-3  # Q = running_weight x Bryson(StateLimits()) for Eq. 20: moving is cheap, arriving counts
    tracking_tolerance_deg: float = 0.5  # tracking index: Q = running Q + diag(1/tol^2) on theta_1 and phi_1, applied to x - z_r
    hold_time: float = 1000.0  # s of LQR hold after t_f
    dt_output: float = 5.0
    grid_step: float = 5.0  # s, the Riccati grid


QUICK = Config(presets=("faithful",), maneuvers=("maneuver_1",), controls=("aero",), hold_time=100.0, dt_output=20.0, grid_step=20.0)


def smoothstep(tau):
    tau = np.clip(tau, 0.0, 1.0)
    return tau * tau * (3.0 - 2.0 * tau)


def trajectory_cost(t, dx, du, Q, R, S_f, z_f, z_r=None):
    """The index of Eq. 16 evaluated on a (nonlinear) trajectory: trapezoid rule on the output grid."""
    e = dx if z_r is None else dx - np.array([z_r(tk) for tk in t])
    run = np.einsum("ti,ij,tj->t", e, Q, e) + np.einsum("ti,ij,tj->t", du, R, du)
    miss = dx[-1] - z_f
    return float(0.5 * miss @ S_f @ miss + 0.5 * np.trapezoid(run, t))


def run_case(preset, maneuver, control, index, cfg):
    params = PRESETS[preset]()
    model = build_model(params, 1, control)
    eq = find_equilibrium(model)
    lin = linearize(model, eq)
    dtheta, t_f = MANEUVERS[maneuver]
    z_f = np.zeros(model.nx)
    z_f[model.idx_theta(1)] = z_f[model.idx_phi(1)] = np.radians(dtheta)
    Qb, R = bryson(max_state_vector(model, eq.x), max_control_vector(model))
    S_f = np.diag(1.0 / max_state_vector(model, eq.x, TERMINAL) ** 2)
    t0 = time.perf_counter()
    if index == "terminal":
        Q, z_r = cfg.running_weight * Qb, None
        lq = finite_horizon_lq(lin.A, lin.B, Q, R, S_f=S_f, z_f=z_f, t_f=t_f, grid_step=cfg.grid_step)
    else:
        # smoothstep reference z_r = z_f (3 tau^2 - 2 tau^3), tracked exactly through its polynomial generator
        Q = cfg.running_weight * Qb
        for i in (model.idx_theta(1), model.idx_phi(1)):
            Q[i, i] += 1.0 / np.radians(cfg.tracking_tolerance_deg) ** 2
        z_r = lambda t: z_f * smoothstep(t / t_f)  # noqa: E731
        lq = polynomial_tracking_lq(lin.A, lin.B, Q, R, S_f=S_f, z_f=z_f, t_f=t_f, grid_step=cfg.grid_step,
                                    z_r_coeffs=np.stack([0 * z_f, 0 * z_f, 3 * z_f, -2 * z_f]))
    t_design = time.perf_counter() - t0
    # hold: trim at the target with the controls free (continuation from the initial equilibrium), then an LQR about it
    held = {"theta_1": eq.x[model.idx_theta(1)] + np.radians(dtheta), "phi_1": eq.x[model.idx_phi(1)] + np.radians(dtheta)}
    trim = find_equilibrium(model, held=held, controls="free", x0=eq.x)
    limit = DEFAULT_CONTROL_LIMITS[control]
    trim_out = model.evaluate_outputs(trim.x, trim.u)
    credible = bool(trim.success and abs(trim_out["alpha"]) <= np.radians(MAX_TRIM_ANGLE_DEG)
                    and abs(trim_out["beta"]) <= np.radians(MAX_TRIM_ANGLE_DEG))
    hold = None
    if credible:
        lin_t = linearize(model, trim)
        d = StateLimits()
        Qh, Rh = bryson(max_state_vector(model, trim.x, replace(d, tether_angle=d.tether_angle / 4, tether_rate=d.tether_rate / 4,
                                                                  stretch=d.stretch / 4, stretch_rate=d.stretch_rate / 4)),
                        max_control_vector(model))
        hold = StateFeedback(lqr(lin_t.A, lin_t.B, Qh, Rh).K, trim.x, trim.u)
    # phase 1: the terminal (or tracking) law on [0, t_f]; phase 2: the hold law (the model is time-invariant here)
    if model.time_varying:
        raise ValueError("the maneuver study assumes a time-invariant model (equatorial orbit, still air)")
    law = TimeVaryingFeedback(lq.t, lq.K_grid, lq.k_grid, eq.x, eq.u)
    traj = simulate(model, eq.x, t_f, law, t_eval=np.unique(np.concatenate([np.arange(0.0, t_f, cfg.dt_output), [t_f]])))
    if traj.success and hold is not None and cfg.hold_time > 0:
        ph2 = simulate(model, traj.x[-1], cfg.hold_time, hold, dt_output=cfg.dt_output)
        if ph2.success:
            traj = _concatenate(traj, ph2, t_f)
    rec = {"preset": preset, "maneuver": maneuver, "control": control, "index": index,
           "angle_change_deg": dtheta, "t_f_s": t_f,
           "weights": {"S_f_diag": np.diag(S_f), "Q_diag": np.diag(Q), "R_diag": np.diag(R),
                       "how": ("Bryson's rule: R from tether_ocp.weights.DEFAULT_CONTROL_LIMITS; Q = "
                               + (f"{cfg.running_weight:g} x Bryson(StateLimits()) on x (Eq. 20)" if index == "terminal"
                                  else f"({cfg.running_weight:g} x Bryson(StateLimits()) + 1/({cfg.tracking_tolerance_deg:g} deg)^2 on theta_1, phi_1) "
                                       "on x - z_r, z_r a smoothstep from 0 to z_f")
                               + "; S_f = Bryson of the terminal tolerances TERMINAL")},
           "design": {"method": lq.method, "success": lq.success, "message": lq.message, "solve_time_s": t_design,
                      "predicted_cost_linear": float(lq.cost(np.zeros(model.nx)))},
           "trim": {"success": trim.success, "message": trim.message, "u": dict(zip(model.input_names, trim.u)),
                    "within_default_limits": bool(np.all(np.abs(trim.u) <= limit)),
                    "limits": dict(zip(model.input_names, limit)),
                    "alpha_deg": float(np.degrees(trim_out["alpha"])), "beta_deg": float(np.degrees(trim_out["beta"])),
                    "attitude_change_deg": dict(zip(("Phi", "Theta", "Psi"), np.degrees(trim.x[model.idx_euler] - eq.x[model.idx_euler]))),
                    "credible": credible,
                    "hold": ("LQR about the trim after t_f" if hold is not None else
                             f"none: no credible trim (needs |alpha|, |beta| <= {MAX_TRIM_ANGLE_DEG:g} deg)")},
           "simulation_success": traj.success, "simulation_message": traj.message}
    if not traj.success:
        return rec, None, eq, model
    i_f = int(np.argmin(np.abs(traj.t - t_f)))
    dx = traj.x - eq.x
    du = traj.u_applied - eq.u
    during = traj.t <= t_f
    x_rel = traj.outputs["positions"][:, 0, 0] - traj.outputs["positions"][0, 0, 0]
    i_max = int(np.argmax(x_rel[during]))
    rec.update({
        "miss_at_t_f_deg": {"theta_1": float(np.degrees(dx[i_f, model.idx_theta(1)]) - dtheta),
                            "phi_1": float(np.degrees(dx[i_f, model.idx_phi(1)]) - dtheta)},
        "miss_end_of_hold_deg": {"theta_1": float(np.degrees(dx[-1, model.idx_theta(1)]) - dtheta),
                                 "phi_1": float(np.degrees(dx[-1, model.idx_phi(1)]) - dtheta)},
        "peak_control": dict(zip(model.input_names, np.max(np.abs(traj.u_applied[during]), axis=0))),
        "peak_attitude_deg": dict(zip(("Phi", "Theta", "Psi"), np.degrees(np.max(np.abs(dx[during][:, model.idx_euler]), axis=0)))),
        "cost_nonlinear": trajectory_cost(traj.t[during], dx[during], du[during], Q, R, S_f, z_f, z_r),
        "forward_then_rearward": {"reproduced": bool(x_rel[during][i_max] > 0 and x_rel[i_f] < 0 and i_max > 0),
                                  "max_forward_m": float(x_rel[during][i_max]), "at_s": float(traj.t[i_max]),
                                  "final_x_change_m": float(x_rel[i_f])},
    })
    return rec, traj, eq, model


def _concatenate(a, b, t_shift):
    """Two trajectories back to back (b's time shifted by `t_shift`, its first sample dropped)."""
    outputs = {k: np.concatenate([a.outputs[k], b.outputs[k][1:]]) for k in a.outputs}
    return replace(a, t=np.concatenate([a.t, b.t[1:] + t_shift]), x=np.vstack([a.x, b.x[1:]]),
                   u_applied=np.vstack([a.u_applied, b.u_applied[1:]]), u_commanded=np.vstack([a.u_commanded, b.u_commanded[1:]]),
                   outputs=outputs, message=f"{a.message}; then {b.message}")


def run(cfg: Config = Config(), progress: Progress | None = None):
    started = time.perf_counter()
    cases = [(p, mv, c, ix) for p in cfg.presets for mv in cfg.maneuvers for c in cfg.controls for ix in ("terminal", "tracking")]
    prog = progress or Progress(NAME, len(cases))
    runs, trajs = [], {}
    for p, mv, c, ix in cases:
        prog.step(f"{p}, {mv}, {c} control, {ix} index")
        rec, tr, eq, model = run_case(p, mv, c, ix, cfg)
        runs.append(rec)
        if tr is not None:
            trajs[(p, mv, c, ix)] = (tr, eq, model)
    comparison = []
    for p, mv, c in {(r["preset"], r["maneuver"], r["control"]) for r in runs}:
        pair = {r["index"]: r for r in runs if (r["preset"], r["maneuver"], r["control"]) == (p, mv, c)}
        if len(pair) == 2 and not all("cost_nonlinear" in r for r in pair.values()):
            comparison.append({"preset": p, "maneuver": mv, "control": c, "failed": {ix: r["simulation_message"] for ix, r in pair.items()
                                                                                      if "cost_nonlinear" not in r}})
        elif len(pair) == 2:
            comparison.append({"preset": p, "maneuver": mv, "control": c, **{
                f"{ix}_{k}": v for ix, r in pair.items() for k, v in (
                    ("miss_deg", max(abs(r["miss_at_t_f_deg"]["theta_1"]), abs(r["miss_at_t_f_deg"]["phi_1"]))),
                    ("peak_control", max(r["peak_control"].values())), ("cost", r["cost_nonlinear"]),
                    ("peak_attitude_deg", max(r["peak_attitude_deg"].values())))}})
    comparison.sort(key=lambda d: (d["preset"], d["maneuver"], d["control"]))
    summary = {"config": asdict(cfg), "maneuvers": {k: {"angle_change_deg": a, "t_f_s": tf} for k, (a, tf) in MANEUVERS.items()},
               "terminal_tolerances": asdict(TERMINAL), "runs": runs, "terminal_vs_tracking": comparison,
               "provenance": provenance(started)}
    return summary, trajs


def table_markdown(s) -> str:
    L = ["# Maneuvers: terminal-only index (Eq. 20) vs tracking index", "",
         "Miss = max(|theta_1 miss|, |phi_1 miss|) at t_f on the nonlinear model; peak control in rad (aero) or N / N m (thrust); "
         "cost = the index each law minimizes, evaluated on the nonlinear trajectory.", "",
         "| preset | maneuver | control | miss terminal (deg) | miss tracking (deg) | peak u terminal | peak u tracking | "
         "peak attitude terminal (deg) | peak attitude tracking (deg) | cost terminal | cost tracking |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in s["terminal_vs_tracking"]:
        if "failed" in c:
            L.append(f"| {c['preset']} | {c['maneuver']} | {c['control']} | " + "; ".join(f"{ix}: {m}" for ix, m in c["failed"].items())
                     + " (nonlinear run left the model's range) | | | | | | | |")
            continue
        L.append(f"| {c['preset']} | {c['maneuver']} | {c['control']} | {c['terminal_miss_deg']:.4f} | {c['tracking_miss_deg']:.4f} | "
                 f"{c['terminal_peak_control']:.3g} | {c['tracking_peak_control']:.3g} | {c['terminal_peak_attitude_deg']:.1f} | "
                 f"{c['tracking_peak_attitude_deg']:.1f} | {c['terminal_cost']:.4g} | {c['tracking_cost']:.4g} |")
    L += ["", "The two costs are different indices (the tracking one also weights the distance to the reference along the way), "
          "so compare the misses, peak controls and attitude excursions across columns, and each cost only with its own design's "
          "linear prediction in summary.json.", ""]
    return "\n".join(L)


def figures(s, trajs, cfg):
    deg = np.degrees
    panels_spec = [("theta_1", deg, "theta_1 - theta_e (deg)", "in-plane (cf. Fig. 12)"), ("phi_1", deg, "phi_1 (deg)", "out-of-plane (Fig. 13)"),
                   ("eps_1", lambda v: v / 1e3, "eps_1 - eps_e (km)", "tether longitudinal (Fig. 14)"),
                   ("Theta", deg, "Theta - Theta_e (deg)", "pitch (Fig. 15)"), ("Psi", deg, "Psi (deg)", "yaw (Fig. 16)"),
                   ("Phi", deg, "Phi (deg)", "roll (Fig. 17)")]
    for mv in cfg.maneuvers:
        panels = []
        for state, fn, ylabel, title in panels_spec:
            curves = []
            for (p, m_, c, ix), (tr, eq, model) in trajs.items():
                if m_ == mv and ix == "terminal":
                    i = model.state_names.index(state)
                    curves.append(Curve(tr.t, fn(tr.x[:, i] - eq.x[i]), f"{p}, {'aerodynamic' if c == 'aero' else 'reaction'}",
                                        "-" if c == "aero" else "--"))
            if curves:
                panels.append(Panel(curves, ylabel, title))
        if not panels:
            continue
        a, tf = MANEUVERS[mv]
        yield f"{mv}.png", time_histories(panels, f"{mv.replace('_', ' ').title()}: +{a:g} deg in-plane and out-of-plane in {tf:g} s "
                                          f"(terminal LQ, nonlinear model; LQR hold about the trim after t_f)", xlabel="time (s)", ncols=2, width=12)
        panels = []
        for (p, m_, c, ix), (tr, eq, model) in trajs.items():
            if m_ == mv and ix == "terminal":
                conv = deg if c == "aero" else (lambda v: v)
                panels.append(Panel([Curve(tr.t, conv(tr.u_applied[:, k]), n) for k, n in enumerate(tr.input_names)],
                                    "deflection (deg)" if c == "aero" else "thrust (N), torque (N m)", f"{p}: {'aerodynamic' if c == 'aero' else 'reaction'}"))
        if not panels:
            continue
        yield f"{mv}_controls.png", time_histories(panels, f"Control activity during {mv.replace('_', ' ')} (cf. Fig. 18)", xlabel="time (s)",
                                                   ncols=2, width=12)
    # terminal vs tracking: histories of the last maneuver, first preset, and the summary chart
    mv, p = cfg.maneuvers[-1], cfg.presets[0]
    panels = []
    for state in ("theta_1", "phi_1"):
        curves = []
        for c in cfg.controls:
            for ix, style in (("terminal", "-"), ("tracking", "--")):
                if (p, mv, c, ix) in trajs:
                    tr, eq, model = trajs[(p, mv, c, ix)]
                    i = model.state_names.index(state)
                    curves.append(Curve(tr.t, deg(tr.x[:, i] - eq.x[i]), f"{c}, {ix} index", style))
        if curves:
            panels.append(Panel(curves, f"{state} change (deg)", state))
    if panels:
        yield "terminal_vs_tracking.png", time_histories(panels, f"Terminal-only (Eq. 20) vs tracking index, {mv.replace('_', ' ')}, {p} preset",
                                                     xlabel="time (s)", ncols=2, width=12)
    comp = [c for c in s["terminal_vs_tracking"] if "failed" not in c]
    if comp:
        cats = [f"{c['preset'][:4]} {c['maneuver'][-1]} {c['control']}" for c in comp]
        yield "terminal_vs_tracking_miss.png", bar_chart(cats, {"terminal (Eq. 20)": [c["terminal_miss_deg"] for c in comp],
                                                                "tracking": [c["tracking_miss_deg"] for c in comp]},
                                                         "miss at t_f (deg)", "Final miss: terminal-only vs tracking index", log=True)


def main(cfg: Config = Config()) -> None:
    prog = Progress(NAME)
    summary, trajs = run(cfg, prog)
    write_results(NAME, summary, figures(summary, trajs, cfg), {"table.md": table_markdown(summary)}, prog)


if __name__ == "__main__":
    main(QUICK if "--quick" in sys.argv else Config())
