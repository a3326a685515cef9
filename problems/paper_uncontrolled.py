"""The paper's uncontrolled motion (No & Cochran 1994, Figs. 3-5): nonlinear and linear, two orbits.

Question: starting from the station-keeping equilibrium of Table 1's system (n = 1, equatorial
circular orbit of 6578 km, still US Standard Atmosphere 1976), perturbed by the paper's initial
impulses theta1_dot = phi1_dot = 1e-4 rad/s and q = r = 0.01 rad/s, how do the in-plane,
out-of-plane and pitch motions evolve over two orbits, and does the exact linearization follow
the nonlinear model? Writes ``results/paper_uncontrolled/`` (summary.json, three figures).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np

from tether_ocp import build_model, find_equilibrium, linearize, paper_1994, simulate, simulate_linear
from tether_ocp.paper_data import PAPER_IMPULSE, paper_perturbed_state
from tether_ocp.plotting import Curve, Panel, time_histories
from tether_ocp.studies import Progress, provenance, write_results

NAME = "paper_uncontrolled"


@dataclass(frozen=True)
class Config:
    orbits: float = 2.0
    dt_output: float = 5.0  # s
    theta_dot0: float = 1e-4  # rad/s, the paper's impulses
    phi_dot0: float = 1e-4
    q0: float = 0.01
    r0: float = 0.01


QUICK = Config(orbits=0.2, dt_output=10.0)


def perturbed_state(model, x_eq, cfg: Config) -> np.ndarray:
    x0 = paper_perturbed_state(model, x_eq)
    x0[model.idx_v(1, 1)] *= cfg.theta_dot0 / PAPER_IMPULSE["theta1_dot"]
    x0[model.idx_v(1, 2)] *= cfg.phi_dot0 / PAPER_IMPULSE["phi1_dot"]
    x0[model.idx_rates.start + 1] = cfg.q0
    x0[model.idx_rates.start + 2] = cfg.r0
    return x0


def run(cfg: Config = Config()):
    started = time.perf_counter()
    model = build_model(paper_1994(), 1, "aero")
    eq = find_equilibrium(model)
    lin = linearize(model, eq)
    x0 = perturbed_state(model, eq.x, cfg)
    T = cfg.orbits * model.params.orbit.period
    t = np.arange(0.0, T + 1e-9, cfg.dt_output)
    traj = simulate(model, x0, t[-1], t_eval=t)
    x_lin = simulate_linear(lin, x0 - eq.x, t)
    excursion = np.max(np.abs(traj.x - eq.x), axis=0)
    lin_err = np.max(np.abs(x_lin - traj.x), axis=0) / np.maximum(excursion, 1e-300)
    names = model.state_names
    summary = {
        "config": cfg.__dict__,
        "equilibrium_success": eq.success,
        "simulation": {"success": traj.success, "message": traj.message, "wall_time_s_excluded": True},
        "orbit_period_s": model.params.orbit.period,
        "peak_deviation": {names[i]: float(excursion[i]) for i in range(model.nx)},
        "linear_vs_nonlinear_max_difference_relative_to_excursion": {names[i]: float(lin_err[i]) for i in range(model.nx)},
        "theta1_peak_to_peak_deg": {
            "first_orbit": float(np.ptp(np.degrees(traj.state("theta_1")[t <= model.params.orbit.period]))),
            "last_quarter": float(np.ptp(np.degrees(traj.state("theta_1")[t >= 0.75 * t[-1]]))),
        },
        "provenance": provenance(started),
    }
    return summary, dict(t=t, x=traj.x, x_lin=x_lin, x_eq=eq.x, model=model, period=model.params.orbit.period)


def figures(data):
    m, t, x, xl = data["model"], data["t"] / data["period"], data["x"], data["x_lin"]
    deg = np.degrees
    i_th, i_ph, i_eps, i_Th = m.idx_theta(1), m.idx_phi(1), m.idx_eps(1), m.idx_euler.start + 1

    def pair(i, f, unit):
        return [Curve(t, f(x[:, i]), "nonlinear"), Curve(t, f(xl[:, i]), "linear (exact A)", "--")]

    km = lambda v: v / 1e3  # noqa: E731
    yield "in_plane.png", time_histories(
        [Panel(pair(i_th, deg, "deg"), "theta_1 (deg)"), Panel(pair(i_eps, km, "km"), "eps_1 (km)")],
        "Uncontrolled in-plane motion after the paper's impulses (cf. Fig. 3)")
    yield "out_of_plane.png", time_histories([Panel(pair(i_ph, deg, "deg"), "phi_1 (deg)")],
                                             "Uncontrolled out-of-plane motion (cf. Fig. 4)")
    yield "pitch.png", time_histories([Panel(pair(i_Th, deg, "deg"), "pitch Theta (deg)")],
                                      "Uncontrolled pitch motion of the vehicle (cf. Fig. 5)")


def main(cfg: Config = Config()) -> None:
    prog = Progress(NAME, 1)
    prog.step("equilibrium, linearization, two-orbit nonlinear and linear runs")
    summary, data = run(cfg)
    write_results(NAME, summary, figures(data), progress=prog)


if __name__ == "__main__":
    main(QUICK if "--quick" in sys.argv else Config())
