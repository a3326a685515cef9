"""Validated, frozen parameter sets of the tether–vehicle system and the paper's presets.

In: numbers in SI units (kg, m, s, N, rad). Out: frozen dataclasses that every later stage reads
(:func:`tether_ocp.build_model` takes a :class:`SystemParams`). Variants come from
:meth:`SystemParams.replace` (``params.replace(vehicle__mass=500.0)``, nested fields joined by a
double underscore) or ``dataclasses.replace``; every construction re-runs the validation, whose
errors name the field, the rule and the value (:class:`~tether_ocp.errors.ParameterError`). This
module imports no CasADi.

Presets
-------
:func:`paper_1994` is Table 1 of No & Cochran (JGCD 1994) read faithfully, with the readings
this package had to choose where the OCR'd table is garbled (see :class:`AeroCoefficients`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

from .atmosphere import ExponentialAtmosphere, USStandardAtmosphere1976
from .errors import ParameterError
from .validation import as_bool, as_float

__all__ = [
    "VehicleParams",
    "AeroCoefficients",
    "TetherParams",
    "OrbitParams",
    "SystemParams",
    "paper_1994",
    "paper_1994_calibrated",
    "calibrated_params",
    "CALIBRATED_VALUES",
    "MU_EARTH",
    "R_EARTH",
    "OMEGA_EARTH",
]

MU_EARTH = 3.986004418e14  # m^3/s^2, IERS/WGS-84 value
R_EARTH = 6378.137e3  # m, WGS-84 equatorial radius, used as a sphere for altitude
OMEGA_EARTH = 7.2921e-5  # rad/s, Earth's rotation rate (7.292115e-5 rounded as in the issue)


def _numbers(obj, units: dict[str, str], positive: tuple[str, ...] = (), nonnegative: tuple[str, ...] = ()) -> None:
    """Every field of `obj` is a finite real number (not a bool, None or a string); `positive` ones > 0,
    `nonnegative` ones >= 0. The stored values are left as given (so valid inputs compute as before)."""
    cls = type(obj).__name__
    for f in fields(obj):
        as_float(f"{cls}.{f.name}", getattr(obj, f.name), positive=f.name in positive,
                 nonnegative=f.name in nonnegative, unit=units.get(f.name, ""))


@dataclass(frozen=True)
class VehicleParams:
    """Rigid tethered vehicle (Table 1): mass, principal inertias, aerodynamic reference sizes.

    Attributes
    ----------
    mass : float
        Vehicle mass (kg).
    Ixx, Iyy, Izz : float
        Principal moments of inertia about the body axes (kg m^2); each at most the sum of the other two.
    S : float
        Aerodynamic reference area (m^2).
    c : float
        Reference chord, for the pitching moment (m).
    b : float
        Reference span, for the rolling and yawing moments (m).
    """

    mass: float = 400.0
    Ixx: float = 17.4
    Iyy: float = 87.0
    Izz: float = 97.5
    S: float = 1.3
    c: float = 2.29
    b: float = 1.13

    def __post_init__(self) -> None:
        _numbers(self, {"mass": "kg", "Ixx": "kg m^2", "Iyy": "kg m^2", "Izz": "kg m^2", "S": "m^2", "c": "m", "b": "m"},
                 positive=("mass", "Ixx", "Iyy", "Izz", "S", "c", "b"))
        I = (self.Ixx, self.Iyy, self.Izz)
        for k, name in enumerate(("Ixx", "Iyy", "Izz")):
            others = sum(I) - I[k]
            if I[k] > others * (1 + 1e-12):
                raise ParameterError(
                    f"`VehicleParams.{name}` = {I[k]!r} breaks the triangle inequality of a rigid body's "
                    f"principal inertias: it must not exceed the sum of the other two ({others!r})."
                )


@dataclass(frozen=True)
class AeroCoefficients:
    """Stability and control derivatives of the vehicle (Table 1, Eqs. 10–13), per radian.

    The rate derivatives multiply p, q, r (rad/s, relative to the local-vertical frame) directly,
    with no c/2V scaling, as printed in the paper; Table 2's roll and yaw rows confirm this reading.

    Readings chosen where the OCR'd Table 1 is garbled
    ---------------------------------------------------
    * The aerodynamic line ends with a second ``C_nβ = 0.17``; it is taken as a duplicate.
    * The control line prints ``C_yδr = 1.0, C_zδe = −1.0, C_nδe = −1.0, C_nδr = 1.0``: the third is
      read as the elevator's pitching moment ``Cm_delta_e = −1.0`` (a rudder–elevator yaw coupling
      would leave the elevator without pitch authority), and ``C_lδa``, absent from the table although
      Eq. 13 uses it, is set to ``Cl_delta_a = 1.0`` (same magnitude as the other effectiveness
      entries; an assumption, not a paper value).

    Attributes
    ----------
    CD : float
        Drag coefficient along the relative wind (dimensionless, >= 0).
    Cy_beta, Cy_p, Cy_r : float
        Side-force derivatives: per rad of sideslip, and per rad/s of roll and yaw rate.
    Cz_alpha, Cz_q : float
        Normal-force derivatives: per rad of angle of attack (the lift slope), per rad/s of pitch rate.
    Cl_beta, Cl_p, Cl_r : float
        Rolling-moment derivatives (per rad, per rad/s).
    Cm_alpha, Cm_q : float
        Pitching-moment derivatives (per rad, per rad/s): the pitch stiffness and damping.
    Cn_beta, Cn_p, Cn_r : float
        Yawing-moment derivatives (per rad, per rad/s).
    Cy_delta_r, Cz_delta_e, Cl_delta_a, Cm_delta_e, Cn_delta_r : float
        Control effectiveness per rad of rudder, elevator and aileron deflection (Eq. 13).
    """

    CD: float = 2.2
    Cy_beta: float = -0.5
    Cy_p: float = -0.1
    Cy_r: float = -0.1
    Cz_alpha: float = -1.0
    Cz_q: float = -0.1
    Cl_beta: float = -0.1
    Cl_p: float = -0.2
    Cl_r: float = -0.2
    Cm_alpha: float = -0.5
    Cm_q: float = -0.1
    Cn_beta: float = 0.17
    Cn_p: float = -0.2
    Cn_r: float = -1.4
    Cy_delta_r: float = 1.0
    Cz_delta_e: float = -1.0
    Cl_delta_a: float = 1.0
    Cm_delta_e: float = -1.0
    Cn_delta_r: float = 1.0

    def __post_init__(self) -> None:
        _numbers(self, {})
        if self.CD < 0:
            raise ParameterError(f"`AeroCoefficients.CD` must be >= 0 (drag opposes the relative wind); got {self.CD!r}.")


@dataclass(frozen=True)
class TetherParams:
    """The tether: unstretched length, axial stiffness, and (for lumped-mass models) mass and drag.

    Attributes
    ----------
    length : total unstretched length, m (Table 1: 100 km).
    EA : axial stiffness, N (Table 1: 1e4 N). Segment tension is EA*eps/sigma for eps > 0, else 0.
    linear_density : kg/m. Default 1.0e-3 kg/m: a ~1 mm braided aramid/UHMWPE tether
        (TSS-1's 2.54 mm conductive tether had 8.2 kg/km). Used when the model lumps the tether
        mass: ``build_model``'s default at every n (``tether_mass="none"`` is the paper's massless
        n = 1 tether).
    diameter : m. Default 1.0e-3 m (with `drag_coefficient`, the cross-flow drag when the model's
        ``tether_drag`` is on: by default whenever the tether has mass).
    drag_coefficient : cross-flow drag coefficient of the tether cylinder. Default 2.2, the
        free-molecular value for a diffusely reflecting cylinder near 100 km (2.2–2.7 in the literature).
    """

    length: float = 100e3
    EA: float = 1.0e4
    linear_density: float = 1.0e-3
    diameter: float = 1.0e-3
    drag_coefficient: float = 2.2

    def __post_init__(self) -> None:
        _numbers(self, {"length": "m", "EA": "N", "linear_density": "kg/m", "diameter": "m", "drag_coefficient": "dimensionless"},
                 positive=("length", "EA"), nonnegative=("linear_density", "diameter", "drag_coefficient"))


@dataclass(frozen=True)
class OrbitParams:
    """The main satellite's prescribed circular orbit and the Earth.

    Attributes
    ----------
    radius : orbit radius, m (paper: 6578 km). Must exceed ``earth_radius``.
    inclination : rad, in [0, pi] (paper's design: 0; station-keeping perturbation: 23.5 deg).
        With a point-mass Earth it changes only the Earth's rotation vector seen in the
        local-vertical frame, hence only the wind of a rotating atmosphere.
    arg_latitude0 : argument of latitude of the main satellite at t = 0, rad.
    mu, earth_radius, earth_rotation_rate : SI constants (defaults cited in this module).
    """

    radius: float = 6578e3
    inclination: float = 0.0
    arg_latitude0: float = 0.0
    mu: float = MU_EARTH
    earth_radius: float = R_EARTH
    earth_rotation_rate: float = OMEGA_EARTH

    def __post_init__(self) -> None:
        _numbers(self, {"radius": "m", "inclination": "rad", "arg_latitude0": "rad", "mu": "m^3/s^2", "earth_radius": "m",
                        "earth_rotation_rate": "rad/s"}, positive=("radius", "mu", "earth_radius"))
        if self.radius <= self.earth_radius:
            raise ParameterError(
                f"`OrbitParams.radius` must exceed `earth_radius` ({self.earth_radius!r} m); got {self.radius!r} m."
            )
        if not 0.0 <= self.inclination <= math.pi:
            raise ParameterError(f"`OrbitParams.inclination` must lie in [0, pi] rad; got {self.inclination!r}.")
        if self.earth_rotation_rate < 0:
            raise ParameterError(f"`OrbitParams.earth_rotation_rate` must be >= 0; got {self.earth_rotation_rate!r}.")

    @property
    def mean_motion(self) -> float:
        """Orbit rate n = sqrt(mu / radius^3), rad/s."""
        return math.sqrt(self.mu / self.radius**3)

    @property
    def period(self) -> float:
        """Orbit period 2 pi / n, s."""
        return 2.0 * math.pi / self.mean_motion


@dataclass(frozen=True)
class SystemParams:
    """Everything :func:`tether_ocp.build_model` needs, with the environment's perturbation switches.

    Attributes
    ----------
    vehicle, aero, tether, orbit : the parts above.
    atmosphere : a :class:`USStandardAtmosphere1976` (default) or :class:`ExponentialAtmosphere`.
    rotating_atmosphere : if True the air co-rotates with the Earth (an unmodelled perturbation in the
        paper's station-keeping runs); if False it is at rest in the inertial frame (the design case).
    aerodynamics : if False, every aerodynamic force and moment is off (used by energy checks).
    name : a label carried into reports.
    """

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    aero: AeroCoefficients = field(default_factory=AeroCoefficients)
    tether: TetherParams = field(default_factory=TetherParams)
    orbit: OrbitParams = field(default_factory=OrbitParams)
    atmosphere: USStandardAtmosphere1976 | ExponentialAtmosphere = field(default_factory=USStandardAtmosphere1976)
    rotating_atmosphere: bool = False
    aerodynamics: bool = True
    name: str = "custom"

    def __post_init__(self) -> None:
        for name, cls in (("vehicle", VehicleParams), ("aero", AeroCoefficients), ("tether", TetherParams), ("orbit", OrbitParams)):
            if not isinstance(getattr(self, name), cls):
                raise ParameterError(f"`SystemParams.{name}` must be a {cls.__name__}; got {type(getattr(self, name)).__name__}.")
        if not isinstance(self.atmosphere, (USStandardAtmosphere1976, ExponentialAtmosphere)):
            raise ParameterError(
                "`SystemParams.atmosphere` must be a USStandardAtmosphere1976 or an ExponentialAtmosphere; "
                f"got {type(self.atmosphere).__name__}."
            )
        for name in ("rotating_atmosphere", "aerodynamics"):
            as_bool(f"SystemParams.{name}", getattr(self, name))
        if not isinstance(self.name, str):
            raise ParameterError(f"`SystemParams.name` must be a string; got {self.name!r} of type {type(self.name).__name__}.")
        if self.orbit.radius - self.tether.length * 1.5 <= self.orbit.earth_radius:
            raise ParameterError(
                f"`SystemParams.tether.length` = {self.tether.length!r} m would reach the Earth from an orbit of "
                f"radius {self.orbit.radius!r} m."
            )

    def replace(self, **changes) -> "SystemParams":
        """A copy with some fields changed, nested ones named ``part__field``; validated like construction.

        ``p.replace(vehicle__mass=500.0, tether__EA=2e4)`` is
        ``dataclasses.replace(p, vehicle=replace(p.vehicle, mass=500.0), tether=replace(p.tether, EA=2e4))``.
        A whole part may be given too (``aero=AeroCoefficients(...)``; nested changes then apply to
        it). Unless ``name`` is given, the new set is named after the old one and the changes
        (``"paper_1994 (Table 1) + vehicle.mass=500.0"``), so reports do not mistake it for the preset.

        Parameters
        ----------
        **changes : Any
            Field values by name, in the field's unit (SI: kg, m, s, N, rad), e.g.
            ``vehicle__mass=500.0`` (kg) or ``orbit__inclination=0.41`` (rad).

        Returns
        -------
        SystemParams

        Raises
        ------
        ParameterError
            A name is not a field (the message lists the fields), or a value breaks a rule.
        """
        return _replace(self, changes, "SystemParams")


def _replace(obj, changes: dict, path: str):
    """`obj` (a dataclass) with `changes` applied, ``a__b`` keys recursing into field ``a``."""
    names = {f.name for f in fields(obj)}
    top = {k: v for k, v in changes.items() if "__" not in k}
    nested: dict[str, dict] = {}
    for key, value in changes.items():
        if "__" in key:
            head, rest = key.split("__", 1)
            nested.setdefault(head, {})[rest] = value
    for key in [*top, *nested]:
        if key not in names:
            raise ParameterError(f"`{path}.{key}` is not a field; the fields of {type(obj).__name__} are "
                                 f"{', '.join(sorted(names))}.")
    if path == "SystemParams" and "name" not in top and changes:
        top["name"] = " + ".join([obj.name, *(f"{k.replace('__', '.')}={v!r}" for k, v in changes.items())])
    parts = {}
    for head, sub in nested.items():
        part = top.get(head, getattr(obj, head))
        if not hasattr(part, "__dataclass_fields__"):
            raise ParameterError(f"`{path}.{head}` has no fields to change (it is a {type(part).__name__}); got "
                                 f"{', '.join(head + '__' + k for k in sub)}.")
        parts[head] = _replace(part, sub, f"{path}.{head}")
    return replace(obj, **{**top, **parts})


def paper_1994() -> SystemParams:
    """Table 1 of No & Cochran (1994), read faithfully; equatorial circular orbit of 6578 km, still air.

    The atmosphere, not specified by the paper, is the US Standard Atmosphere 1976.
    """
    return SystemParams(name="paper_1994 (Table 1)")


#: Output of :func:`tether_ocp.calibration.fit_table2` from Table 1 (rounded to 5 significant digits;
#: ``tests/test_calibration.py`` re-runs the fit and checks these against it; ``problems/paper_table2.py``
#: reports the fit and its residual). rho0 is the density at h0, the altitude of the paper's printed
#: equilibrium (x = -24.55 km, z = -98.73 km); H the local scale height; Cm_alpha the pitch stiffness
#: that Table 2's pitch row and pitch eigenvalue imply.
CALIBRATED_VALUES = {"rho0_kg_m3": 5.1625e-07, "H_m": 6059.3, "Cm_alpha": -0.039555}


def paper_equilibrium_altitude_m(orbit: OrbitParams | None = None) -> float:
    """Altitude of the paper's printed equilibrium (x = -24.55 km, z = -98.73 km) over the spherical Earth, m."""
    o = orbit or OrbitParams()
    return math.hypot(-24.55e3, o.radius - 98.73e3) - o.earth_radius


def calibrated_params(base: SystemParams, rho0: float, H: float, Cm_alpha: float, h0: float | None = None) -> SystemParams:
    """`base` with an exponential atmosphere (`rho0` at `h0`, scale height `H`) and the given `Cm_alpha`.

    Parameters
    ----------
    base : SystemParams
        The parameter set to modify.
    rho0 : float
        Density at `h0` (kg/m^3).
    H : float
        Scale height (m).
    Cm_alpha : float
        Pitch stiffness (1/rad).
    h0 : float, optional
        Reference altitude (m); defaults to the altitude of the paper's printed equilibrium for
        `base`'s orbit.

    Returns
    -------
    SystemParams
    """
    h0 = paper_equilibrium_altitude_m(base.orbit) if h0 is None else h0
    return replace(base, atmosphere=ExponentialAtmosphere(rho0, h0, H), aero=replace(base.aero, Cm_alpha=Cm_alpha))


def paper_1994_calibrated() -> SystemParams:
    """Table 1 with the inputs that reproduce Table 2 (see :data:`CALIBRATED_VALUES`).

    Differences from :func:`paper_1994`: an exponential atmosphere fitted at the vehicle's altitude
    (density 13 % above the US Standard Atmosphere 1976 there) and ``Cm_alpha = -0.0396`` instead of
    Table 1's -0.5. Everything else is Table 1.
    """
    v = CALIBRATED_VALUES
    return replace(calibrated_params(paper_1994(), v["rho0_kg_m3"], v["H_m"], v["Cm_alpha"]), name="paper_1994_calibrated (fit to Table 2)")
