"""Station keeping by LQR, aerodynamic vs reaction control, on the nonlinear model (paper Figs. 6-11).

Question: do infinite-horizon LQR laws (Eqs. 17-19), designed on the linear model of an equatorial
circular orbit in still air, damp the tether and vehicle motion within two orbits when run on the
nonlinear model with two perturbations the design never saw (an atmosphere rotating with the Earth
and a 23.5 deg orbit inclination)? Is aerodynamic control as effective as reaction control, as the
paper concludes, and at what cost? Both controllers, for the faithful Table 1 preset and the
calibrated preset, from the paper's initial-rate perturbation; the paper gives no Q and R, so a
sweep of Bryson limits shows the trade-off instead of one pair. Writes ``results/station_keeping/``.
"""

from __future__ import annotations

import sys
import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from tether_ocp import ActuatorLimits, StateFeedback, build_model, find_equilibrium, linearize, paper_1994, paper_1994_calibrated, simulate
from tether_ocp.lqr import bryson, lqr
from tether_ocp.metrics import libration_decay, time_constants, trajectory_metrics
from tether_ocp.paper_data import paper_perturbed_state
from tether_ocp.perturbations import PAPER_STATION_KEEPING
from tether_ocp.plotting import Axes, Curve, Panel, time_histories, xy_figure
from tether_ocp.studies import Progress, provenance, write_results
from tether_ocp.weights import DEFAULT_CONTROL_LIMITS, StateLimits, max_control_vector, max_state_vector

NAME = "station_keeping"
PRESETS = {"faithful": paper_1994, "calibrated": paper_1994_calibrated}
DAMPED_RATIO = 0.1  # "damped within two orbits": the transient's last-quarter peak-to-peak <= 10 % of its first orbit's
MAX_ATTITUDE_DEG = 45.0  # ... with the vehicle's attitude excursion below this (beyond it the linear-in-alpha aerodynamics are not credible)


@dataclass(frozen=True)
class Config:
    orbits: float = 2.0
    dt_output: float = 5.0
    presets: tuple[str, ...] = ("faithful", "calibrated")
    control_scale: float = 1.0  # Bryson control bounds = DEFAULT_CONTROL_LIMITS x this
    tether_weight: float = 4.0  # Bryson tether bounds (angle, rates, stretch) = StateLimits() / this
    sweep_weights: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0)
    saturation_deg: float = 20.0  # the extra "real actuator" run for aerodynamic control


QUICK = Config(orbits=0.1, dt_output=20.0, presets=("faithful",), sweep_weights=(4.0,))


def state_limits(tether_weight: float) -> StateLimits:
    """Bryson limits with the tether's (angles, their rates, stretch and its rate) divided by `tether_weight`."""
    d = StateLimits()
    return replace(d, tether_angle=d.tether_angle / tether_weight, tether_rate=d.tether_rate / tether_weight,
                   stretch=d.stretch / tether_weight, stretch_rate=d.stretch_rate / tether_weight)


def design(model, eq, tether_weight, scale):
    lin = linearize(model, eq)
    xmax = max_state_vector(model, eq.x, state_limits(tether_weight))
    umax = max_control_vector(model, scale)
    Q, R = bryson(xmax, umax)
    res = lqr(lin.A, lin.B, Q, R)
    return res, Q, R, xmax, umax


def verdict(traj, forced, period) -> dict:
    """Decay of the response to the initial perturbation, separated from the forced (perturbation) response.

    The transient is the run from the perturbed state minus the run from the equilibrium under the same
    controller and perturbations; its libration must shrink to <= DAMPED_RATIO of its first-orbit size.
    """
    transient = replace(traj, x=traj.x - forced.x)
    decay = libration_decay(transient, period)
    worst = max(decay["theta_1_ratio"], decay["phi_1_ratio"])
    last = traj.t >= traj.t[-1] - 0.25 * (traj.t[-1] - traj.t[0])
    euler = np.stack([traj.state(n) for n in ("Phi", "Theta", "Psi")], axis=1)
    att = float(np.degrees(np.max(np.abs(euler - forced.x[0, [traj.state_names.index(n) for n in ("Phi", "Theta", "Psi")]]))))
    return {"damped_within_two_orbits": bool(worst <= DAMPED_RATIO and att <= MAX_ATTITUDE_DEG), "worst_ratio_last_quarter_to_first_orbit": worst,
            "peak_attitude_excursion_deg": att, "attitude_bounded": bool(att <= MAX_ATTITUDE_DEG),
            "transient_decay": decay,
            "forced_response_p2p_last_quarter_deg": {n: float(np.ptp(np.degrees(forced.state(n)[last]))) for n in ("theta_1", "phi_1")},
            "criterion": (f"transient (perturbed run minus unperturbed-start run) peak-to-peak theta_1 and phi_1 in the last quarter "
                          f"<= {DAMPED_RATIO:.0%} of the first orbit's, and attitude excursion <= {MAX_ATTITUDE_DEG:g} deg")}


