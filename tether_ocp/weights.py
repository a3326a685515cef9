"""Physical weight choices for the LQR and terminal-LQ designs (Bryson's rule, in SI units).

In: a model and the largest acceptable excursions in physical units. Out: per-state and per-input
bounds for :func:`tether_ocp.lqr.bryson`, in the model's state order. The defaults are what this
package uses where the paper gives no Q and R; studies sweep them rather than trust one pair.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .errors import ParameterError
from .model import TetherModel

__all__ = ["StateLimits", "max_state_vector", "DEFAULT_CONTROL_LIMITS", "max_control_vector", "TERMINAL_LIMITS"]


@dataclass(frozen=True)
class StateLimits:
    """Largest acceptable deviations (Bryson's rule), SI units.

    tether_angle (rad), stretch (m), attitude (rad), tether_rate (rad/s: v1, v2 enter as L * rate),
    stretch_rate (m/s), body_rate (rad/s).
    """

    tether_angle: float = np.radians(1.0)
    stretch: float = 100.0
    attitude: float = np.radians(5.0)
    tether_rate: float = 3e-4
    stretch_rate: float = 1.0
    body_rate: float = 0.02

    def __post_init__(self) -> None:
        for name, v in asdict(self).items():
            if not (v > 0):
                raise ParameterError(f"`StateLimits.{name}` must be positive (inf = unweighted); got {v!r}.")


def max_state_vector(model: TetherModel, x_eq: np.ndarray, limits: StateLimits = StateLimits()) -> np.ndarray:
    """Per-state Bryson bounds in the model's order; segment velocities scale with each segment's length."""
    x_eq = model.check_state(x_eq)
    out = np.empty(model.nx)
    for j in range(1, model.n_segments + 1):
        L = model.sigma[j - 1] + x_eq[model.idx_eps(j)]
        out[model.idx_phi(j)] = out[model.idx_theta(j)] = limits.tether_angle
        out[model.idx_eps(j)] = limits.stretch
        out[model.idx_v(j, 1)] = out[model.idx_v(j, 2)] = L * limits.tether_rate
        out[model.idx_v(j, 3)] = limits.stretch_rate
    out[model.idx_euler] = limits.attitude
    out[model.idx_rates] = limits.body_rate
    return out


#: Default actuator scales: 20 deg per surface; 2 N per thruster axis and 0.1 N m per torque axis.
DEFAULT_CONTROL_LIMITS = {"aero": np.radians([20.0, 20.0, 20.0]), "thrust": np.array([2.0, 2.0, 2.0, 0.1, 0.1, 0.1])}


def max_control_vector(model: TetherModel, scale: float = 1.0) -> np.ndarray:
    """Bryson bounds on the inputs: :data:`DEFAULT_CONTROL_LIMITS` times `scale` (> 0)."""
    if not (np.isfinite(scale) and scale > 0):
        raise ParameterError(f"`scale` must be positive; got {scale!r}.")
    return DEFAULT_CONTROL_LIMITS[model.control] * scale


#: Terminal tolerances of the maneuver studies (Bryson's rule for S_f): 0.01 deg on the tether angles, 5 m stretch,
#: 1 deg attitude, and rates small enough that the vehicle arrives at rest.
TERMINAL_LIMITS = StateLimits(tether_angle=np.radians(0.01), stretch=5.0, attitude=np.radians(1.0), tether_rate=1e-6,
                              stretch_rate=0.01, body_rate=1e-3)
