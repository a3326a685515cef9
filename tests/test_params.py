"""Parameter validation: one test per documented rule; the errors name the field, the rule and the value."""

import dataclasses
import math
from dataclasses import replace

import numpy as np
import pytest

from tether_ocp import (
    AeroCoefficients,
    ExponentialAtmosphere,
    OrbitParams,
    ParameterError,
    SystemParams,
    TetherParams,
    USStandardAtmosphere1976,
    VehicleParams,
    build_model,
    paper_1994,
)


def test_paper_preset_is_table_1():
    p = paper_1994()
    assert (p.vehicle.mass, p.vehicle.Ixx, p.vehicle.Iyy, p.vehicle.Izz) == (400.0, 17.4, 87.0, 97.5)
    assert (p.vehicle.S, p.vehicle.c, p.vehicle.b) == (1.3, 2.29, 1.13)
    assert (p.tether.length, p.tether.EA) == (100e3, 1e4)
    assert p.orbit.radius == 6578e3 and p.orbit.inclination == 0.0
    assert p.aero.CD == 2.2 and p.aero.Cn_r == -1.4 and p.aero.Cm_alpha == -0.5
    assert p.orbit.mu == 3.986004418e14 and p.orbit.earth_radius == 6378.137e3


@pytest.mark.parametrize("field", ["mass", "Ixx", "Iyy", "Izz", "S", "c", "b"])
def test_vehicle_positive(field):
    with pytest.raises(ParameterError, match=rf"VehicleParams\.{field}` must be a positive finite number.*-1"):
        VehicleParams(**{field: -1.0})


def test_vehicle_nan_rejected():
    with pytest.raises(ParameterError, match="mass"):
        VehicleParams(mass=math.nan)


def test_inertia_triangle_inequality():
    with pytest.raises(ParameterError, match=r"Izz.*triangle inequality"):
        VehicleParams(Ixx=1.0, Iyy=1.0, Izz=3.0)


def test_drag_coefficient_nonnegative():
    with pytest.raises(ParameterError, match=r"CD` must be >= 0"):
        AeroCoefficients(CD=-0.1)


@pytest.mark.parametrize("field", ["length", "EA"])
def test_tether_positive(field):
    with pytest.raises(ParameterError, match=rf"TetherParams\.{field}"):
        TetherParams(**{field: 0.0})


@pytest.mark.parametrize("field", ["linear_density", "diameter", "drag_coefficient"])
def test_tether_nonnegative(field):
    with pytest.raises(ParameterError, match=rf"TetherParams\.{field}` must be a non-negative finite number"):
        TetherParams(**{field: -1e-3})


def test_orbit_above_earth():
    with pytest.raises(ParameterError, match=r"radius` must exceed"):
        OrbitParams(radius=6000e3)


def test_orbit_inclination_range():
    with pytest.raises(ParameterError, match=r"inclination` must lie in \[0, pi\]"):
        OrbitParams(inclination=4.0)


def test_earth_rotation_nonnegative():
    with pytest.raises(ParameterError, match="earth_rotation_rate"):
        OrbitParams(earth_rotation_rate=-1.0)


def test_tether_too_long_for_orbit():
    with pytest.raises(ParameterError, match="would reach the Earth"):
        SystemParams(tether=TetherParams(length=150e3))


def test_atmosphere_type():
    with pytest.raises(ParameterError, match="atmosphere"):
        SystemParams(atmosphere="USSA76")


def test_part_types():
    with pytest.raises(ParameterError, match=r"SystemParams\.vehicle` must be a VehicleParams"):
        SystemParams(vehicle=paper_1994().tether)


def test_bool_switches():
    with pytest.raises(ParameterError, match="rotating_atmosphere"):
        SystemParams(rotating_atmosphere="yes")


@pytest.mark.parametrize("kw, match", [({"rho0": -1.0, "h0": 1e5, "H": 6e3}, "rho0"), ({"rho0": 1e-7, "h0": 1e5, "H": 0.0}, "scale height"),
                                       ({"rho0": 1e-7, "h0": math.inf, "H": 6e3}, "h0")])
def test_exponential_atmosphere_validation(kw, match):
    with pytest.raises(ParameterError, match=match):
        ExponentialAtmosphere(**kw)


def test_density_scale_validation():
    with pytest.raises(ParameterError, match="density_scale"):
        USStandardAtmosphere1976(density_scale=0.0)


