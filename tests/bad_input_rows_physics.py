"""Bad-input rows of the physics entries (parameters, atmospheres, model, equilibrium, linearization) for
tests/test_bad_input.py. Every row is fast: models come from the cached ``n1()`` or are built once here."""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np

from bad_input_table import Row, n1
from tether_ocp import (AeroCoefficients, ExponentialAtmosphere, OrbitParams, ParameterError, ShapeError, SystemParams,
                        TetherParams, USStandardAtmosphere1976, VehicleParams, build_model, controllability,
                        find_equilibrium, initial_guess, linearize, modal_analysis, paper_1994, simulate_linear)
from tether_ocp.params import R_EARTH


def _orbit(altitude_m: float) -> SystemParams:
    p = paper_1994()
    return replace(p, orbit=replace(p.orbit, radius=R_EARTH + altitude_m))


@functools.cache
def _high_orbit():
    """(model, equilibrium) of the paper's system on a 1300 km orbit (the vehicle at ~1200 km, above USSA76's table)."""
    m = build_model(_orbit(1300e3), 1, tether_mass="none")
    return m, find_equilibrium(m)


@functools.cache
def _failed():
    """An unconverged equilibrium of the n = 1 model (one Newton iteration from a poor start)."""
    m = n1()[0]
    return find_equilibrium(m, max_iter=1, x0=np.r_[0.0, 0.5, 10.0, np.zeros(9)])


def _x(**changes) -> np.ndarray:
    x = n1()[1].x.copy()
    for name, value in changes.items():
        x[n1()[0].state_names.index(name)] = value
    return x


_T = np.linspace(0.0, 10.0, 11)

