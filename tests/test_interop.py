"""Interop and habits (issue 16): python-control round trip, lqr on a LinearSystem, mode measures as control.damp,
distinct lateral mode names, model.state from named quantities, params.replace, short reprs, the control-set word,
and the matplotlib backend left alone by ``import tether_ocp.plotting``."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import control  # python-control: in the `test` extra, so `make test` installs it
import numpy as np
import pytest

from conftest import model_and_equilibrium
from tether_ocp import LinearSystem, ParameterError, build_model, linearize, lqr, modal_analysis, paper_1994
from tether_ocp.paper_data import PAPER_IMPULSE, paper_perturbed_state


@pytest.fixture(scope="module")
def n1():
    m, eq = model_and_equilibrium(1, "aero")
    return m, eq, linearize(m, eq)


# -- python-control ----------------------------------------------------------------------------------
def test_to_control_round_trip_is_exact(n1):
    m, _, lin = n1
    sys_ = lin.to_control()
    assert isinstance(sys_, control.StateSpace) and sys_.dt == 0
    assert tuple(sys_.state_labels) == m.state_names and tuple(sys_.input_labels) == m.input_names
    assert tuple(sys_.output_labels) == m.state_names
    np.testing.assert_array_equal(sys_.C, np.eye(12))
    np.testing.assert_array_equal(sys_.D, np.zeros((12, 3)))
    back = LinearSystem.from_control(sys_, lin.x_eq, lin.u_eq, state_units=lin.state_units, input_units=lin.input_units)
    for field in ("A", "B", "x_eq", "u_eq"):
        np.testing.assert_array_equal(getattr(back, field), getattr(lin, field))
    assert (back.state_names, back.input_names, back.state_units) == (lin.state_names, lin.input_names, lin.state_units)


def test_to_control_picks_outputs_by_name(n1):
    _, _, lin = n1
    sys_ = lin.to_control(outputs=["theta_1", "q"])
    assert tuple(sys_.output_labels) == ("theta_1", "q")
    x = np.arange(1.0, 13.0)
    np.testing.assert_array_equal(sys_.C @ x, [x[1], x[10]])  # theta_1 is state 2, q state 11 (Eq. 9 order)
    np.testing.assert_array_equal(sys_.D, np.zeros((2, 3)))
    with pytest.raises(ParameterError, match=r"`outputs` must be distinct state names"):
        lin.to_control(outputs=["theta_1", "nope"])
    with pytest.raises(ParameterError, match=r"`outputs` must be distinct state names"):
        lin.to_control(outputs=["q", "q"])


def test_from_control_refuses_discrete_and_non_state_space():
    with pytest.raises(ParameterError, match=r"continuous-time"):
        LinearSystem.from_control(control.ss([[0.5]], [[1.0]], [[1.0]], 0, dt=0.1))
    with pytest.raises(ParameterError, match=r"control.StateSpace"):
        LinearSystem.from_control(control.tf([1.0], [1.0, 1.0]))


def test_python_control_missing_gives_install_hint(n1, monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)  # `import control` now raises ImportError
    with pytest.raises(ImportError, match=r"pip install 'tether_ocp\[control\]'"):
        n1[2].to_control()


def test_lqr_of_linear_system_equals_lqr_of_matrices(n1):
    _, _, lin = n1
    Q, R = np.diag(1.0 / lin.normalization**2), np.eye(3)
    N = 1e-3 * np.ones((12, 3))
    ref, ref_n = lqr(lin.A, lin.B, Q, R), lqr(lin.A, lin.B, Q, R, N)
    for got in (lqr(lin, Q, R), lqr(lin, Q=Q, R=R), lqr(lin, Q, R=R), lqr(lin.to_control(), Q, R)):
        np.testing.assert_array_equal(got.K, ref.K)
        np.testing.assert_array_equal(got.S, ref.S)
    for got in (lqr(lin, Q, R, N), lqr(lin, Q, R, N=N)):
        np.testing.assert_array_equal(got.K, ref_n.K)
    # and python-control's own lqr on the exported system agrees (its CARE solver: ~1e-6 relative on this
    # badly scaled 12-state problem, whose S spans 1e-3..1e12)
    K, _, _ = control.lqr(lin.to_control(), Q, R)
    assert np.max(np.abs(K - ref.K)) / np.max(np.abs(ref.K)) < 1e-5
    with pytest.raises(ParameterError, match=r"`R` is required"):
        lqr(lin, Q)


def test_mode_measures_agree_with_control_damp(n1):
    _, _, lin = n1
    modes = modal_analysis(lin)
    wn, zeta, poles = control.damp(lin.to_control(), doprint=False)
    for md in modes:
        k = int(np.argmin(np.abs(poles - md.eigenvalue)))
        assert abs(poles[k] - md.eigenvalue) < 1e-9 * abs(md.eigenvalue)  # same eigenvalue (LAPACK, two calls)
        assert md.natural_frequency == pytest.approx(wn[k], rel=1e-9)
        assert md.damping_ratio == pytest.approx(zeta[k], rel=1e-6, abs=1e-12)
        if md.eigenvalue.imag:
            assert md.period == pytest.approx(2 * np.pi / abs(md.eigenvalue.imag), rel=1e-15)
        else:
            assert md.period == np.inf and abs(md.damping_ratio) == pytest.approx(1.0)
        assert md.time_constant == pytest.approx(-1.0 / md.eigenvalue.real, rel=1e-15)
    # the pitch mode: the 18 s oscillation of DESIGN.md, lightly damped
    pitch = next(md for md in modes if md.name == "pitch")
    assert 17.0 < pitch.period < 19.0 and 0 < pitch.damping_ratio < 0.1


# -- mode names -------------------------------------------------------------------------------------------
def test_lateral_roots_have_distinct_names_and_keep_their_label(n1):
    _, _, lin = n1
    modes = modal_analysis(lin)
    lateral = {md.name: md for md in modes if md.label == "lateral (roll-yaw)"}  # the label result files key on
    assert set(lateral) == {"lateral roll drift", "lateral roll subsidence", "lateral yaw oscillation"}
    # roll drift: the slow real root (paper: 1.6366e-5), roll angle; subsidence: the fast real root, roll rate
    assert lateral["lateral roll drift"].eigenvalue.imag == 0 and abs(lateral["lateral roll drift"].eigenvalue) < 1e-4
    assert lateral["lateral roll subsidence"].eigenvalue.imag == 0 and lateral["lateral roll subsidence"].eigenvalue.real < -0.1
    assert lateral["lateral yaw oscillation"].eigenvalue.imag > 0.1
    assert len({md.name for md in modes}) == len(modes)
    assert all(md.name == md.label for md in modes if md.label != "lateral (roll-yaw)")


def test_mode_names_unique_for_five_segments():
    m, eq = model_and_equilibrium(5, "aero")
    names = [md.name for md in modal_analysis(linearize(m, eq))]
    assert len(set(names)) == len(names)
    assert {"lateral roll drift", "lateral roll subsidence", "lateral yaw oscillation"} <= set(names)


# -- model.state ---------------------------------------------------------------------------------------
def test_state_reproduces_the_paper_impulse_and_the_kinematics(n1):
    m, eq, _ = n1
    x0 = m.state(eq, theta_1_dot=1e-4, phi_1_dot=1e-4, q=0.01, r=0.01)
    np.testing.assert_array_equal(x0, paper_perturbed_state(m, eq.x))
    xdot = m.rhs(x0, eq.u)  # the kinematic rows give back the requested angle rates exactly (to rounding)
    assert xdot[m.idx_theta(1)] == pytest.approx(PAPER_IMPULSE["theta1_dot"], rel=1e-12)
    assert xdot[m.idx_phi(1)] == pytest.approx(PAPER_IMPULSE["phi1_dot"], rel=1e-12)
    assert np.array_equal(m.state(eq), eq.x)


def test_state_is_additive_and_rates_follow_the_new_geometry():
    m, eq = model_and_equilibrium(3, "aero")
    x = m.state(eq, theta_2=0.01, eps_1=2.0, Theta=-0.02, theta_2_dot=3e-4, eps_3_dot=0.5, p=1e-3)
    assert x[m.idx_theta(2)] == eq.x[m.idx_theta(2)] + 0.01 and x[m.idx_eps(1)] == eq.x[m.idx_eps(1)] + 2.0
    xdot = m.rhs(x, eq.u)
    assert xdot[m.idx_theta(2)] == pytest.approx(3e-4, rel=1e-12) and xdot[m.idx_eps(3)] == pytest.approx(0.5, rel=1e-12)
    # a rate change is added to the base's rate: twice 1e-4 from the impulse state is 2e-4
    x1 = m.state(eq, phi_1_dot=1e-4)
    assert m.rhs(m.state(x1, phi_1_dot=1e-4), eq.u)[m.idx_phi(1)] == pytest.approx(2e-4, rel=1e-12)
    # without a base the values are absolute
    z = m.state(theta_1=0.2, q=0.01)
    assert z[m.idx_theta(1)] == 0.2 and z[m.idx_rates.start + 1] == 0.01 and np.count_nonzero(z) == 2


def test_state_uses_the_model_kinematics_also_for_the_printed_eq5():
    # theta_kinematics="paper_eq5" divides by cos(theta) instead of cos(phi): the rate must still come out as asked
    m = build_model(paper_1994(), 1, theta_kinematics="paper_eq5")
    x = m.state(theta_1=0.4, phi_1=0.1, eps_1=1000.0, theta_1_dot=2e-4, phi_1_dot=-1e-4)
    xdot = m.rhs(x)
    assert xdot[m.idx_theta(1)] == pytest.approx(2e-4, rel=1e-12) and xdot[m.idx_phi(1)] == pytest.approx(-1e-4, rel=1e-12)
    assert x[m.idx_v(1, 1)] == pytest.approx((m.sigma[0] + 1000.0) * np.cos(0.4) * 2e-4, rel=1e-15)


@pytest.mark.parametrize("kw, match", [
    (dict(theta_4=0.1), r"`theta_4` is not a quantity of this model \(n_segments=3\)"),
    (dict(Theta_dot=0.1), r"`Theta_dot` is not a quantity"),
    (dict(theta_1_dot=1e-4, v1_1=1.0), r"both set the same segment velocity"),
    (dict(q="fast"), r"`q` must be a finite number \(rad/s\)"),
    (dict(eps_2_dot=float("nan")), r"`eps_2_dot` must be a finite number \(m/s\)"),
])
def test_state_bad_quantities(kw, match):
    m, eq = model_and_equilibrium(3, "aero")
    with pytest.raises(ParameterError, match=match):
        m.state(eq, **kw)


# -- params.replace, reprs, vocabulary -------------------------------------------------------------------------
def test_params_replace_nested_and_validated():
    p = paper_1994()
    q = p.replace(vehicle__mass=500.0, tether__EA=2e4, orbit__inclination=0.41)
    assert (q.vehicle.mass, q.tether.EA, q.orbit.inclination) == (500.0, 2e4, 0.41)
    assert q == dataclasses.replace(p, vehicle=dataclasses.replace(p.vehicle, mass=500.0),
                                    tether=dataclasses.replace(p.tether, EA=2e4),
                                    orbit=dataclasses.replace(p.orbit, inclination=0.41), name=q.name)
    assert q.name.startswith(p.name) and "vehicle.mass=500.0" in q.name
    assert p.vehicle.mass == 400.0  # frozen: the original is unchanged
    assert p.replace(aerodynamics=False, name="no aero").name == "no aero"
    with pytest.raises(ParameterError, match=r"`SystemParams.vehicle.mas` is not a field; .* mass"):
        p.replace(vehicle__mas=1.0)
    with pytest.raises(ParameterError, match=r"`VehicleParams.mass` must be a positive"):
        p.replace(vehicle__mass=-1.0)
    with pytest.raises(ParameterError, match=r"`SystemParams.tether.length` .* would reach the Earth"):
        p.replace(tether__length=5e6)


def test_reprs_are_short_and_informative(n1):
    m, _, lin = n1
    m5 = build_model(paper_1994().replace(vehicle__mass=500.0, tether__EA=2e4), 5, "reaction")
    for obj, must in ((m, ("n_segments=1", "'aero'", "nx=12", "nu=3", "paper_1994")),
                      (m5, ("n_segments=5", "'thrust'", "nx=36", "nu=6", "paper_1994")),
                      (lin, ("n_segments=1", "'aero'", "nx=12", "nu=3", "paper_1994"))):
        text = repr(obj)
        assert len(text) <= 200, text
        assert all(s in text for s in must), text


def test_reaction_is_the_thrust_control_set():
    a, b = build_model(paper_1994(), 1, "reaction"), build_model(paper_1994(), 1, "thrust")
    assert a.control == b.control == "thrust" and a.input_names == b.input_names
    x = np.linspace(0.0, 0.1, a.nx)
    u = np.array([1.0, -2.0, 0.5, 0.01, 0.02, -0.03])
    np.testing.assert_array_equal(a.rhs(x, u), b.rhs(x, u))
    with pytest.raises(ParameterError, match=r"'reaction' is the same set as 'thrust'"):
        build_model(paper_1994(), 1, "jets")


def test_import_plotting_leaves_the_backend_alone():
    # svg: a non-interactive backend that exists everywhere and is not Agg (the old import forced Agg)
    code = ("import matplotlib, tether_ocp.plotting as p, tether_ocp.studies; print(matplotlib.get_backend()); "
            "p.use_file_backend(); print(matplotlib.get_backend())")
    out = subprocess.run([sys.executable, "-c", code], env={**os.environ, "MPLBACKEND": "svg"}, capture_output=True, text=True,
                         check=True).stdout.split()
    assert [b.lower() for b in out] == ["svg", "agg"]
