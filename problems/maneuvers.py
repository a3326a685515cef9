"""Maneuvers with the finite-horizon terminal LQ controller (paper Eqs. 20-23, Figs. 12-18).

Question: can the linear terminal controller move the vehicle to a new position on the nonlinear
model? Is the paper's observation (the vehicle first pushed forward, then rearward) reproduced?
And how does the terminal-only index (Eq. 20) compare with a tracking index (a smooth reference
z_r from the initial to the target position)?

Setup: maneuver 1 changes the in-plane and out-of-plane angles each by 1 deg in 2000 s, maneuver 2
by 2 deg in 3000 s, with every other state kept at its (initial) equilibrium value; n = 1 with the
paper's massless, drag-free tether (``tether_mass="none"``), equatorial circular orbit, still air;
aerodynamic and reaction control; faithful and calibrated presets. After t_f the vehicle is held at
the target by an LQR about the trim found with the controls free (the target is not a natural
equilibrium).

Reproduces: Figs. 12-17 (tether angles, stretch, attitude) and Fig. 18 (controls). Writes
``results/maneuvers/``. Each (preset, maneuver, control, index) is one case of the case runner
(``tether_ocp.sweep``); its record carries the histories the figures plot (on the output grid, under
``"figure"``), which ``run`` moves out of the summary.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from tether_ocp import (StateFeedback, TimeVaryingFeedback, bryson, build_model, find_equilibrium, finite_horizon_lq, linearize, lqr,
                        paper_1994, paper_1994_calibrated, polynomial_tracking_lq, simulate)
from tether_ocp.metrics import quadratic_index
from tether_ocp.plotting import Curve, Panel, dot_rows, symbol, time_histories
from tether_ocp.studies import Summary, SweepOptions, main
from tether_ocp.sweep import failed_cases, run_cases
from tether_ocp.weights import DEFAULT_CONTROL_LIMITS, TERMINAL_LIMITS, maneuver_weights, max_control_vector, max_state_vector, tether_weighted

NAME = "maneuvers"
VERSION = 1  # of maneuver_case's records: bump it when they change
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


@dataclass(frozen=True)
class Case:
    """One maneuver, control and index, with the design and simulation settings of the Config."""

    preset: str
    maneuver: str
    control: str
    index: str
    angle_change_deg: float
    t_f: float
    running_weight: float
    tracking_tolerance_deg: float
    hold_time: float
    dt_output: float
    grid_step: float


def run(cfg: Config = Config(), options: SweepOptions = SweepOptions()) -> Summary:
    started = time.perf_counter()
    settings = dict(running_weight=cfg.running_weight, tracking_tolerance_deg=cfg.tracking_tolerance_deg, hold_time=cfg.hold_time,
                    dt_output=cfg.dt_output, grid_step=cfg.grid_step)
    cases = [Case(p, mv, c, ix, *MANEUVERS[mv], **settings)
             for p in cfg.presets for mv in cfg.maneuvers for c in cfg.controls for ix in ("terminal", "tracking")]
    # --- every maneuver, control and index on the nonlinear model
    sweep = run_cases(NAME, VERSION, maneuver_case, cases, options,
                      label=lambda k: f"{k.preset}, {k.maneuver}, {k.control} control, {k.index} index")
    runs, trajs = [], {}
    for case, rec in zip(cases, sweep.records):
        if rec.get("completed") is False:
            continue
        rec = dict(rec)
        fig = rec.pop("figure", None)
        runs.append(rec)
        if fig is not None:
            trajs[(case.preset, case.maneuver, case.control, case.index)] = fig
    # --- the terminal index against the tracking index, case by case
    record = {"config": asdict(cfg), "maneuvers": {k: {"angle_change_deg": a, "t_f_s": tf} for k, (a, tf) in MANEUVERS.items()},
              "terminal_tolerances": asdict(TERMINAL), "runs": runs, "terminal_vs_tracking": terminal_vs_tracking(runs), **failed_cases(sweep),
              "units": UNITS}
    return Summary(NAME, record, dict(trajs=trajs, config=cfg), started=started, sweep=sweep.info)


def maneuver_case(case: Case) -> dict:
    """One case's record, with the histories the figures plot (``"figure"``) when the nonlinear run finished."""
    rec, traj, eq, model = run_case(case.preset, case.maneuver, case.control, case.index, case)
    if traj is not None:
        rec["figure"] = {"t": traj.t, "deviation": {h[0]: traj.x[:, model.state_names.index(h[0])] - eq.x[model.state_names.index(h[0])]
                                                    for h in HISTORIES},
                         "u_applied": dict(zip(traj.input_names, traj.u_applied.T))}
    return rec


