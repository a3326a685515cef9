"""Station keeping by LQR, aerodynamic vs reaction control, on the nonlinear model (paper Figs. 6-11).

Question: do infinite-horizon LQR laws (Eqs. 17-19), designed on the linear model, damp the tether
and vehicle motion within two orbits when run on a nonlinear model with two perturbations the
design never saw? Is aerodynamic control as effective as reaction control, as the paper concludes,
and at what cost?

Setup: n = 1 with the paper's massless, drag-free tether (``tether_mass="none"``); design on an
equatorial circular orbit in still air, truth with an atmosphere rotating with the Earth and a 23.5
deg orbit inclination; both controllers, for the faithful Table 1 preset and the calibrated preset,
from the paper's initial-rate perturbation; one aerodynamic run with saturating surfaces. The paper
gives no Q and R, so a sweep of Bryson limits shows the trade-off instead of one pair.

Reproduces: Figs. 6-11 (tether angles, control activity, pitch, yaw, stretch). Writes
``results/station_keeping/``. Every closed loop (main runs and sweep points) is one case of the case
runner (``tether_ocp.sweep``); the main runs' records carry the histories the figures plot (on the
output grid, under ``"figure"``), which ``run`` moves out of the summary.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from tether_ocp import ActuatorLimits, StateFeedback, build_model, find_equilibrium, linearize, paper_1994, paper_1994_calibrated, simulate
from tether_ocp.lqr import bryson, lqr
from tether_ocp.metrics import libration_decay, time_constants, trajectory_metrics
from tether_ocp.paper_data import paper_perturbed_state
from tether_ocp.perturbations import PAPER_STATION_KEEPING
from tether_ocp.plotting import Axes, Curve, Panel, symbol, time_histories, xy_figure
from tether_ocp.studies import Summary, SweepOptions, main
from tether_ocp.sweep import failed_cases, run_cases
from tether_ocp.weights import DEFAULT_CONTROL_LIMITS, StateLimits, max_control_vector, max_state_vector, tether_weighted

NAME = "station_keeping"
VERSION = 1  # of station_case's records: bump it when they change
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


@dataclass(frozen=True)
class Case:
    """One closed loop on the perturbed truth model (control "none": the uncontrolled response)."""

    preset: str
    control: str
    tether_weight: float
    saturation_deg: float | None  # None: ideal actuators
    orbits: float
    dt_output: float
    control_scale: float
    figure: bool = False  # the record carries the histories the figures plot


def study_cases(cfg: Config) -> list[tuple[str, Case]]:
    """(role, case) of every run: per preset the uncontrolled, ideal aero and thrust, saturated aero runs, then the sweep."""
    out = []
    for p in cfg.presets:
        main_run = dict(preset=p, tether_weight=cfg.tether_weight, orbits=cfg.orbits, dt_output=cfg.dt_output, control_scale=cfg.control_scale)
        out += [("main", Case(control="none", saturation_deg=None, figure=True, **main_run)),
                ("main", Case(control="aero", saturation_deg=None, figure=True, **main_run)),
                ("main", Case(control="thrust", saturation_deg=None, figure=True, **main_run)),
                ("saturated", Case(control="aero", saturation_deg=cfg.saturation_deg, **main_run))]
        for control, sat in (("aero", None), ("aero", cfg.saturation_deg), ("thrust", None)):
            out += [("sweep", Case(p, control, w, sat, cfg.orbits, max(cfg.dt_output, 10.0), cfg.control_scale)) for w in cfg.sweep_weights]
    return out


def describe(case: Case) -> str:
    if case.control == "none":
        return f"{case.preset}: uncontrolled, perturbed"
    sat = f" with +-{case.saturation_deg:g} deg saturation" if case.saturation_deg is not None else ", ideal actuators"
    return f"{case.preset}: LQR {case.control}{sat}, tether weight x{case.tether_weight:g}{'' if case.figure else f', dt {case.dt_output:g} s'}"


def run(cfg: Config = Config(), options: SweepOptions = SweepOptions()) -> Summary:
    started = time.perf_counter()
    # --- every closed loop: uncontrolled, the two LQR laws with ideal actuators, aero with saturation, the weight sweep
    roles = study_cases(cfg)
    sweep = run_cases(NAME, VERSION, station_case, [c for _, c in roles], options, label=describe)
    runs, trajs, points = [], {}, []
    for (role, case), rec in zip(roles, sweep.records):
        if rec.get("completed") is False:
            continue
        rec = dict(rec)
        fig = rec.pop("figure", None)
        if role == "sweep":  # speed against effort and attitude
            points.append(sweep_point(rec, case.preset, case.control, case.saturation_deg, case.tether_weight))
            continue
        if role == "saturated":
            rec["variant"] = f"saturated at {cfg.saturation_deg:g} deg"
        runs.append(rec)
        if fig is not None:
            trajs[(case.preset, case.control)] = fig
    record = {"config": asdict(cfg), "design_conditions": "equatorial circular orbit (6578 km), still air, n = 1",
              "truth_perturbations": PAPER_STATION_KEEPING.as_dict(), "default_control_limits": DEFAULT_CONTROL_LIMITS,
              "state_limits": asdict(StateLimits()),
              "weights_choice": ("the paper gives no Q and R: Bryson's rule with the bounds of tether_ocp.weights, tether bounds divided by "
                                 f"tether_weight = {cfg.tether_weight:g} for the main runs; the sweep varies tether_weight"), "runs": runs,
              "weight_sweep": points, "finding": finding(runs, points), **failed_cases(sweep), "units": UNITS}
    periods = {p: PRESETS[p]().orbit.period for p in cfg.presets}
    return Summary(NAME, record, dict(trajs=trajs, periods=periods, presets=cfg.presets, saturation_deg=cfg.saturation_deg), started=started,
                   sweep=sweep.info)


def station_case(case: Case) -> dict:
    """One case's record: the uncontrolled response or an LQR closed loop, with the figure histories if asked for."""
    if case.control == "none":
        rec, traj, eq = uncontrolled(case.preset, case)
    else:
        limits = None if case.saturation_deg is None else ActuatorLimits.symmetric(np.radians([case.saturation_deg] * 3))
        rec, traj, eq, _ = run_case(case.preset, case.control, case, case.tether_weight, limits=limits, with_traj=True)
    if case.figure:
        rec["figure"] = {"t": traj.t, "deviation": {h[1]: traj.state(h[1]) - eq.x[traj.state_names.index(h[1])] for h in HISTORIES},
                         "u_applied": dict(zip(traj.input_names, traj.u_applied.T))}
    return rec