def run_case(preset, control, cfg, tether_weight, limits=None, with_traj=False):
    params = PRESETS[preset]()
    model = build_model(params, 1, control)
    eq = find_equilibrium(model)
    truth = build_model(PAPER_STATION_KEEPING.apply(params), 1, control)
    res, Q, R, xmax, umax = design(model, eq, tether_weight, cfg.control_scale)
    x0 = paper_perturbed_state(model, eq.x)
    period = params.orbit.period
    T = cfg.orbits * period
    law = StateFeedback(res.K, eq.x, eq.u, limits=limits)
    traj = simulate(truth, x0, T, law, dt_output=cfg.dt_output)
    forced = simulate(truth, eq.x, T, law, dt_output=cfg.dt_output)
    rec = {"preset": preset, "control": control, "perturbations": PAPER_STATION_KEEPING.as_dict(),
           "weights": {"rule": "Bryson: Q = diag(1/max_state^2), R = diag(1/max_control^2); tether bounds = StateLimits() / tether_weight",
                       "max_state": dict(zip(model.state_names, xmax)), "max_control": dict(zip(model.input_names, umax)),
                       "tether_weight": tether_weight, "control_scale": cfg.control_scale,
                       "Q_diag": np.diag(Q), "R_diag": np.diag(R)},
           "actuator_limits": None if limits is None else dict(zip(model.input_names, limits.u_max)),
           "riccati_residual": res.riccati_residual,
           "closed_loop_eigenvalues": [{"re": z.real, "im": z.imag} for z in sorted(res.E, key=lambda z: z.real) if z.imag >= 0],
           "time_constants": time_constants(res.E), "simulation_success": traj.success and forced.success,
           "simulation_message": traj.message if traj.success else f"{traj.message}: the nonlinear closed loop left the model's range "
                                  f"(last state reached: t = {traj.t[-1]:.0f} s, |Theta| = {np.degrees(abs(traj.x[-1, model.idx_euler.start + 1])):.0f} deg)"}
    if traj.success and forced.success:
        met = trajectory_metrics(traj, eq.x, eq.u, period)
        rec["metrics"] = met
        rec["verdict"] = verdict(traj, forced, period)
        rec["peak_attitude_deg"] = float(np.degrees(max(met["peak_deviation"][s] for s in ("Phi", "Theta", "Psi"))))
    return (rec, traj, eq, model) if with_traj else rec


def uncontrolled(preset, cfg):
    params = PRESETS[preset]()
    model = build_model(params, 1, "aero")
    eq = find_equilibrium(model)
    truth = build_model(PAPER_STATION_KEEPING.apply(params), 1, "aero")
    T = cfg.orbits * params.orbit.period
    traj = simulate(truth, paper_perturbed_state(model, eq.x), T, dt_output=cfg.dt_output)
    forced = simulate(truth, eq.x, T, dt_output=cfg.dt_output)
    met = trajectory_metrics(traj, eq.x, eq.u, params.orbit.period)
    return {"preset": preset, "control": "none", "metrics": met, "verdict": verdict(traj, forced, params.orbit.period)}, traj, eq


