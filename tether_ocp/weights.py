"""Physical weight choices for the LQR and terminal-LQ designs (Bryson's rule, in SI units).

In: a model and the largest acceptable excursions in physical units. Out: per-state and per-input
bounds for :func:`tether_ocp.lqr.bryson`, in the model's state order. The defaults are what this
package uses where the paper gives no Q and R; studies sweep them rather than trust one pair.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from .errors import ParameterError, ShapeError
from .lqr import bryson
from .model import TetherModel
from .validation import as_float, as_matrix, check_square

__all__ = ["StateLimits", "tether_weighted", "maneuver_weights", "max_state_vector", "DEFAULT_CONTROL_LIMITS", "max_control_vector", "TERMINAL_LIMITS",
           "target_weighted"]


@dataclass(frozen=True)
class StateLimits:
    """Largest acceptable deviations (Bryson's rule), SI units.

    Attributes
    ----------
    tether_angle : float
        Tether angles phi_j, theta_j (rad).
    stretch : float
        Stretches eps_j (m).
    attitude : float
        Euler angles Phi, Theta, Psi (rad).
    tether_rate : float
        Tether angle rates (rad/s); the segment velocities v1, v2 enter as L times this (m/s).
    stretch_rate : float
        Stretch rates v3 (m/s).
    body_rate : float
        Body rates p, q, r (rad/s).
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


def tether_weighted(weight: float, limits: StateLimits | None = None) -> StateLimits:
    """`limits` (default :class:`StateLimits`) with the tether's bounds divided by `weight`.

    The tether's bounds are its angle, angle rate, stretch and stretch rate; the vehicle's attitude
    and body-rate bounds are kept. A `weight` above 1 makes the tether's motion costlier in Bryson's
    rule, i.e. asks for a faster tether response.

    Parameters
    ----------
    weight : float
        Divisor of the tether's bounds (dimensionless), > 0.
    limits : StateLimits, optional
        The bounds to start from (SI units).

    Returns
    -------
    StateLimits
    """
    if not (isinstance(weight, (int, float, np.floating)) and not isinstance(weight, bool) and np.isfinite(weight) and weight > 0):
        raise ParameterError(f"`weight` must be a positive finite number; got {weight!r}.")
    d = StateLimits() if limits is None else limits
    return replace(d, tether_angle=d.tether_angle / weight, tether_rate=d.tether_rate / weight,
                   stretch=d.stretch / weight, stretch_rate=d.stretch_rate / weight)


def max_state_vector(model: TetherModel, x_eq: np.ndarray, limits: StateLimits = StateLimits()) -> np.ndarray:
    """Per-state Bryson bounds in the model's order; segment velocities scale with each segment's length.

    Parameters
    ----------
    model : TetherModel
    x_eq : ndarray, shape (nx,)
        Operating state (SI units): the stretched segment lengths scale the velocity bounds.
    limits : StateLimits
        The bounds (SI units).

    Returns
    -------
    ndarray, shape (nx,)
        Bounds in SI units (rad, m, m/s, rad/s).
    """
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
    """Bryson bounds on the inputs: :data:`DEFAULT_CONTROL_LIMITS` times `scale`.

    Parameters
    ----------
    model : TetherModel
        Its control kind picks the defaults.
    scale : float
        Factor on the defaults (dimensionless), > 0.

    Returns
    -------
    ndarray, shape (nu,)
        Bounds in SI units (rad, or N and N m).
    """
    if not (np.isfinite(scale) and scale > 0):
        raise ParameterError(f"`scale` must be positive; got {scale!r}.")
    return DEFAULT_CONTROL_LIMITS[model.control] * scale


#: Terminal tolerances of the maneuver studies (Bryson's rule for S_f): 0.01 deg on the tether angles, 5 m stretch,
#: 1 deg attitude, and rates small enough that the vehicle arrives at rest.
TERMINAL_LIMITS = StateLimits(tether_angle=np.radians(0.01), stretch=5.0, attitude=np.radians(1.0), tether_rate=1e-6,
                              stretch_rate=0.01, body_rate=1e-3)


def maneuver_weights(model: TetherModel, x_eq: np.ndarray, terminal: StateLimits = TERMINAL_LIMITS
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The weights of the terminal maneuvers (Eq. 20) by Bryson's rule: ``(Q_bryson, R, S_f)``.

    ``Q_bryson, R = bryson(max_state_vector(model, x_eq), max_control_vector(model))`` and
    ``S_f = diag(1 / max_state_vector(model, x_eq, terminal)^2)``; the studies scale the running
    weight (``Q = 1e-3 Q_bryson``: moving is cheap, arriving counts).

    Parameters
    ----------
    model : TetherModel
    x_eq : ndarray, shape (nx,)
        Operating state (SI units).
    terminal : StateLimits
        Terminal tolerances (SI units); :data:`TERMINAL_LIMITS` by default.

    Returns
    -------
    Q_bryson : ndarray, shape (nx, nx)
    R : ndarray, shape (nu, nu)
    S_f : ndarray, shape (nx, nx)
    """
    Qb, R = bryson(max_state_vector(model, x_eq), max_control_vector(model))
    return Qb, R, np.diag(1.0 / max_state_vector(model, x_eq, terminal) ** 2)


def target_weighted(S: np.ndarray, target: np.ndarray, scale: float) -> np.ndarray:
    """`S` with the `target` states weighted `scale` times more: their rows and columns times ``√scale``.

    ``W S W`` with ``W = diag(√scale on the target states, 1 elsewhere)``: the target states' diagonal
    entries are ``scale`` times larger, their cross terms with the other states ``√scale`` times, and
    ``S`` stays symmetric positive semidefinite. The ablation's MPC uses it on its terminal weight
    (``Config.mpc_target_scale``).

    Parameters
    ----------
    S : array_like, shape (n, n)
        A weight (units of the cost per state product).
    target : array_like of bool, shape (n,)
        Which states are weighted more.
    scale : float
        Factor on the target states' diagonal (dimensionless), > 0.

    Returns
    -------
    ndarray, shape (n, n)
    """
    S = check_square("S", as_matrix("S", S))
    mask = np.asarray(target)
    if mask.dtype != bool or mask.shape != (S.shape[0],):
        raise ShapeError(f"`target` must be a boolean array of shape ({S.shape[0]},); got {mask.dtype} of shape {mask.shape}.")
    w = np.where(mask, np.sqrt(as_float("scale", scale, positive=True)), 1.0)
    return w[:, None] * S * w[None, :]