def test_replace_revalidates():
    with pytest.raises(ParameterError, match="mass"):
        replace(paper_1994().vehicle, mass=0.0)


@pytest.mark.parametrize("n", [0, -2, 1.5, True])
def test_n_segments_rule(n):
    with pytest.raises(ParameterError, match="n_segments` must be an integer >= 1"):
        build_model(paper_1994(), n)


def test_control_kind_rule():
    with pytest.raises(ParameterError, match=r"`control` must be one of 'aero', 'thrust'; got 'jets'"):
        build_model(paper_1994(), 1, "jets")


def test_tension_law_rule():
    with pytest.raises(ParameterError, match="tension_law"):
        build_model(paper_1994(), 1, tension_law="soft")


def test_tether_mass_rule():
    with pytest.raises(ParameterError, match="tether_mass"):
        build_model(paper_1994(), 1, tether_mass="heavy")


def test_lumped_mass_needs_density():
    p = replace(paper_1994(), tether=replace(paper_1994().tether, linear_density=0.0))
    with pytest.raises(ParameterError, match="linear_density` must be > 0"):
        build_model(p, 3)


def test_params_must_be_system_params():
    with pytest.raises(ParameterError, match="`params` must be a SystemParams"):
        build_model({"mass": 400}, 1)


NUMERIC_FIELDS = [(cls, f.name) for cls in (VehicleParams, AeroCoefficients, TetherParams, OrbitParams)
                  for f in dataclasses.fields(cls)] + [(USStandardAtmosphere1976, "density_scale")]


def _build(cls, **kw):
    if cls is ExponentialAtmosphere:
        return cls(**{"rho0": 1e-7, "h0": 1e5, "H": 6e3, **kw})
    return cls(**kw)


@pytest.mark.parametrize("cls, name", NUMERIC_FIELDS + [(ExponentialAtmosphere, n) for n in ("rho0", "h0", "H")],
                         ids=lambda v: v if isinstance(v, str) else v.__name__)
@pytest.mark.parametrize("bad", [True, None, "1.0", math.nan, math.inf, [1.0]], ids=["bool", "None", "str", "nan", "inf", "list"])
def test_every_numeric_field_is_a_finite_real_number(cls, name, bad):
    with pytest.raises(ParameterError, match=rf"`{cls.__name__}\.{name}[` ].*must be a"):
        _build(cls, **{name: bad})


def test_true_is_not_one_kilogram():
    with pytest.raises(ParameterError, match=r"`VehicleParams\.mass` must be a positive finite number \(kg\); got True of type bool"):
        VehicleParams(mass=True)
    with pytest.raises(ParameterError, match=r"`AeroCoefficients\.Cm_alpha` must be a finite number; got None"):
        AeroCoefficients(Cm_alpha=None)


def test_valid_numbers_are_kept_as_given():
    # validation does not convert (a valid input computes exactly as before)
    v = VehicleParams(mass=np.int64(400), Ixx=np.float64(17.4))
    assert type(v.mass) is np.int64 and type(v.Ixx) is np.float64
    assert ExponentialAtmosphere(1e-7, 100_000, 6000).h0 == 100_000


@pytest.mark.parametrize("name", ["rotating_atmosphere", "aerodynamics"])
@pytest.mark.parametrize("bad", [1, 0, "True", None])
def test_switches_are_real_bools(name, bad):
    with pytest.raises(ParameterError, match=rf"`SystemParams\.{name}` must be a bool"):
        SystemParams(**{name: bad})
    assert SystemParams(**{name: np.bool_(True)}).aerodynamics in (True, np.bool_(True))


def test_system_name_is_a_string():
    with pytest.raises(ParameterError, match=r"`SystemParams\.name` must be a string"):
        SystemParams(name=None)


@pytest.mark.parametrize("n", ["3", None, 2.0, [1]])
def test_n_segments_of_other_types(n):
    with pytest.raises(ParameterError, match="`n_segments` must be an integer"):
        build_model(paper_1994(), n)


def test_massless_tether_needs_one_segment():
    with pytest.raises(ParameterError, match=r"`tether_mass`='none' leaves the inner nodes m_2\.\.m_3 without mass.*'lumped'.*n_segments=1"):
        build_model(paper_1994(), 3, tether_mass="none")
    assert build_model(paper_1994(), 1, tether_mass="none").n_segments == 1