def run(cfg: Config = Config(), progress: Progress | None = None):
    started = time.perf_counter()
    n_cases = len(cfg.presets) * (3 + 1 + 3 * len(cfg.sweep_weights))
    prog = progress or Progress(NAME, n_cases)
    runs, trajs, sweep = [], {}, []
    for preset in cfg.presets:
        prog.step(f"{preset}: uncontrolled, perturbed")
        rec, tr, eq = uncontrolled(preset, cfg)
        runs.append(rec)
        trajs[(preset, "none")] = (tr, eq)
        for control in ("aero", "thrust"):
            prog.step(f"{preset}: LQR {control}, ideal actuators")
            rec, tr, eq, _ = run_case(preset, control, cfg, cfg.tether_weight, with_traj=True)
            runs.append(rec)
            trajs[(preset, control)] = (tr, eq)
        prog.step(f"{preset}: LQR aero with +-{cfg.saturation_deg:g} deg saturation")
        sat = ActuatorLimits.symmetric(np.radians([cfg.saturation_deg] * 3))
        rec = run_case(preset, "aero", cfg, cfg.tether_weight, limits=sat)
        rec["variant"] = f"saturated at {cfg.saturation_deg:g} deg"
        runs.append(rec)
        for control, lim in (("aero", None), ("aero", sat), ("thrust", None)):
            for w in cfg.sweep_weights:
                prog.step(f"{preset}: weight sweep, {control}{' saturated' if lim else ''}, tether weight x{w:g}")
                rec = run_case(preset, control, replace(cfg, dt_output=max(cfg.dt_output, 10.0)), w, limits=lim)
                sweep.append({"preset": preset, "control": control, "saturation_deg": cfg.saturation_deg if lim else None, "tether_weight": w,
                              "max_control": rec["weights"]["max_control"],
                              "slowest_time_constant_s": rec["time_constants"]["slowest_s"],
                              "peak_control": rec.get("metrics", {}).get("peak_control"),
                              "peak_control_commanded": rec.get("metrics", {}).get("peak_control_commanded"),
                              "peak_attitude_deg": rec.get("peak_attitude_deg"),
                              "damped": rec.get("verdict", {}).get("damped_within_two_orbits"),
                              "worst_ratio": rec.get("verdict", {}).get("worst_ratio_last_quarter_to_first_orbit"),
                              "control_effort": rec.get("metrics", {}).get("control_effort"),
                              "simulation_success": rec["simulation_success"], "simulation_message": rec["simulation_message"]})
    summary = {"config": asdict(cfg), "design_conditions": "equatorial circular orbit (6578 km), still air, n = 1",
               "truth_perturbations": PAPER_STATION_KEEPING.as_dict(), "default_control_limits": DEFAULT_CONTROL_LIMITS,
               "state_limits": asdict(StateLimits()),
               "weights_choice": ("the paper gives no Q and R: Bryson's rule with the bounds of tether_ocp.weights, tether bounds divided by "
                                  f"tether_weight = {cfg.tether_weight:g} for the main runs; the sweep varies tether_weight"), "runs": runs, "weight_sweep": sweep,
               "finding": finding(runs, sweep), "provenance": provenance(started)}
    return summary, trajs


def finding(runs, sweep) -> dict:
    """Per preset: the main runs side by side, and the best each control kind achieves in the weight sweep."""
    out = {}
    for preset in sorted({r["preset"] for r in runs}):
        main = {}
        for r in runs:
            if r["preset"] != preset or r["control"] == "none" or "verdict" not in r:
                continue
            key = r["control"] + (" saturated" if r.get("variant") else "")
            main[key] = {"damped": r["verdict"]["damped_within_two_orbits"], "transient_ratio": r["verdict"]["worst_ratio_last_quarter_to_first_orbit"],
                         "slowest_time_constant_s": r["time_constants"]["slowest_s"], "peak_attitude_deg": r["peak_attitude_deg"],
                         "peak_control": r["metrics"]["peak_control"], "control_effort": r["metrics"]["control_effort"]}
        best = {}
        for ctrl, sat in (("aero", None), ("aero", "sat"), ("thrust", None)):
            pts = [s for s in sweep if s["preset"] == preset and s["control"] == ctrl and (s["saturation_deg"] is not None) == (sat is not None)]
            ok = [s for s in pts if s["worst_ratio"] is not None and s["peak_attitude_deg"] <= MAX_ATTITUDE_DEG]
            name = ctrl + (" saturated" if sat else "")
            if ok:
                b = min(ok, key=lambda s: s["worst_ratio"])
                best[name] = {"tether_weight": b["tether_weight"], "transient_ratio": b["worst_ratio"], "damped": b["damped"],
                              "slowest_time_constant_s": b["slowest_time_constant_s"], "peak_attitude_deg": b["peak_attitude_deg"],
                              "peak_control": b["peak_control"],
                              "n_failed_simulations": sum(1 for s in pts if not s["simulation_success"]),
                              "n_attitude_unbounded": sum(1 for s in pts if s["peak_attitude_deg"] is not None and s["peak_attitude_deg"] > MAX_ATTITUDE_DEG)}
        out[preset] = {"main_runs": main, "best_in_sweep_with_bounded_attitude": best}
    return out


