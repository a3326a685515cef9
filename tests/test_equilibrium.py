"""Equilibrium and trim: residuals, the paper's equilibrium, robustness in n, failure as a result."""

import numpy as np
import pytest

from tether_ocp import ParameterError, build_model, find_equilibrium, paper_1994, paper_1994_calibrated
from tether_ocp.calibration import equilibrium_report

from conftest import model_and_equilibrium


def test_station_keeping_equilibrium_residual_n1():
    m, eq = model_and_equilibrium(1, "aero")
    assert eq.success and eq.status == "converged"
    assert eq.residual <= 1e-10  # SI units (m/s^2, rad/s^2), the requirement
    assert np.all(eq.x[m.nx // 2:] == 0.0)  # velocities and rates are zero by construction


def test_faithful_equilibrium_against_the_paper():
    # No & Cochran (1994), maneuver section: x = -24.55 km, z = -98.73 km. Faithful Table 1 + USSA76:
    # the stretch is set by the gravity-gradient tension and matches to 0.1 %; the trailing angle is set
    # by drag, i.e. by the unspecified atmosphere (USSA76 gives 5 % less drag): within 1 degree.
    m, eq = model_and_equilibrium(1, "aero")
    rep = equilibrium_report(m, eq)
    L_paper = np.hypot(24.55, 98.73)
    assert rep["stretch_km"] == pytest.approx(L_paper - 100.0, rel=1e-3)
    assert rep["theta1_deg"] == pytest.approx(np.degrees(np.arctan2(24.55, 98.73)), abs=1.0)
    assert rep["tension_N"] == pytest.approx(1e4 * rep["stretch_km"] / 100.0, rel=1e-12)


def test_calibrated_equilibrium_against_the_paper():
    m = build_model(paper_1994_calibrated(), 1, tether_mass="none")  # the paper's massless tether
    eq = find_equilibrium(m)
    rep = equilibrium_report(m, eq)
    assert rep["x_km"] == pytest.approx(-24.55, rel=0.015) and rep["z_km"] == pytest.approx(-98.73, rel=1e-3)


@pytest.mark.parametrize("n", [1, 2, 5, 10, 20, 50])
def test_default_guess_converges_for_any_n(n):
    m = build_model(paper_1994(), n)
    eq = find_equilibrium(m)
    assert eq.success, eq.message
    assert eq.residual <= 1e-9
    # physically sensible: every segment taut, tensions growing toward the main satellite
    T = m.evaluate_outputs(eq.x)["tensions"]
    assert np.all(T > 0) and np.all(np.diff(T) >= 0)


@pytest.mark.parametrize("control", ["aero", "thrust"])
def test_trim_with_held_states_and_free_controls(control):
    m, eq = model_and_equilibrium(1, control)
    target = {"theta_1": eq.x[m.idx_theta(1)] + np.radians(1.0), "phi_1": np.radians(1.0)}
    trim = find_equilibrium(m, held=target, controls="free", x0=eq.x)
    assert trim.success, trim.message
    assert trim.residual <= 1e-9
    assert trim.x[m.idx_theta(1)] == target["theta_1"] and trim.x[m.idx_phi(1)] == target["phi_1"]
    assert np.linalg.norm(trim.u) > 0  # a tether held off its natural equilibrium needs a steady control
    # and the trim is a true equilibrium of the full model
    assert np.max(np.abs(m.rhs(trim.x, trim.u))) <= 1e-9


def test_failure_is_a_result_not_a_traceback():
    m = build_model(paper_1994(), 5)
    bad = find_equilibrium(m, max_iter=1)
    assert not bad.success and bad.status == "max_iterations" and "no convergence" in bad.message
    far = np.zeros(m.nx)
    far[m.idx_eps_all] = -1e4  # every segment slack: no tension, the Jacobian is rank-deficient
    res = find_equilibrium(m, x0=far, max_iter=5)
    assert not res.success and res.status in ("line_search_failed", "max_iterations", "singular")


def test_bad_arguments():
    m, _ = model_and_equilibrium(1, "aero")
    with pytest.raises(ParameterError, match="`held` may name only positional states"):
        find_equilibrium(m, held={"v1_1": 0.0})
    with pytest.raises(ParameterError, match="`controls` must be one of 'fixed', 'free'"):
        find_equilibrium(m, controls="auto")
    with pytest.raises(ParameterError, match="`model` must be a TetherModel"):
        find_equilibrium("model")
    with pytest.raises(ParameterError, match=r"`u` must have shape \(3,\)"):
        find_equilibrium(m, u=np.zeros(6))


def _orbit_at(altitude_m, **tether):
    from dataclasses import replace

    from tether_ocp.params import R_EARTH

    p = paper_1994()
    return replace(p, orbit=replace(p.orbit, radius=R_EARTH + altitude_m), tether=replace(p.tether, **tether))


def test_orbit_above_the_atmosphere_table_is_unphysical():
    m = build_model(_orbit_at(1300e3), 1, tether_mass="none")
    eq = find_equilibrium(m)
    assert not eq.success and eq.status == "unphysical"
    assert "altitude 1198.9" in eq.message and "outside the range 0-1000 km" in eq.message
    assert eq.residual < 1e-9 and 0 < eq.x[m.idx_eps(1)] < 2e3  # a sane root (the tail), not 7,245 km


def test_overstretched_tether_is_unphysical():
    m = build_model(_orbit_at(60e3, length=30e3), 1, tether_mass="none")  # the vehicle at ~30 km: dense air, enormous drag
    eq = find_equilibrium(m)
    assert not eq.success and eq.status == "unphysical"
    assert "segment 1 is stretched by" in eq.message and "more than 10 %" in eq.message


def test_slack_root_is_unphysical():
    from tether_ocp.equilibrium import _unphysical

    m = build_model(paper_1994(), 3)
    eq = find_equilibrium(m)
    x = eq.x.copy()
    x[m.idx_eps(2)] = -1.0
    assert _unphysical(m, x, eq.u, 0.0) == ["segment 2 is slack (eps_2 = -1 m <= 0)"]


def test_physical_checks_do_not_touch_valid_results():
    m, eq = model_and_equilibrium(1, "aero")
    assert eq.success and eq.status == "converged" and eq.message.startswith("converged in")
    from tether_ocp.equilibrium import _unphysical

    assert _unphysical(m, eq.x, eq.u, 0.0) == []
    x = eq.x.copy()
    x[m.idx_eps(1)] = 0.2 * m.sigma[0]
    assert "more than 10 %" in _unphysical(m, x, eq.u, 0.0)[0]
    assert _unphysical(m, np.full(m.nx, np.nan), eq.u, 0.0) == ["the state or control is not finite"]


@pytest.mark.parametrize("kw, match", [({"x0": "start"}, r"`x` must be a real array"),
                                       ({"x0": np.full(12, np.nan)}, r"`x` must be finite; state `phi_1`"),
                                       ({"u": [0.0, np.nan, 0.0]}, r"`u` must be finite; input `delta_r`"),
                                       ({"tol": True}, "`tol` must be a positive finite number"),
                                       ({"held": {"theta_1": "0.2"}}, r"`held\['theta_1'\]` must be a finite number")])
def test_bad_arguments_are_named(kw, match):
    m, _ = model_and_equilibrium(1, "aero")
    with pytest.raises(ParameterError, match=match):
        find_equilibrium(m, **kw)