def design(model, eq, tether_weight, scale):
    lin = linearize(model, eq)
    xmax = max_state_vector(model, eq.x, tether_weighted(tether_weight))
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
    model = build_model(params, 1, control, tether_mass="none")  # the paper's massless, drag-free tether, design and truth
    eq = find_equilibrium(model)
    truth = build_model(PAPER_STATION_KEEPING.apply(params), 1, control, tether_mass="none")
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
    model = build_model(params, 1, "aero", tether_mass="none")  # the paper's massless, drag-free tether
    eq = find_equilibrium(model)
    truth = build_model(PAPER_STATION_KEEPING.apply(params), 1, "aero", tether_mass="none")
    T = cfg.orbits * params.orbit.period
    traj = simulate(truth, paper_perturbed_state(model, eq.x), T, dt_output=cfg.dt_output)
    forced = simulate(truth, eq.x, T, dt_output=cfg.dt_output)
    met = trajectory_metrics(traj, eq.x, eq.u, params.orbit.period)
    return {"preset": preset, "control": "none", "metrics": met, "verdict": verdict(traj, forced, params.orbit.period)}, traj, eq


def sweep_point(rec: dict, preset: str, control: str, saturation_deg: float | None, tether_weight: float) -> dict:
    """One point of the weight sweep, from its run's record."""
    met, ver = rec.get("metrics", {}), rec.get("verdict", {})
    return {"preset": preset, "control": control, "saturation_deg": saturation_deg, "tether_weight": tether_weight,
            "max_control": rec["weights"]["max_control"],
            "slowest_time_constant_s": rec["time_constants"]["slowest_s"],
            "peak_control": met.get("peak_control"),
            "peak_control_commanded": met.get("peak_control_commanded"),
            "peak_attitude_deg": rec.get("peak_attitude_deg"),
            "damped": ver.get("damped_within_two_orbits"),
            "worst_ratio": ver.get("worst_ratio_last_quarter_to_first_orbit"),
            "control_effort": met.get("control_effort"),
            "simulation_success": rec["simulation_success"], "simulation_message": rec["simulation_message"]}


