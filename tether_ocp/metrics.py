"""Metrics of a trajectory for station-keeping and maneuver reports.

In: a :class:`~tether_ocp.simulation.Trajectory` (numpy, SI) and the reference state. Out: plain
dicts of floats (SI, plus degrees where named ``_deg``): peak deviations per state, peak controls,
control effort, the decay of the tether's libration, and the time to enter and stay in a band.
"""

from __future__ import annotations

import numpy as np

from .errors import ParameterError
from .simulation import Trajectory

__all__ = ["peak_deviations", "peak_controls", "control_effort", "libration_decay", "settling_time", "time_constants",
           "trajectory_metrics"]


def peak_deviations(traj: Trajectory, x_ref: np.ndarray) -> dict[str, float]:
    """max_t |x_i(t) - x_ref_i| per state, SI units."""
    dev = np.max(np.abs(traj.x - np.asarray(x_ref)[None, :]), axis=0)
    return {name: float(v) for name, v in zip(traj.state_names, dev)}


def peak_controls(traj: Trajectory, u_ref: np.ndarray | None = None) -> dict[str, float]:
    """max_t |u_k(t)| of the applied control (or of its deviation from `u_ref`), SI."""
    u = traj.u_applied if u_ref is None else traj.u_applied - np.asarray(u_ref)[None, :]
    return {name: float(v) for name, v in zip(traj.input_names, np.max(np.abs(u), axis=0))}


def control_effort(traj: Trajectory, u_ref: np.ndarray | None = None) -> float:
    """Integral of u^T u dt of the applied control deviation (trapezoid on the output grid), SI units^2 s."""
    u = traj.u_applied if u_ref is None else traj.u_applied - np.asarray(u_ref)[None, :]
    return float(np.trapezoid(np.sum(u**2, axis=1), traj.t))


def libration_decay(traj: Trajectory, period: float) -> dict[str, float]:
    """Peak-to-peak theta_1 and phi_1 (deg) in the first orbit and in the last quarter of the run, and their ratio."""
    t = traj.t
    first = t <= period
    last = t >= t[-1] - 0.25 * (t[-1] - t[0])
    out = {}
    for name in ("theta_1", "phi_1"):
        y = np.degrees(traj.state(name))
        a, b = float(np.ptp(y[first])), float(np.ptp(y[last]))
        out[f"{name}_p2p_first_orbit_deg"] = a
        out[f"{name}_p2p_last_quarter_deg"] = b
        out[f"{name}_ratio"] = b / a if a > 0 else float("nan")
    return out


def settling_time(t: np.ndarray, y: np.ndarray, band: float) -> float:
    """First time after which |y| stays within `band` to the end (inf if it never does)."""
    if band <= 0:
        raise ParameterError(f"`band` must be positive; got {band!r}.")
    outside = np.flatnonzero(np.abs(np.asarray(y)) > band)
    if outside.size == 0:
        return float(t[0])
    if outside[-1] == len(t) - 1:
        return float("inf")
    return float(t[outside[-1] + 1])


def time_constants(eigenvalues: np.ndarray) -> dict[str, float]:
    """Closed-loop time constants -1/Re(lambda): the slowest and the fastest, s (inf/negative if unstable)."""
    re = np.real(np.asarray(eigenvalues))
    with np.errstate(divide="ignore"):
        tau = -1.0 / re
    return {"slowest_s": float(np.max(tau)) if np.all(re < 0) else float("inf"), "fastest_s": float(np.min(tau[tau > 0])) if np.any(tau > 0) else float("nan"),
            "max_real_part": float(np.max(re))}


def trajectory_metrics(traj: Trajectory, x_ref: np.ndarray, u_ref: np.ndarray, period: float,
                       bands: dict[str, float] | None = None) -> dict:
    """All of the above in one dict; `bands` maps state names to a settling band (SI) around `x_ref`."""
    bands = bands or {"theta_1": np.radians(0.1), "phi_1": np.radians(0.1)}
    dev = traj.x - np.asarray(x_ref)[None, :]
    return {
        "peak_deviation": peak_deviations(traj, x_ref),
        "peak_control": peak_controls(traj),
        "peak_control_commanded": {name: float(v) for name, v in zip(traj.input_names, np.max(np.abs(traj.u_commanded), axis=0))},
        "peak_control_deviation": peak_controls(traj, u_ref),
        "control_effort": control_effort(traj, u_ref),
        "libration_decay": libration_decay(traj, period),
        "settling_time_s": {name: settling_time(traj.t, dev[:, traj.state_names.index(name)], band) for name, band in bands.items()},
        "settling_band": {name: float(b) for name, b in bands.items()},
    }
