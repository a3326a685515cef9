"""Unmodelled perturbations for robustness runs: a switchable, extensible set applied to parameters.

In: a design :class:`~tether_ocp.params.SystemParams` (e.g. equatorial orbit, still air) and a
:class:`Perturbations`. Out: the "truth" parameters that the nonlinear simulation runs on, while
the controller keeps the design model. Each field is one switch; adding a perturbation means adding
a field and its line in :meth:`Perturbations.apply`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from .atmosphere import ExponentialAtmosphere, USStandardAtmosphere1976
from .errors import ParameterError
from .params import SystemParams

__all__ = ["Perturbations", "PAPER_STATION_KEEPING"]


@dataclass(frozen=True)
class Perturbations:
    """Perturbations the design model does not contain.

    Attributes
    ----------
    rotating_atmosphere : bool
        The air co-rotates with the Earth (7.2921e-5 rad/s), so the relative wind changes by omega_E x r.
    inclination : float
        Orbit inclination, rad. With a point-mass Earth it changes only the direction of the Earth's
        rotation seen in the local-vertical frame, i.e. the wind of a rotating atmosphere: along-track and
        radial components appear, varying over the orbit (the model becomes time-varying).
    density_scale : float
        Multiplies the atmosphere's density everywhere (a density error).
    """

    rotating_atmosphere: bool = False
    inclination: float = 0.0
    density_scale: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.rotating_atmosphere, bool):
            raise ParameterError(f"`rotating_atmosphere` must be a bool; got {self.rotating_atmosphere!r}.")
        if not 0.0 <= self.inclination <= math.pi:
            raise ParameterError(f"`inclination` must lie in [0, pi] rad; got {self.inclination!r}.")
        if not (math.isfinite(self.density_scale) and self.density_scale > 0):
            raise ParameterError(f"`density_scale` must be positive; got {self.density_scale!r}.")

    def apply(self, params: SystemParams) -> SystemParams:
        """The perturbed ("truth") parameter set.

        Parameters
        ----------
        params : SystemParams
            The design parameters.

        Returns
        -------
        SystemParams
        """
        out = replace(params, rotating_atmosphere=params.rotating_atmosphere or self.rotating_atmosphere,
                      orbit=replace(params.orbit, inclination=self.inclination if self.inclination else params.orbit.inclination))
        if self.density_scale != 1.0:
            atm = out.atmosphere
            if isinstance(atm, USStandardAtmosphere1976):
                atm = replace(atm, density_scale=atm.density_scale * self.density_scale)
            elif isinstance(atm, ExponentialAtmosphere):
                atm = replace(atm, rho0=atm.rho0 * self.density_scale)
            out = replace(out, atmosphere=atm)
        return replace(out, name=f"{params.name} + {self.describe()}")

    def describe(self) -> str:
        """A short description ("rotating atmosphere, inclination 23.5 deg", or "no perturbation")."""
        parts = []
        if self.rotating_atmosphere:
            parts.append("rotating atmosphere")
        if self.inclination:
            parts.append(f"inclination {math.degrees(self.inclination):.1f} deg")
        if self.density_scale != 1.0:
            parts.append(f"density x{self.density_scale:g}")
        return ", ".join(parts) or "no perturbation"

    def as_dict(self) -> dict:
        """The switches as a JSON-able dict, the inclination in degrees (``inclination_deg``)."""
        d = asdict(self)
        d["inclination_deg"] = math.degrees(d.pop("inclination"))
        return d


#: The paper's station-keeping perturbations: atmosphere rotating with the Earth, orbit inclined 23.5 deg.
PAPER_STATION_KEEPING = Perturbations(rotating_atmosphere=True, inclination=math.radians(23.5))