def run_case(preset, maneuver, control, index, cfg: Case):
    """One maneuver on the nonlinear model: the terminal (or tracking) LQ law to t_f, then the LQR hold about the trim."""
    model = build_model(PRESETS[preset](), 1, control, tether_mass="none")  # the paper's massless, drag-free tether
    if model.time_varying:
        raise ValueError("the maneuver study assumes a time-invariant model (equatorial orbit, still air)")
    eq = find_equilibrium(model)
    dtheta, t_f = cfg.angle_change_deg, cfg.t_f
    z_f = np.zeros(model.nx)
    z_f[model.idx_theta(1)] = z_f[model.idx_phi(1)] = np.radians(dtheta)
    t0 = time.perf_counter()
    lq, Q, R, S_f, z_r = design(model, eq, z_f, t_f, index, cfg)
    t_design = time.perf_counter() - t0
    trim, hold = hold_about_trim(model, eq, dtheta)
    # phase 1: the terminal (or tracking) law on [0, t_f]; phase 2: the hold law (the model is time-invariant here)
    traj = simulate(model, eq.x, t_f, TimeVaryingFeedback.from_lq(lq, eq),
                    t_eval=np.unique(np.concatenate([np.arange(0.0, t_f, cfg.dt_output), [t_f]])))
    if traj.success and hold is not None and cfg.hold_time > 0:
        ph2 = simulate(model, traj.x[-1], cfg.hold_time, hold, dt_output=cfg.dt_output)
        if ph2.success:
            traj = traj.then(ph2)
    rec = {"preset": preset, "maneuver": maneuver, "control": control, "index": index, "angle_change_deg": dtheta, "t_f_s": t_f,
           "weights": {"S_f_diag": np.diag(S_f), "Q_diag": np.diag(Q), "R_diag": np.diag(R), "how": weights_how(index, cfg)},
           "design": {"method": lq.method, "success": lq.success, "message": lq.message, "solve_time_s": t_design,
                      "predicted_cost_linear": float(lq.cost(np.zeros(model.nx)))},
           "trim": trim, "simulation_success": traj.success, "simulation_message": traj.message}
    if not traj.success:
        return rec, None, eq, model
    rec.update(outcome(model, eq, traj, dtheta, t_f, (Q, R, S_f, z_f, z_r)))
    return rec, traj, eq, model


def design(model, eq, z_f, t_f, index, cfg):
    """The finite-horizon LQ law of Eq. 20 (`index` "terminal") or of a smoothstep tracking index ("tracking")."""
    lin = linearize(model, eq)
    Qb, R, S_f = maneuver_weights(model, eq.x, TERMINAL)
    Q = cfg.running_weight * Qb
    if index == "terminal":
        return finite_horizon_lq(lin.A, lin.B, Q, R, S_f=S_f, z_f=z_f, t_f=t_f, grid_step=cfg.grid_step), Q, R, S_f, None
    # smoothstep reference z_r = z_f (3 tau^2 - 2 tau^3), tracked exactly through its polynomial generator
    for i in (model.idx_theta(1), model.idx_phi(1)):
        Q[i, i] += 1.0 / np.radians(cfg.tracking_tolerance_deg) ** 2
    lq = polynomial_tracking_lq(lin.A, lin.B, Q, R, S_f=S_f, z_f=z_f, t_f=t_f, grid_step=cfg.grid_step,
                                z_r_coeffs=np.stack([0 * z_f, 0 * z_f, 3 * z_f, -2 * z_f]))
    return lq, Q, R, S_f, (lambda t: z_f * smoothstep(t / t_f))


