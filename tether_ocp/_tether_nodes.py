"""The tether's discretization for :func:`tether_ocp.model.build_model`: its mass and drag options resolved,
the segment lengths, the node masses and the tether length lumped at each node.

In: a :class:`~tether_ocp.params.SystemParams`, the number of segments n and ``build_model``'s
``tether_mass`` and ``tether_drag`` (already checked against their allowed values). Out: the resolved
options and numpy arrays in SI units (m, kg). No CasADi.

Node j = 2..n carries half of segments j-1 and j, the vehicle node m_1 half of segment 1 and the main
satellite P (not a node) the half of segment n next to it; with ``"lumped"`` each node gets
``linear_density`` times its length of tether, and the drag (when on) acts on that same length.
"""

from __future__ import annotations

import numpy as np

from .errors import ParameterError
from .params import SystemParams


def resolve(n: int, tether_mass: str, tether_drag: bool | None) -> tuple[str, bool]:
    """(mass model, drag on?): ``"auto"`` is ``"none"`` at n = 1 and ``"lumped"`` at n > 1 (the old default);
    ``tether_drag`` None means drag exactly when the tether has mass."""
    mass_mode = ("none" if n == 1 else "lumped") if tether_mass == "auto" else tether_mass
    return mass_mode, (mass_mode == "lumped") if tether_drag is None else bool(tether_drag)


def node_masses(params: SystemParams, n: int, mass_mode: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sigma, masses, node_length): unstretched segment lengths (m), translational masses of m_1..m_n (kg)
    and the tether length lumped at each node (m, the drag's length whatever the mass model)."""
    teth = params.tether
    if mass_mode == "none" and n > 1:
        raise ParameterError(
            f"`tether_mass`='none' leaves the inner nodes m_2..m_{n} without mass (n_segments={n}); the inner nodes "
            "need mass: use tether_mass='lumped' (the default), or n_segments=1."
        )
    sigma = np.full(n, teth.length / n)
    lam = teth.linear_density if mass_mode == "lumped" else 0.0
    node_length = np.array([0.5 * sigma[0]] + [0.5 * (sigma[j - 1] + sigma[j]) for j in range(1, n)])
    masses = lam * node_length
    masses[0] += params.vehicle.mass
    if np.any(masses <= 0):
        raise ParameterError(
            f"`TetherParams.linear_density` must be > 0 when the tether mass is lumped (n={n}); got {teth.linear_density!r}."
        )
    return sigma, masses, node_length
