"""Metrics of a trajectory for station-keeping and maneuver reports.

In: a :class:`~tether_ocp.simulation.Trajectory` (numpy, SI) and the reference state. Out: plain
dicts of floats (SI, plus degrees where named ``_deg``): peak deviations per state, peak controls,
control effort, the decay of the tether's libration, and the time to enter and stay in a band.
"""

from __future__ import annotations

import numpy as np

from .errors import ParameterError
from .trajectory import Trajectory

__all__ = ["quadratic_index", "constraint_metrics", "peak_deviations", "peak_controls", "control_effort", "libration_decay", "settling_time", "time_constants",
           "trajectory_metrics"]


def quadratic_index(t: np.ndarray, dx: np.ndarray, du: np.ndarray, Q: np.ndarray, R: np.ndarray, S_f: np.ndarray,
                    z_f: np.ndarray, z_r=None) -> float:
    """The quadratic index of the paper's Eq. 16 (Eq. 20 for ``z_r = None``) on a sampled trajectory.

    ``J = ½ (δx_f − z_f)ᵀ S_f (δx_f − z_f) + ½ ∫ [(δx − z_r)ᵀ Q (δx − z_r) + δuᵀ R δu] dt``, the
    integral by the trapezoid rule on the samples and δx_f the last sample: the same index that
    :func:`tether_ocp.finite_horizon_lq` and :func:`tether_ocp.solve_ocp` minimize (the ½ factor on
    both terms, as there).

    Parameters
    ----------
    t : ndarray, shape (n_t,)
        Sample times (s).
    dx : ndarray, shape (n_t, nx)
        State deviations from the operating point (SI units).
    du : ndarray, shape (n_t, nu)
        Input deviations from the operating point (SI units).
    Q, S_f : ndarray, shape (nx, nx)
        Running and terminal state weights (inverse squared SI units).
    R : ndarray, shape (nu, nu)
        Input weight (inverse squared SI units).
    z_f : ndarray, shape (nx,)
        Target deviation at the last sample (SI units).
    z_r : callable t -> ndarray (nx,), optional
        Reference deviation along the way (SI units); zero if None.

    Returns
    -------
    float
        The index (dimensionless).
    """
    e = dx if z_r is None else dx - np.array([z_r(tk) for tk in t])
    run = np.einsum("ti,ij,tj->t", e, Q, e) + np.einsum("ti,ij,tj->t", du, R, du)
    miss = dx[-1] - z_f
    return float(0.5 * miss @ S_f @ miss + 0.5 * np.trapezoid(run, t))


def constraint_metrics(traj: Trajectory, u_max: np.ndarray) -> dict[str, float]:
    """How a trajectory of the tether model used its limits and its tether: the constraints the paper set aside.

    Parameters
    ----------
    traj : Trajectory
        A trajectory of the tether model (states ``eps_j`` in m, output ``tensions`` in N).
    u_max : ndarray, shape (nu,)
        Symmetric actuator limits (SI units: rad, N, N m).

    Returns
    -------
    dict
        ``time_at_limit_s`` (time with some input within 1e-6 of its limit, s), ``min_eps_m`` (m),
        ``min_tension_N`` (N), ``slack_violation_m_s`` (∫ Σ max(−ε_j, 0) dt, m s) and
        ``limit_violation_commanded_u_s`` (∫ Σ max(|u_commanded| − u_max, 0) dt, input units × s).
    """
    t = traj.t
    eps = traj.x[:, [i for i, n in enumerate(traj.state_names) if n.startswith("eps_")]]
    u_max = np.asarray(u_max, dtype=float)
    at_limit = np.any(np.abs(traj.u) >= u_max * (1 - 1e-6), axis=1)
    over = np.maximum(np.abs(traj.u_commanded) - u_max, 0.0).sum(axis=1)
    return {
        "time_at_limit_s": float(np.trapezoid(at_limit.astype(float), t)),
        "min_eps_m": float(eps.min()), "min_tension_N": float(traj.outputs["tensions"].min()),
        "slack_violation_m_s": float(np.trapezoid(np.maximum(-eps, 0.0).sum(axis=1), t)),
        "limit_violation_commanded_u_s": float(np.trapezoid(over, t)),
    }