def smoothstep(tau):
    """3 tau^2 - 2 tau^3 on [0, 1], 0 before and 1 after."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau * tau * (3.0 - 2.0 * tau)


def weights_how(index: str, cfg) -> str:
    running = (f"{cfg.running_weight:g} x Bryson(StateLimits()) on x (Eq. 20)" if index == "terminal"
               else f"({cfg.running_weight:g} x Bryson(StateLimits()) + 1/({cfg.tracking_tolerance_deg:g} deg)^2 on theta_1, phi_1) "
                    "on x - z_r, z_r a smoothstep from 0 to z_f")
    return f"Bryson's rule: R from tether_ocp.weights.DEFAULT_CONTROL_LIMITS; Q = {running}; S_f = Bryson of the terminal tolerances TERMINAL"


def hold_about_trim(model, eq, dtheta):
    """The trim at the target with the controls free (from the initial equilibrium) and, if credible, an LQR about it."""
    held = {"theta_1": eq.x[model.idx_theta(1)] + np.radians(dtheta), "phi_1": eq.x[model.idx_phi(1)] + np.radians(dtheta)}
    trim = find_equilibrium(model, held=held, controls="free", x0=eq.x)
    limit = DEFAULT_CONTROL_LIMITS[model.control]
    out = model.evaluate_outputs(trim.x, trim.u)
    credible = bool(trim.success and abs(out["alpha"]) <= np.radians(MAX_TRIM_ANGLE_DEG) and abs(out["beta"]) <= np.radians(MAX_TRIM_ANGLE_DEG))
    hold = None
    if credible:
        lin_t = linearize(model, trim)
        Qh, Rh = bryson(max_state_vector(model, trim.x, tether_weighted(4.0)), max_control_vector(model))
        hold = StateFeedback(lqr(lin_t.A, lin_t.B, Qh, Rh).K, trim.x, trim.u)
    rec = {"success": trim.success, "message": trim.message, "u": dict(zip(model.input_names, trim.u)),
           "within_default_limits": bool(np.all(np.abs(trim.u) <= limit)), "limits": dict(zip(model.input_names, limit)),
           "alpha_deg": float(np.degrees(out["alpha"])), "beta_deg": float(np.degrees(out["beta"])),
           "attitude_change_deg": dict(zip(("Phi", "Theta", "Psi"), np.degrees(trim.x[model.idx_euler] - eq.x[model.idx_euler]))),
           "credible": credible,
           "hold": ("LQR about the trim after t_f" if hold is not None else
                    f"none: no credible trim (needs |alpha|, |beta| <= {MAX_TRIM_ANGLE_DEG:g} deg)")}
    return rec, hold


def outcome(model, eq, traj, dtheta, t_f, index) -> dict:
    """Miss, peak control and attitude, the index on the nonlinear run, and the forward-then-rearward check."""
    i_f = int(np.argmin(np.abs(traj.t - t_f)))
    dx, du = traj.x - eq.x, traj.u_applied - eq.u
    during = traj.t <= t_f
    x_rel = traj.outputs["positions"][:, 0, 0] - traj.outputs["positions"][0, 0, 0]
    i_max = int(np.argmax(x_rel[during]))
    Q, R, S_f, z_f, z_r = index

    def miss(i):
        return {"theta_1": float(np.degrees(dx[i, model.idx_theta(1)]) - dtheta), "phi_1": float(np.degrees(dx[i, model.idx_phi(1)]) - dtheta)}

    return {
        "miss_at_t_f_deg": miss(i_f), "miss_end_of_hold_deg": miss(-1),
        "peak_control": dict(zip(model.input_names, np.max(np.abs(traj.u_applied[during]), axis=0))),
        "peak_attitude_deg": dict(zip(("Phi", "Theta", "Psi"), np.degrees(np.max(np.abs(dx[during][:, model.idx_euler]), axis=0)))),
        "cost_nonlinear": quadratic_index(traj.t[during], dx[during], du[during], Q, R, S_f, z_f, z_r),
        "forward_then_rearward": {"reproduced": bool(x_rel[during][i_max] > 0 and x_rel[i_f] < 0 and i_max > 0),
                                  "max_forward_m": float(x_rel[during][i_max]), "at_s": float(traj.t[i_max]),
                                  "final_x_change_m": float(x_rel[i_f])},
    }


def terminal_vs_tracking(runs: list[dict]) -> list[dict]:
    """Per preset, maneuver and control: the miss, peak control, cost and peak attitude of the two indices side by side."""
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
    return comparison


def tables(summary: Summary) -> dict[str, str]:
    s = summary.record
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
    return {"table.md": "\n".join(L)}


#: The maneuver histories (cf. Figs. 12-17): state, unit conversion, y label, title.
HISTORIES = (("theta_1", np.degrees, r"$\theta_1 - \theta_{1,e}$ [deg]", "in-plane angle (cf. Fig. 12)"),
             ("phi_1", np.degrees, r"$\phi_1 - \phi_{1,e}$ [deg]", "out-of-plane angle (Fig. 13)"),
             ("eps_1", lambda v: v / 1e3, r"$\varepsilon_1 - \varepsilon_{1,e}$ [km]", "tether stretch (Fig. 14)"),
             ("Theta", np.degrees, r"$\Theta - \Theta_e$ [deg]", "pitch (Fig. 15)"), ("Psi", np.degrees, r"$\Psi - \Psi_e$ [deg]", "yaw (Fig. 16)"),
             ("Phi", np.degrees, r"$\Phi - \Phi_e$ [deg]", "roll (Fig. 17)"))
CONTROL_NAMES = {"aero": "aerodynamic", "thrust": "reaction"}
#: Units of the summary's values whose keys do not name them ("<key>": every key of that dict; [] every element of a list).
UNITS = {
    "values keyed by an input name (peak_control, trim.u, trim.limits)": "rad (delta_e, delta_r, delta_a); N (Tx, Ty, Tz); N m (Tl, Tm, Tn)",
    "terminal_vs_tracking[].terminal_peak_control, .tracking_peak_control": "the largest input: rad (aero) or N and N m (thrust)",
    "weights.S_f_diag[], .Q_diag[], .R_diag[]": "1/(unit of the state or input)^2, states and inputs in the model's order (SI)",
    "cost_nonlinear, design.predicted_cost_linear, terminal_vs_tracking[].terminal_cost, .tracking_cost": "1 (a weighted quadratic index)",
    "terminal_tolerances": "as tether_ocp.weights.StateLimits: angles rad, rates rad/s, stretch m, stretch rate m/s",
    "config.running_weight": "1 (factor)", "config.hold_time, config.dt_output, config.grid_step": "s",
}


def figures(summary: Summary):
    trajs, cfg = summary.data["trajs"], summary.data["config"]
    for mv in cfg.maneuvers:
        terminal = {(p, c): v for (p, m_, c, ix), v in trajs.items() if m_ == mv and ix == "terminal"}
        if not terminal:
            continue
        a, tf = MANEUVERS[mv]
        yield f"{mv}.png", time_histories(history_panels(terminal), f"{mv.replace('_', ' ').title()}: +{a:g} deg in-plane and out-of-plane "
                                          f"in {tf:g} s (terminal LQ, nonlinear model; LQR hold about the trim after $t_f$)", xlabel="time (s)", ncols=2, width=12)
        ncols = len({c for _, c in terminal}) + any(c == "thrust" for _, c in terminal)  # aero: one panel, reaction: two
        yield f"{mv}_controls.png", time_histories(control_panels(terminal), f"Control activity during {mv.replace('_', ' ')} (cf. Fig. 18)",
                                                   xlabel="time (s)", ncols=ncols, width=5.5 * ncols)
    # terminal vs tracking: histories of the last maneuver, first preset, and the summary chart
    mv, p = cfg.maneuvers[-1], cfg.presets[0]
    panels = index_panels({(c, ix): trajs[(p, mv, c, ix)] for c in cfg.controls for ix in ("terminal", "tracking") if (p, mv, c, ix) in trajs})
    if panels:
        yield "terminal_vs_tracking.png", time_histories(panels, f"Terminal-only (Eq. 20) vs tracking index, {mv.replace('_', ' ')}, {p} preset",
                                                         xlabel="time (s)", ncols=2, width=12)
    if summary["runs"]:
        yield "terminal_vs_tracking_miss.png", miss_figure(summary["runs"])


def miss_figure(runs: list[dict]):
    """The miss at t_f of every case, terminal and tracking index side by side; a failed run marked with why."""
    keys = sorted({(r["preset"], r["maneuver"], r["control"]) for r in runs})
    by = {(r["preset"], r["maneuver"], r["control"], r["index"]): r for r in runs}
    series, failures = {}, {}
    for ix, name in (("terminal", "terminal-only index (Eq. 20)"), ("tracking", "tracking index")):
        vals, why = [], []
        for k in keys:
            r = by.get((*k, ix))
            ok = r is not None and "miss_at_t_f_deg" in r
            vals.append(max(abs(r["miss_at_t_f_deg"]["theta_1"]), abs(r["miss_at_t_f_deg"]["phi_1"])) if ok else np.nan)
            why.append("" if ok else "not run" if r is None else "failed: " + r["simulation_message"].split(";")[0].split(", ")[0])
        series[name], failures[name] = vals, why
    rows = [f"{p} preset, {mv.replace('_', ' ')}, {CONTROL_NAMES[c]}" for p, mv, c in keys]
    return dot_rows(rows, series, r"miss at $t_f$: max(|$\theta_1$ miss|, |$\phi_1$ miss|) [deg]",
                    "Final miss on the nonlinear model: terminal-only vs tracking index", failures, ylabel="preset, maneuver, control")


def deviation(run: dict, state: str) -> np.ndarray:
    """A state's history minus its initial equilibrium value, from a case's figure data."""
    return np.asarray(run["deviation"][state])


def history_panels(terminal: dict) -> list[Panel]:
    """One panel per state of HISTORIES, one curve per (preset, control) of the terminal law."""
    return [Panel([Curve(np.asarray(run["t"]), convert(deviation(run, state)), f"{p}, {CONTROL_NAMES[c]}", "-" if c == "aero" else "--")
                   for (p, c), run in terminal.items()], ylabel, title) for state, convert, ylabel, title in HISTORIES]


def control_panels(terminal: dict) -> list[Panel]:
    """Per (preset, control): the applied inputs, deflections in deg; reaction forces and torques on separate axes."""
    panels = []
    for (p, c), run in terminal.items():
        groups = ((("delta_e", "delta_r", "delta_a"), np.degrees, "deflection [deg]", ""),) if c == "aero" else \
            ((("Tx", "Ty", "Tz"), lambda v: v, "force [N]", ": forces"), (("Tl", "Tm", "Tn"), lambda v: v, "torque [N m]", ": torques"))
        for names, conv, ylabel, what in groups:
            panels.append(Panel([Curve(np.asarray(run["t"]), conv(np.asarray(run["u_applied"][n])), symbol(n)) for n in names],
                                ylabel, f"{p} preset, {CONTROL_NAMES[c]} control{what}"))
    return panels


def index_panels(runs: dict) -> list[Panel]:
    """theta_1 and phi_1 under the terminal (solid) and the tracking (dashed) index, per control."""
    if not runs:
        return []
    words = {"theta_1": "in-plane angle", "phi_1": "out-of-plane angle"}
    return [Panel([Curve(np.asarray(run["t"]), np.degrees(deviation(run, state)), f"{CONTROL_NAMES[c]}, {ix} index", "-" if ix == "terminal" else "--")
                   for (c, ix), run in runs.items()], f"change of {symbol(state)} [deg]", words[state]) for state in ("theta_1", "phi_1")]


if __name__ == "__main__":
    main(NAME, run, Config(), QUICK, figures=figures, tables=tables)
