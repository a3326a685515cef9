"""The OCP's named constraints: what a study switches on and off, each remembered by name in the reports.

In: numbers (SI units, radians). Out: frozen values that :mod:`tether_ocp.ocp.transcription` turns into
variable bounds or constraint rows (path constraints at the nodes and collocation points), and that
:class:`~tether_ocp.ocp.spec.ConstraintReport` reports on by ``name``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ControlBounds", "TetherSlack", "TensionBounds", "TerminalTarget", "AngleOfAttackBounds", "Constraint"]


@dataclass(frozen=True)
class ControlBounds:
    """u_min <= u <= u_max on every interval. Name: "control_bounds".

    Attributes
    ----------
    u_min, u_max : ndarray, shape (nu,)
        Absolute input bounds (SI: rad for deflections, N for thrust, N m for torques); ±inf for none.
    name : str
        Name of the constraint in the reports.
    """

    u_min: np.ndarray
    u_max: np.ndarray
    name: str = "control_bounds"


@dataclass(frozen=True)
class TetherSlack:
    """eps_j >= 0 on every segment at the nodes. Name: "slack".

    Attributes
    ----------
    intermediate : bool
        Also at the integrator's interior points: every collocation point (collocation and exponential
        collocation) or every RK4 substep end (RK4), reported as ``name + "_intermediate"``.
    name : str
        Name of the constraint in the reports.
    """

    intermediate: bool = False
    name: str = "slack"


@dataclass(frozen=True)
class TensionBounds:
    """t_min <= EA eps_j / sigma_j <= t_max at the nodes (needs a TetherModel). Name: "tension".

    Attributes
    ----------
    t_min, t_max : float
        Tension bounds (N); t_max may be inf.
    name : str
        Name of the constraint in the reports.
    """

    t_min: float = 0.0
    t_max: float = np.inf
    name: str = "tension"


@dataclass(frozen=True)
class TerminalTarget:
    """Hard terminal equality on the named states: x_N[name] = x_eq[name] + z_f[name]. Name: "terminal".

    Attributes
    ----------
    states : tuple of str
        State names (the model's).
    name : str
        Name of the constraint in the reports.
    """

    states: tuple[str, ...] = ("theta_1", "phi_1")
    name: str = "terminal"


@dataclass(frozen=True)
class AngleOfAttackBounds:
    """|alpha| <= limit and |beta| <= limit at the nodes and the collocation points (needs a TetherModel). Name: "angle_of_attack".

    Table 1's aerodynamics are linear in alpha and beta to any angle (no stall); they are credible to about
    15-20 deg (:data:`tether_ocp.simulation.CREDIBLE_AERO_ANGLE`). The angles are the model's ``alpha``
    and ``beta`` outputs (:data:`tether_ocp.model.OUTPUT_NAMES`) at the state and the applied input.

    Attributes
    ----------
    limit : float
        Largest |alpha| and |beta| (rad), > 0; default 20 deg.
    name : str
        Name of the constraint in the reports.
    """

    limit: float = float(np.radians(20.0))
    name: str = "angle_of_attack"


Constraint = ControlBounds | TetherSlack | TensionBounds | TerminalTarget | AngleOfAttackBounds