ROWS = [
    # --- SystemParams --------------------------------------------------------------------------------------
    Row("SystemParams", "switch given as 1 (a number, not a bool)", lambda: SystemParams(aerodynamics=1), ParameterError,
        r"`SystemParams\.aerodynamics` must be a bool"),
    Row("SystemParams", "switch given as a string", lambda: SystemParams(rotating_atmosphere="yes"), ParameterError,
        r"`SystemParams\.rotating_atmosphere` must be a bool"),
    Row("SystemParams", "part of the wrong type", lambda: SystemParams(vehicle=TetherParams()), ParameterError,
        r"`SystemParams\.vehicle` must be a VehicleParams"),
    Row("SystemParams", "atmosphere given as a string", lambda: SystemParams(atmosphere="USSA76"), ParameterError,
        r"`SystemParams\.atmosphere` must be a USStandardAtmosphere1976"),
    Row("SystemParams", "name not a string", lambda: SystemParams(name=None), ParameterError, r"`SystemParams\.name` must be a string"),
    Row("SystemParams", "tether reaching the Earth", lambda: SystemParams(tether=TetherParams(length=150e3)), ParameterError,
        "would reach the Earth"),
    # --- VehicleParams -------------------------------------------------------------------------------------
    Row("VehicleParams", "boolean mass (True is not 1 kg)", lambda: VehicleParams(mass=True), ParameterError,
        r"`VehicleParams\.mass` must be a positive finite number \(kg\); got True"),
    Row("VehicleParams", "NaN mass", lambda: VehicleParams(mass=math.nan), ParameterError, r"`VehicleParams\.mass`.*got nan"),
    Row("VehicleParams", "infinite inertia", lambda: VehicleParams(Izz=math.inf), ParameterError, r"`VehicleParams\.Izz`.*got inf"),
    Row("VehicleParams", "zero area", lambda: VehicleParams(S=0.0), ParameterError, r"`VehicleParams\.S` must be a positive"),
    Row("VehicleParams", "negative mass", lambda: VehicleParams(mass=-400.0), ParameterError, r"`VehicleParams\.mass` must be a positive"),
    Row("VehicleParams", "string chord", lambda: VehicleParams(c="2.29"), ParameterError, r"`VehicleParams\.c`.*of type str"),
    Row("VehicleParams", "inertias breaking the triangle inequality", lambda: VehicleParams(Ixx=1.0, Iyy=1.0, Izz=3.0),
        ParameterError, "triangle inequality"),
    # --- AeroCoefficients ----------------------------------------------------------------------------------
    Row("AeroCoefficients", "None coefficient", lambda: AeroCoefficients(Cm_alpha=None), ParameterError,
        r"`AeroCoefficients\.Cm_alpha` must be a finite number; got None"),
    Row("AeroCoefficients", "boolean coefficient", lambda: AeroCoefficients(Cn_r=False), ParameterError,
        r"`AeroCoefficients\.Cn_r`.*got False of type bool"),
    Row("AeroCoefficients", "NaN coefficient", lambda: AeroCoefficients(Cz_alpha=math.nan), ParameterError,
        r"`AeroCoefficients\.Cz_alpha`.*got nan"),
    Row("AeroCoefficients", "string coefficient", lambda: AeroCoefficients(CD="2.2"), ParameterError, r"`AeroCoefficients\.CD`"),
    Row("AeroCoefficients", "negative drag coefficient", lambda: AeroCoefficients(CD=-0.1), ParameterError,
        r"`AeroCoefficients\.CD` must be >= 0"),
    # --- TetherParams --------------------------------------------------------------------------------------
    Row("TetherParams", "zero length", lambda: TetherParams(length=0.0), ParameterError, r"`TetherParams\.length` must be a positive"),
    Row("TetherParams", "negative stiffness", lambda: TetherParams(EA=-1e4), ParameterError, r"`TetherParams\.EA` must be a positive"),
    Row("TetherParams", "negative linear density", lambda: TetherParams(linear_density=-1e-3), ParameterError,
        r"`TetherParams\.linear_density` must be a non-negative"),
    Row("TetherParams", "boolean diameter", lambda: TetherParams(diameter=True), ParameterError, r"`TetherParams\.diameter`.*bool"),
    Row("TetherParams", "infinite length", lambda: TetherParams(length=math.inf), ParameterError, r"`TetherParams\.length`.*inf"),
    Row("TetherParams", "None drag coefficient", lambda: TetherParams(drag_coefficient=None), ParameterError,
        r"`TetherParams\.drag_coefficient`.*None"),
    # --- OrbitParams ---------------------------------------------------------------------------------------
    Row("OrbitParams", "radius inside the Earth", lambda: OrbitParams(radius=6000e3), ParameterError, r"`OrbitParams\.radius` must exceed"),
    Row("OrbitParams", "NaN radius", lambda: OrbitParams(radius=math.nan), ParameterError, r"`OrbitParams\.radius`.*nan"),
    Row("OrbitParams", "inclination out of [0, pi]", lambda: OrbitParams(inclination=4.0), ParameterError, r"inclination` must lie in"),
    Row("OrbitParams", "string inclination", lambda: OrbitParams(inclination="0"), ParameterError, r"`OrbitParams\.inclination`.*str"),
    Row("OrbitParams", "boolean argument of latitude", lambda: OrbitParams(arg_latitude0=True), ParameterError,
        r"`OrbitParams\.arg_latitude0`.*bool"),
    Row("OrbitParams", "negative Earth rotation rate", lambda: OrbitParams(earth_rotation_rate=-1.0), ParameterError,
        "earth_rotation_rate"),
    Row("OrbitParams", "zero mu", lambda: OrbitParams(mu=0.0), ParameterError, r"`OrbitParams\.mu` must be a positive"),
    # --- atmospheres ---------------------------------------------------------------------------------------
    Row("USStandardAtmosphere1976", "zero density scale", lambda: USStandardAtmosphere1976(0.0), ParameterError,
        r"`USStandardAtmosphere1976\.density_scale` must be a positive"),
    Row("USStandardAtmosphere1976", "NaN density scale", lambda: USStandardAtmosphere1976(math.nan), ParameterError, "density_scale"),
    Row("USStandardAtmosphere1976", "boolean density scale", lambda: USStandardAtmosphere1976(True), ParameterError,
        r"density_scale.*bool"),
    Row("USStandardAtmosphere1976", "string density scale", lambda: USStandardAtmosphere1976("1"), ParameterError, "density_scale"),
    Row("ExponentialAtmosphere", "negative rho0", lambda: ExponentialAtmosphere(-1.0, 1e5, 6e3), ParameterError,
        r"`ExponentialAtmosphere\.rho0` must be a positive"),
    Row("ExponentialAtmosphere", "zero scale height", lambda: ExponentialAtmosphere(1e-7, 1e5, 0.0), ParameterError, "scale height"),
    Row("ExponentialAtmosphere", "infinite h0", lambda: ExponentialAtmosphere(1e-7, math.inf, 6e3), ParameterError,
        r"`ExponentialAtmosphere\.h0`"),
    Row("ExponentialAtmosphere", "None rho0", lambda: ExponentialAtmosphere(None, 1e5, 6e3), ParameterError, r"rho0.*None"),
    Row("ExponentialAtmosphere", "boolean scale height", lambda: ExponentialAtmosphere(1e-7, 1e5, True), ParameterError,
        r"scale height.*bool"),
    # --- build_model ---------------------------------------------------------------------------------------
    Row("build_model", "n_segments as a string", lambda: build_model(paper_1994(), "3"), ParameterError, "`n_segments` must be an integer"),
    Row("build_model", "n_segments as a float", lambda: build_model(paper_1994(), 2.0), ParameterError, "`n_segments` must be an integer"),
    Row("build_model", "n_segments as a bool", lambda: build_model(paper_1994(), True), ParameterError, "`n_segments` must be an integer"),
    Row("build_model", "zero segments", lambda: build_model(paper_1994(), 0), ParameterError, r"`n_segments` must be an integer >= 1"),
    Row("build_model", "params not a SystemParams", lambda: build_model({"mass": 400}), ParameterError, "`params` must be a SystemParams"),
    Row("build_model", "unknown control", lambda: build_model(paper_1994(), 1, "jets"), ParameterError, "`control` must be one of"),
    Row("build_model", "massless tether with inner nodes", lambda: build_model(paper_1994(), 3, tether_mass="none"), ParameterError,
        r"`tether_mass`='none' leaves the inner nodes m_2\.\.m_3 without mass.*'lumped'.*n_segments=1"),
    Row("build_model", "zero smoothing width", lambda: build_model(paper_1994(), 1, tension_law="smooth", smooth_width=0.0),
        ParameterError, "`smooth_width` must be a positive"),
    Row("build_model", "tether_drag as a string", lambda: build_model(paper_1994(), 1, tether_drag="yes"), ParameterError,
        r"`tether_drag` must be a bool \(True or False\); got 'yes'"),
    Row("build_model", "tether_drag as an integer", lambda: build_model(paper_1994(), 1, tether_drag=1), ParameterError,
        r"`tether_drag` must be a bool \(True or False\); got 1 of type int"),
    Row("build_model", "drag on a massless tether with inner nodes", lambda: build_model(paper_1994(), 2, tether_mass="none", tether_drag=True),
        ParameterError, r"`tether_mass`='none' leaves the inner nodes m_2\.\.m_2 without mass"),
    Row("build_model", "unknown tether mass model", lambda: build_model(paper_1994(), 1, tether_mass="massive"), ParameterError,
        r"`tether_mass` must be one of"),
    Row("build_model", "lumped tether without density",
        lambda: build_model(replace(paper_1994(), tether=TetherParams(linear_density=0.0)), 2), ParameterError, "linear_density"),
    Row("TetherModel", "check_state: NaN state", lambda: n1()[0].check_state(_x(theta_1=math.nan)), ParameterError,
        r"`x` must be finite; state `theta_1` \(index 1\) is nan"),
    Row("TetherModel", "check_state: string state", lambda: n1()[0].check_state("x"), ParameterError, r"`x` must be a real array"),
    Row("TetherModel", "check_input: None inside the input", lambda: n1()[0].check_input([0.0, None, 0.0]), ParameterError,
        r"`u` must be finite; input `delta_r`"),
    # --- find_equilibrium ----------------------------------------------------------------------------------
    Row("find_equilibrium", "orbit of 1300 km: the vehicle above the atmosphere's table", lambda: _high_orbit()[1], None,
        r"altitude 1198\.\d+ km is outside the range 0-1000 km of the atmosphere model"),
    Row("find_equilibrium", "model not a TetherModel", lambda: find_equilibrium("model"), ParameterError, "`model` must be a TetherModel"),
    Row("find_equilibrium", "NaN starting state", lambda: find_equilibrium(n1()[0], x0=_x(phi_1=math.nan)), ParameterError,
        r"`x` must be finite; state `phi_1`"),
    Row("find_equilibrium", "starting state of the wrong shape", lambda: find_equilibrium(n1()[0], x0=np.zeros(5)), ParameterError,
        r"`x` must have shape \(12,\)"),
    Row("find_equilibrium", "control of the wrong shape", lambda: find_equilibrium(n1()[0], u=np.zeros(6)), ParameterError,
        r"`u` must have shape \(3,\)"),
    Row("find_equilibrium", "boolean tolerance", lambda: find_equilibrium(n1()[0], tol=True), ParameterError, "`tol` must be a positive"),
    Row("find_equilibrium", "string time", lambda: find_equilibrium(n1()[0], t="0"), ParameterError, "`t` must be a finite number"),
    Row("find_equilibrium", "held value NaN", lambda: find_equilibrium(n1()[0], held={"theta_1": math.nan}), ParameterError,
        r"`held\['theta_1'\]` must be a finite number"),
    Row("find_equilibrium", "held not a mapping", lambda: find_equilibrium(n1()[0], held="theta_1"), ParameterError,
        "`held` must be a mapping"),
    Row("find_equilibrium", "held velocity", lambda: find_equilibrium(n1()[0], held={"v1_1": 0.0}), ParameterError,
        "`held` may name only positional states"),
    Row("find_equilibrium", "unknown controls mode", lambda: find_equilibrium(n1()[0], controls="auto"), ParameterError,
        "`controls` must be one of"),
    Row("find_equilibrium", "zero iterations", lambda: find_equilibrium(n1()[0], max_iter=0), ParameterError, "`max_iter` must be an integer"),
    Row("find_equilibrium", "too few iterations (a result, not a traceback)", lambda: _failed(), None, "no convergence in 1 iterations"),
    Row("initial_guess", "model not a TetherModel", lambda: initial_guess(paper_1994()), ParameterError, "`model` must be a TetherModel"),
    # --- linearize -----------------------------------------------------------------------------------------
    Row("linearize", "a failed equilibrium", lambda: linearize(n1()[0], _failed()), ParameterError,
        r"`equilibrium` did not succeed \(status 'max_iterations'.*allow_unconverged=True"),
    Row("linearize", "the unphysical 1300 km equilibrium", lambda: linearize(*_high_orbit()), ParameterError,
        r"`equilibrium` did not succeed \(status 'unphysical'.*outside the range 0-1000 km"),
    Row("linearize", "NaN operating state", lambda: linearize(n1()[0], _x(eps_1=math.nan)), ParameterError,
        r"`x` must be finite; state `eps_1`"),
    Row("linearize", "infinite operating control", lambda: linearize(n1()[0], _x(), [math.inf, 0.0, 0.0]), ParameterError,
        r"`u` must be finite; input `delta_e`"),
    Row("linearize", "operating state of the wrong shape", lambda: linearize(n1()[0], np.zeros(18)), ParameterError,
        r"`x` must have shape \(12,\)"),
    Row("linearize", "string operating point", lambda: linearize(n1()[0], "equilibrium"), ParameterError, r"`x` must be a real array"),
    Row("linearize", "model not a TetherModel", lambda: linearize(n1()[1], n1()[1]), ParameterError, "`model` must be a TetherModel"),
    Row("linearize", "allow_unconverged as 1", lambda: linearize(n1()[0], _failed(), allow_unconverged=1), ParameterError,
        "`allow_unconverged` must be a bool"),
    Row("linearize", "NaN time", lambda: linearize(n1()[0], n1()[1], t=math.nan), ParameterError, "`t` must be a finite number"),
    # --- modal_analysis, controllability, simulate_linear ---------------------------------------------------
    Row("modal_analysis", "an Equilibrium instead of a LinearSystem", lambda: modal_analysis(n1()[1]), ParameterError,
        "`lin` must be a LinearSystem"),
    Row("modal_analysis", "a matrix instead of a LinearSystem", lambda: modal_analysis(np.eye(12)), ParameterError,
        "`lin` must be a LinearSystem"),
    Row("LinearSystem", "NaN in A", lambda: replace(n1()[2], A=np.full((12, 12), math.nan)), ParameterError, r"`A` must be finite"),
    Row("controllability", "negative weak_tol", lambda: controllability(n1()[2], weak_tol=-1.0), ParameterError,
        "`weak_tol` must be a positive"),
    Row("controllability", "boolean weak_tol", lambda: controllability(n1()[2], weak_tol=True), ParameterError, r"`weak_tol`.*bool"),
    Row("controllability", "not a LinearSystem", lambda: controllability("lin"), ParameterError, "`lin` must be a LinearSystem"),
    Row("simulate_linear", "NaN initial deviation", lambda: simulate_linear(n1()[2], np.full(12, math.nan), _T), ParameterError,
        r"`dx0` must be finite"),
    Row("simulate_linear", "initial deviation of the wrong shape", lambda: simulate_linear(n1()[2], np.zeros(5), _T), ShapeError,
        r"`dx0` must have shape \(12,\)"),
    Row("simulate_linear", "input deviation of the wrong shape", lambda: simulate_linear(n1()[2], np.zeros(12), _T, np.zeros(6)),
        ShapeError, r"`du` must have shape \(3,\)"),
    Row("simulate_linear", "non-uniform time grid", lambda: simulate_linear(n1()[2], np.zeros(12), np.array([0.0, 1.0, 3.0])),
        ParameterError, "`t` must be a uniform increasing grid starting at 0"),
    Row("simulate_linear", "time grid as a string", lambda: simulate_linear(n1()[2], np.zeros(12), "0:10"), ParameterError,
        r"`t` must be a real array"),
    Row("simulate_linear", "NaN in the time grid", lambda: simulate_linear(n1()[2], np.zeros(12), np.array([0.0, math.nan])),
        ParameterError, r"`t` must be finite"),
    Row("simulate_linear", "not a LinearSystem", lambda: simulate_linear(n1()[1], np.zeros(12), _T), ParameterError,
        "`lin` must be a LinearSystem"),
]