def finding(runs, sweep) -> dict:
    """Per preset: the main runs side by side, and the best each control kind achieves in the weight sweep."""
    out = {}
    for preset in sorted({r["preset"] for r in runs}):
        main_runs = {}
        for r in runs:
            if r["preset"] != preset or r["control"] == "none" or "verdict" not in r:
                continue
            key = r["control"] + (" saturated" if r.get("variant") else "")
            main_runs[key] = {"damped": r["verdict"]["damped_within_two_orbits"], "transient_ratio": r["verdict"]["worst_ratio_last_quarter_to_first_orbit"],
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
        out[preset] = {"main_runs": main_runs, "best_in_sweep_with_bounded_attitude": best}
    return out


#: The station-keeping histories (cf. Figs. 6, 7, 9, 10, 11): file, state, unit conversion, y label, title.
HISTORIES = (
    ("in_plane.png", "theta_1", np.degrees, r"$\theta_1 - \theta_{1,e}$ [deg]",
     "In-plane motion during station keeping (cf. Fig. 6); perturbed truth model (rotating atmosphere, i = 23.5 deg), "
     "design on still air / equatorial"),
    ("out_of_plane.png", "phi_1", np.degrees, r"$\phi_1 - \phi_{1,e}$ [deg]", "Out-of-plane motion during station keeping (cf. Fig. 7)"),
    ("pitch.png", "Theta", np.degrees, r"$\Theta - \Theta_e$ [deg]", "Pitch during station keeping (cf. Fig. 9)"),
    ("yaw.png", "Psi", np.degrees, r"$\Psi - \Psi_e$ [deg]", "Yaw during station keeping (cf. Fig. 10)"),
    ("tether_longitudinal.png", "eps_1", lambda v: v / 1e3, r"$\varepsilon_1 - \varepsilon_{1,e}$ [km]",
     "Tether longitudinal motion during station keeping (cf. Fig. 11)"),
)
LAW_NAMES = {"none": "uncontrolled", "aero": "LQR, aerodynamic", "thrust": "LQR, reaction"}
INPUT_WORDS = {"delta_e": "elevator", "delta_r": "rudder", "delta_a": "aileron", "Tx": "force x", "Ty": "force y", "Tz": "force z",
               "Tl": "torque roll", "Tm": "torque pitch", "Tn": "torque yaw"}
#: Units of the summary's values whose keys do not name them ("<key>": every key of that dict; [] every element of a list).
UNITS = {
    "state_units": {"theta_1": "rad", "phi_1": "rad", "eps_1": "m", "Phi": "rad", "Theta": "rad", "Psi": "rad", "v1_1": "m/s", "v2_1": "m/s",
                    "v3_1": "m/s", "p": "rad/s", "q": "rad/s", "r": "rad/s"},
    "input_units": {"delta_e": "rad", "delta_r": "rad", "delta_a": "rad", "Tx": "N", "Ty": "N", "Tz": "N", "Tl": "N m", "Tm": "N m", "Tn": "N m"},
    "values keyed by a state name (peak_deviation, max_state, settling_band)": "the state's unit (state_units)",
    "values keyed by an input name (peak_control, peak_control_commanded, peak_control_deviation, max_control, actuator_limits)":
        "the input's unit (input_units)",
    "default_control_limits.aero[], .thrust[]": "input_units, in the model's input order",
    "state_limits": "tether_angle, attitude rad; tether_rate, body_rate rad/s; stretch m; stretch_rate m/s",
    "control_effort": "integral of the sum of squared input deviations: rad^2 s (aero), N^2 s and (N m)^2 s summed (thrust)",
    "closed_loop_eigenvalues[]": "re 1/s, im rad/s", "time_constants.max_real_part": "1/s",
    "riccati_residual, Q_diag[], R_diag[]": "residual relative (1); Q and R in 1/(unit of the state or input)^2",
    "ratios (libration_decay.*_ratio, transient_ratio, worst_ratio*, transient_decay.*_ratio)": "1",
    "tether_weight, control_scale, config.tether_weight, config.control_scale, config.sweep_weights[]": "1 (factors)",
    "n_failed_simulations, n_attitude_unbounded": "1 (count)", "truth_perturbations.density_scale, perturbations.density_scale": "1",
    "config.orbits": "orbits", "config.dt_output": "s",
}


def figures(summary: Summary):
    d = summary.data
    for fname, state, convert, ylabel, title in HISTORIES:
        yield fname, time_histories(history_panels(d, state, convert, ylabel), title, ncols=len(d["presets"]), width=6 * len(d["presets"]))
    yield "control_activity.png", control_activity(d)
    yield "weight_tradeoff.png", weight_tradeoff(summary["weight_sweep"], d)


def history_panels(d: dict, state: str, convert, ylabel: str) -> list[Panel]:
    """One panel per preset: the deviation of `state` from the equilibrium, uncontrolled and under both laws."""
    panels = []
    for p in d["presets"]:
        curves = []
        for ctrl, style in (("none", ":"), ("aero", "-"), ("thrust", "--")):
            if (p, ctrl) in d["trajs"]:
                fig = d["trajs"][(p, ctrl)]
                curves.append(Curve(np.asarray(fig["t"]) / d["periods"][p], convert(np.asarray(fig["deviation"][state])), LAW_NAMES[ctrl], style))
        panels.append(Panel(curves, ylabel, f"{p} preset"))
    return panels


def control_activity(d: dict):
    """The applied controls of both laws, per preset (cf. Fig. 8): deflections, forces and torques on their own axes, with the Bryson bounds."""
    rows = (("aero", ("delta_e", "delta_r", "delta_a"), np.degrees, "deg", "deflection", 0, "aerodynamic control: surface deflections"),
            ("thrust", ("Tx", "Ty", "Tz"), lambda v: v, "N", "force", 0, "reaction control: forces"),
            ("thrust", ("Tl", "Tm", "Tn"), lambda v: v, "N m", "torque", 3, "reaction control: torques"))
    panels = []
    for ctrl, names, conv, unit, what, first, title in rows:  # row-major: one row per kind, one column per preset
        for p in d["presets"]:
            fig = d["trajs"].get((p, ctrl))
            if fig is None:
                continue
            t = np.asarray(fig["t"]) / d["periods"][p]
            curves = [Curve(t, conv(np.asarray(fig["u_applied"][n])), f"{symbol(n)} ({INPUT_WORDS[n]})") for n in names]
            bound = float(conv(DEFAULT_CONTROL_LIMITS[ctrl][first]))
            lines = ((bound, f"$\\pm${bound:g} {unit}: Bryson bound" + (" (saturated run's limit)" if ctrl == "aero" else "")), (-bound, ""))
            ylim = (-1.4 * bound, 1.4 * bound) if ctrl == "aero" else None  # the first-second spike would flatten the rest
            panels.append(Panel(curves, f"{what} [{unit}]", f"{p} preset, {title}", lines=lines, ylim=ylim))
    return time_histories(panels, "Control activity during station keeping (cf. Fig. 8), ideal actuators", ncols=len(d["presets"]),
                          width=7 * len(d["presets"]))


SWEEP_VARIANTS = (("aero", False, "aerodynamic, ideal", "C0"), ("aero", True, "aerodynamic, saturated", "C1"), ("thrust", False, "reaction", "C3"))


def weight_tradeoff(sw: list[dict], d: dict):
    """Over the weight sweep (x: the tether weight): speed, damping, attitude and control demand; failed runs marked."""
    specs = {"tau": [], "ratio": [], "att": [], "u": []}
    failed_y = {"ratio": 0.97, "att": 330.0, "u": 180.0}
    for p, (mk, ls) in zip(d["presets"], (("o", "-"), ("s", "--"))):
        for ctrl, sat, tag, color in SWEEP_VARIANTS:
            pts = [s for s in sw if s["preset"] == p and s["control"] == ctrl and (s["saturation_deg"] is not None) == sat]
            if not pts:
                continue
            w = np.array([s["tether_weight"] for s in pts])
            label = f"{p}, {tag}"
            if not sat:  # the design alone sets the time constant: saturation does not change it
                specs["tau"].append(Curve(w, np.array([s["slowest_time_constant_s"] / d["periods"][p] for s in pts]), label, mk + ls, color))
            ratio = [s["worst_ratio"] if s["worst_ratio"] is not None else np.nan for s in pts]
            att = [s["peak_attitude_deg"] if s["peak_attitude_deg"] is not None else np.nan for s in pts]
            dem = [max(s["peak_control_commanded"][k] / s["max_control"][k] for k in s["max_control"]) if s["peak_control_commanded"] else np.nan
                   for s in pts]
            for key, vals in (("ratio", ratio), ("att", att), ("u", dem)):
                specs[key].append(Curve(w, np.array(vals, dtype=float), label, mk + ls, color))
                bad = np.array([not s["simulation_success"] for s in pts])
                if bad.any():
                    specs[key].append(Curve(w[bad], np.full(bad.sum(), failed_y[key]), "simulation failed (drawn at the top, in its color)",
                                            "x", color))
    weights = sorted({s["tether_weight"] for s in sw})
    common = dict(logx=True, xticks=weights)
    xlabel = "tether weight w [–]"
    axes = [Axes(specs["tau"], xlabel, "slowest time constant [orbits]", "speed: the design's slowest closed-loop mode", logy=True, **common),
            Axes(specs["ratio"], xlabel, "transient ratio [–]", "damping: transient peak-to-peak, last quarter / first orbit",
                 lines=((DAMPED_RATIO, f"damped: ratio <= {DAMPED_RATIO:.0%}"),), ylim=(0.0, 1.0), **common),
            Axes(specs["att"], xlabel, "peak attitude excursion [deg]", "attitude cost (above 360 deg: tumbling)",
                 lines=((MAX_ATTITUDE_DEG, f"attitude bound of the verdict ({MAX_ATTITUDE_DEG:g} deg)"),), logy=True, ylim=(1.0, 360.0), **common),
            Axes(specs["u"], xlabel, "peak command / Bryson bound [–]", "control demand (largest over the inputs)",
                 lines=((1.0, "the Bryson bound (aero: the saturation limit)"),), logy=True, ylim=(0.3, 200.0), **common)]
    return xy_figure(axes, "LQR weight trade-off, nonlinear perturbed two-orbit runs: Bryson tether bounds divided by w\n"
                     "faithful: circles, solid; calibrated: squares, dashed; aerodynamic ideal and saturated coincide until the "
                     "surfaces saturate", width=14, height=10, ncols=2, shared_legend=True)


if __name__ == "__main__":
    main(NAME, run, Config(), QUICK, figures=figures)
