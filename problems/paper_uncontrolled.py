"""The paper's uncontrolled motion (No & Cochran 1994, Figs. 3-5): nonlinear and linear, two orbits.

Question: starting from the station-keeping equilibrium of Table 1's system, perturbed by the
paper's initial impulses, how do the in-plane, out-of-plane and pitch motions evolve over two
orbits, and does the exact linearization follow the nonlinear model?

Setup: n = 1 with the paper's massless, drag-free tether (``tether_mass="none"``), aerodynamic
model, equatorial circular orbit of 6578 km, still US Standard Atmosphere 1976; impulses
theta1_dot = phi1_dot = 1e-4 rad/s and q = r = 0.01 rad/s.

Reproduces: Figs. 3 (in-plane), 4 (out-of-plane) and 5 (pitch). Writes
``results/paper_uncontrolled/`` (summary.json, three figures).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tether_ocp import build_model, find_equilibrium, linearize, paper_1994, simulate, simulate_linear
from tether_ocp.plotting import Curve, Panel, time_histories
from tether_ocp.studies import Summary, main

NAME = "paper_uncontrolled"
ZOOM_S, ZOOM_DT = 60.0, 0.25  # s: the finely sampled first minute of the figures' insets


@dataclass(frozen=True)
class Config:
    orbits: float = 2.0
    dt_output: float = 5.0  # s
    theta_dot0: float = 1e-4  # rad/s, the paper's impulses
    phi_dot0: float = 1e-4
    q0: float = 0.01
    r0: float = 0.01


QUICK = Config(orbits=0.2, dt_output=10.0)


def run(cfg: Config = Config()) -> Summary:
    started = time.perf_counter()
    # --- equilibrium, exact linearization, perturbed start
    model = build_model(paper_1994(), 1, "aero", tether_mass="none")  # the paper's massless, drag-free tether
    eq = find_equilibrium(model)
    lin = linearize(model, eq)
    x0 = perturbed_state(model, eq.x, cfg)
    period = model.params.orbit.period
    # --- the same two orbits on the nonlinear and on the linear model
    t = np.arange(0.0, cfg.orbits * period + 1e-9, cfg.dt_output)
    traj = simulate(model, x0, t[-1], t_eval=t)
    x_lin = simulate_linear(lin, x0 - eq.x, t).x
    # --- how far it swings, and how far apart the two models end up
    excursion = np.max(np.abs(traj.x - eq.x), axis=0)
    lin_err = np.max(np.abs(x_lin - traj.x), axis=0) / np.maximum(excursion, 1e-300)
    theta = np.degrees(traj.state("theta_1"))
    # --- the first minute sampled finely, for the figures only (the pitch period, ~18 s, is shorter than dt_output)
    t_zoom = np.arange(0.0, ZOOM_S + 1e-9, ZOOM_DT)
    zoom = dict(t=t_zoom, x=simulate(model, x0, ZOOM_S, t_eval=t_zoom).x, x_lin=simulate_linear(lin, x0 - eq.x, t_zoom).x)
    record = {
        "config": cfg.__dict__,
        "equilibrium_success": eq.success,
        "simulation": {"success": traj.success, "message": traj.message, "wall_time_s_excluded": True},
        "orbit_period_s": period,
        "peak_deviation": dict(zip(model.state_names, excursion)),
        "linear_vs_nonlinear_max_difference_relative_to_excursion": dict(zip(model.state_names, lin_err)),
        "theta1_peak_to_peak_deg": {"first_orbit": float(np.ptp(theta[t <= period])), "last_quarter": float(np.ptp(theta[t >= 0.75 * t[-1]]))},
        "units": units(model),
    }
    return Summary(NAME, record, dict(t=t, x=traj.x, x_lin=x_lin, model=model, period=period, zoom=zoom), started=started)


def units(model) -> dict:
    """The units of the summary's values whose keys do not name them ([] = every element of a list)."""
    return {"state_units": dict(zip(model.state_names, model.state_units)),
            "peak_deviation.<state>": "the state's unit (state_units)",
            "linear_vs_nonlinear_max_difference_relative_to_excursion.<state>": "1 (ratio)",
            "theta1_peak_to_peak_deg.<key>": "deg",
            "config.orbits": "orbits", "config.dt_output": "s", "config.theta_dot0": "rad/s", "config.phi_dot0": "rad/s",
            "config.q0": "rad/s", "config.r0": "rad/s"}



def perturbed_state(model, x_eq, cfg: Config) -> np.ndarray:
    """The paper's perturbed state with the impulses of `cfg` (tether angle rates in rad/s, body rates in rad/s)."""
    return model.state(x_eq, theta_1_dot=cfg.theta_dot0, phi_1_dot=cfg.phi_dot0, q=cfg.q0, r=cfg.r0)


def figures(summary: Summary):
    d = summary.data
    t, names, z = d["t"] / d["period"], d["model"].state_names, d["zoom"]

    def panel(state, convert, ylabel, inset=False):
        i = names.index(state)
        zoomed = [Curve(z["t"], convert(z["x"][:, i]), "nonlinear"), Curve(z["t"], convert(z["x_lin"][:, i]), "linear", "--")] if inset else ()
        return Panel([Curve(t, convert(d["x"][:, i]), "nonlinear"), Curve(t, convert(d["x_lin"][:, i]), "linear (exact A)", "--")], ylabel,
                     inset=zoomed, inset_xlabel="time [s]")

    deg, km = np.degrees, (lambda v: v / 1e3)
    yield "in_plane.png", time_histories([panel("theta_1", deg, r"in-plane angle $\theta_1$ [deg]"), panel("eps_1", km, r"stretch $\varepsilon_1$ [km]")],
                                         "Uncontrolled in-plane motion after the paper's impulses (cf. Fig. 3)")
    yield "out_of_plane.png", time_histories([panel("phi_1", deg, r"out-of-plane angle $\phi_1$ [deg]")], "Uncontrolled out-of-plane motion (cf. Fig. 4)")
    yield "pitch.png", time_histories([panel("Theta", deg, r"pitch $\Theta$ [deg]", inset=True)],
                                      f"Uncontrolled pitch motion of the vehicle (cf. Fig. 5)\ninset: the first {ZOOM_S:g} s, sampled every {ZOOM_DT:g} s "
                                      f"(main plot: every {summary['config']['dt_output']:g} s)", width=9)


if __name__ == "__main__":
    main(NAME, run, Config(), QUICK, figures=figures)