def figures(summary, trajs, cfg):
    presets = [p for p in cfg.presets]
    deg = np.degrees

    def hist(state, fn, ylabel):
        panels = []
        for p in presets:
            curves = []
            for ctrl, style in (("none", ":"), ("aero", "-"), ("thrust", "--")):
                if (p, ctrl) in trajs:
                    tr, eq = trajs[(p, ctrl)]
                    period = PRESETS[p]().orbit.period
                    curves.append(Curve(tr.t / period, fn(tr.state(state) - eq.x[tr.state_names.index(state)]),
                                        {"none": "uncontrolled", "aero": "LQR, aerodynamic", "thrust": "LQR, reaction"}[ctrl], style))
            panels.append(Panel(curves, ylabel, f"{p} preset"))
        return panels

    per = "perturbed truth model (rotating atmosphere, i = 23.5 deg), design on still air / equatorial"
    yield "in_plane.png", time_histories(hist("theta_1", deg, "theta_1 - theta_e (deg)"), f"In-plane motion during station keeping (cf. Fig. 6); {per}", ncols=len(presets), width=6 * len(presets))
    yield "out_of_plane.png", time_histories(hist("phi_1", deg, "phi_1 - phi_e (deg)"), f"Out-of-plane motion during station keeping (cf. Fig. 7)", ncols=len(presets), width=6 * len(presets))
    yield "pitch.png", time_histories(hist("Theta", deg, "Theta - Theta_e (deg)"), "Pitch during station keeping (cf. Fig. 9)", ncols=len(presets), width=6 * len(presets))
    yield "yaw.png", time_histories(hist("Psi", deg, "Psi - Psi_e (deg)"), "Yaw during station keeping (cf. Fig. 10)", ncols=len(presets), width=6 * len(presets))
    yield "tether_longitudinal.png", time_histories(hist("eps_1", lambda v: v / 1e3, "eps_1 - eps_e (km)"), "Tether longitudinal motion during station keeping (cf. Fig. 11)", ncols=len(presets), width=6 * len(presets))
    panels = []
    for p in presets:
        for ctrl, unit, conv in (("aero", "deg", deg), ("thrust", "N, N m", lambda v: v)):
            if (p, ctrl) not in trajs:
                continue
            tr, _ = trajs[(p, ctrl)]
            period = PRESETS[p]().orbit.period
            curves = [Curve(tr.t / period, conv(tr.u_applied[:, k]), name) for k, name in enumerate(tr.input_names)]
            panels.append(Panel(curves, f"control ({unit})", f"{p}: {'aerodynamic' if ctrl == 'aero' else 'reaction'} control"))
    yield "control_activity.png", time_histories(panels, "Control activity during station keeping (cf. Fig. 8)", ncols=2, width=12)
    sw = summary["weight_sweep"]
    axes = []
    for ctrl, label, conv in (("aero", "peak commanded deflection (deg)", np.degrees), ("thrust", "peak thrust force (N)", lambda v: v)):
        curves_tau, curves_att = [], []
        for p, sat in [(p, sat) for p in presets for sat in ((None, cfg.saturation_deg) if ctrl == "aero" else (None,))]:
            pts = [s for s in sw if s["preset"] == p and s["control"] == ctrl and s["peak_control"] and s["saturation_deg"] == sat]
            if not pts:
                continue
            tag = f"{p}, saturated at {sat:g} deg" if sat else (f"{p}, ideal actuators" if ctrl == "aero" else p)
            keys = ("delta_e", "delta_r", "delta_a") if ctrl == "aero" else ("Tx", "Ty", "Tz")
            x = np.array([conv(max(s["peak_control_commanded"][k] for k in keys)) for s in pts])
            curves_tau.append(Curve(x, np.array([s["slowest_time_constant_s"] / PRESETS[p]().orbit.period for s in pts]), tag, "o-"))
            curves_att.append(Curve(x, np.array([s["peak_attitude_deg"] for s in pts]), tag, "s--"))
        name = "aerodynamic" if ctrl == "aero" else "reaction"
        axes.append(Axes(curves_tau, label, "slowest closed-loop time constant (orbits)", f"{name}: speed vs effort", logx=True, logy=True))
        axes.append(Axes(curves_att, label, "peak attitude excursion (deg)", f"{name}: attitude cost", logx=True, logy=True))
    yield "weight_tradeoff.png", xy_figure(axes, "LQR weight trade-off: Bryson tether bounds divided by 0.25 ... 64 (points), nonlinear perturbed two-orbit runs", width=18, height=4.6)


def main(cfg: Config = Config()) -> None:
    prog = Progress(NAME)
    summary, trajs = run(cfg, prog)
    write_results(NAME, summary, figures(summary, trajs, cfg), progress=prog)


if __name__ == "__main__":
    main(QUICK if "--quick" in sys.argv else Config())