def peak_deviations(traj: Trajectory, x_ref: np.ndarray) -> dict[str, float]:
    """max_t |x_i(t) - x_ref_i| per state.

    Parameters
    ----------
    traj : Trajectory
        The trajectory (SI units).
    x_ref : ndarray, shape (nx,)
        Reference state (SI units).

    Returns
    -------
    dict of state name -> float (SI units)
    """
    dev = np.max(np.abs(traj.x - np.asarray(x_ref)[None, :]), axis=0)
    return {name: float(v) for name, v in zip(traj.state_names, dev)}


def peak_controls(traj: Trajectory, u_ref: np.ndarray | None = None) -> dict[str, float]:
    """max_t |u_k(t)| of the applied control (or of its deviation from `u_ref`).

    Parameters
    ----------
    traj : Trajectory
        The trajectory (SI units).
    u_ref : ndarray, shape (nu,), optional
        Reference input (SI units); absolute values if None.

    Returns
    -------
    dict of input name -> float (SI units)
    """
    u = traj.u_applied if u_ref is None else traj.u_applied - np.asarray(u_ref)[None, :]
    return {name: float(v) for name, v in zip(traj.input_names, np.max(np.abs(u), axis=0))}


def control_effort(traj: Trajectory, u_ref: np.ndarray | None = None) -> float:
    """Integral of uᵀu dt of the applied control (deviation), trapezoid rule on the output grid.

    Parameters
    ----------
    traj : Trajectory
        The trajectory (SI units).
    u_ref : ndarray, shape (nu,), optional
        Reference input (SI units) subtracted first.

    Returns
    -------
    float
        SI units squared times s.
    """
    u = traj.u_applied if u_ref is None else traj.u_applied - np.asarray(u_ref)[None, :]
    return float(np.trapezoid(np.sum(u**2, axis=1), traj.t))


def libration_decay(traj: Trajectory, period: float) -> dict[str, float]:
    """Peak-to-peak theta_1 and phi_1 (deg) in the first orbit and in the last quarter of the run, and their ratio.

    Parameters
    ----------
    traj : Trajectory
        The trajectory (SI units; needs states theta_1 and phi_1).
    period : float
        Orbit period (s): the "first orbit" is t <= period.

    Returns
    -------
    dict
        ``<state>_p2p_first_orbit_deg``, ``<state>_p2p_last_quarter_deg``, ``<state>_ratio``.
    """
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
    """First time after which |y| stays within `band` to the end (inf if it never does).

    Parameters
    ----------
    t : ndarray, shape (n_t,)
        Times (s).
    y : ndarray, shape (n_t,)
        The signal (any unit).
    band : float
        Half-width of the band, > 0 (the unit of `y`).

    Returns
    -------
    float
        Time (s).
    """
    if band <= 0:
        raise ParameterError(f"`band` must be positive; got {band!r}.")
    outside = np.flatnonzero(np.abs(np.asarray(y)) > band)
    if outside.size == 0:
        return float(t[0])
    if outside[-1] == len(t) - 1:
        return float("inf")
    return float(t[outside[-1] + 1])


def time_constants(eigenvalues: np.ndarray) -> dict[str, float]:
    """Closed-loop time constants -1/Re(lambda): the slowest and the fastest (inf/negative if unstable).

    Parameters
    ----------
    eigenvalues : ndarray, shape (n,)
        Eigenvalues (1/s).

    Returns
    -------
    dict
        ``slowest_s``, ``fastest_s`` (s) and ``max_real_part`` (1/s).
    """
    re = np.real(np.asarray(eigenvalues))
    with np.errstate(divide="ignore"):
        tau = -1.0 / re
    return {"slowest_s": float(np.max(tau)) if np.all(re < 0) else float("inf"), "fastest_s": float(np.min(tau[tau > 0])) if np.any(tau > 0) else float("nan"),
            "max_real_part": float(np.max(re))}


def trajectory_metrics(traj: Trajectory, x_ref: np.ndarray, u_ref: np.ndarray, period: float,
                       bands: dict[str, float] | None = None) -> dict:
    """All of the above in one dict.

    Parameters
    ----------
    traj : Trajectory
        The trajectory (SI units).
    x_ref : ndarray, shape (nx,)
        Reference state (SI units).
    u_ref : ndarray, shape (nu,)
        Reference input (SI units).
    period : float
        Orbit period (s).
    bands : dict of state name -> float, optional
        Settling band around `x_ref` per state (SI units); 0.1 deg on theta_1 and phi_1 by default.

    Returns
    -------
    dict
    """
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
