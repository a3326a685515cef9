"""Physics checks of the symbolic model: conserved Jacobi integral, tension-only law, outputs, errors."""

from dataclasses import replace

import numpy as np
import pytest

from tether_ocp import ParameterError, build_model, find_equilibrium, paper_1994, simulate
from tether_ocp.atmosphere import USStandardAtmosphere1976

from conftest import model_and_equilibrium, paper_perturbation


# ----------------------------------------------------------------------------------------------
# Jacobi integral, written here independently of the model code from the state's definition
def _segment_vectors(phi, theta):
    cp, sp, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    e1 = np.array([-ct, 0.0, st])
    e2 = np.array([-sp * st, cp, -sp * ct])
    e3 = np.array([-cp * st, -sp, -cp * ct])
    return e1, e2, e3


def _dcm(Phi, Theta, Psi):
    def R1(a):
        return np.array([[1, 0, 0], [0, np.cos(a), np.sin(a)], [0, -np.sin(a), np.cos(a)]])

    def R2(a):
        return np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]])

    def R3(a):
        return np.array([[np.cos(a), np.sin(a), 0], [-np.sin(a), np.cos(a), 0], [0, 0, 1]])

    return R1(Phi) @ R2(Theta) @ R3(Psi)


def jacobi_integral(model, x):
    """H = T2 - T0 + V in the uniformly rotating frame (local-vertical frame about the Earth's centre)."""
    p, n = model.params, model.n_segments
    mu, R0, w = p.orbit.mu, p.orbit.radius, p.orbit.mean_motion
    Omega = np.array([0.0, w, 0.0])
    r_seg, v_seg, elastic = [], [], 0.0
    for j in range(1, n + 1):
        phi, theta, eps = x[model.idx_phi(j)], x[model.idx_theta(j)], x[model.idx_eps(j)]
        e1, e2, e3 = _segment_vectors(phi, theta)
        r_seg.append((model.sigma[j - 1] + eps) * e3)
        v = x[[model.idx_v(j, k) for k in (1, 2, 3)]]
        v_seg.append(v[0] * e1 + v[1] * e2 + v[2] * e3)
        elastic += 0.5 * p.tether.EA / model.sigma[j - 1] * max(eps, 0.0) ** 2
    H = elastic
    for j in range(n):
        r = np.array([0.0, 0.0, R0]) + sum(r_seg[j:])
        V = sum(v_seg[j:])
        mj = model.masses[j]
        H += 0.5 * mj * V @ V - 0.5 * mj * np.cross(Omega, r) @ np.cross(Omega, r) - mu * mj / np.linalg.norm(r)
    # rigid body: T2 - T0 + MacCullagh potential
    I = np.diag([p.vehicle.Ixx, p.vehicle.Iyy, p.vehicle.Izz])
    C = _dcm(*x[model.idx_euler])
    w_rel = x[model.idx_rates]
    Om_b = C @ Omega
    rb = C @ (np.array([0.0, 0.0, R0]) + sum(r_seg))
    rn = np.linalg.norm(rb)
    H += 0.5 * w_rel @ I @ w_rel - 0.5 * Om_b @ I @ Om_b - mu / (2 * rn**3) * (np.trace(I) - 3 * rb @ I @ rb / rn**2)
    return H


@pytest.mark.parametrize("n", [1, 5])
def test_jacobi_integral_conserved_without_aerodynamics(n):
    # aerodynamics off, circular orbit: the Jacobi integral is exact; tight tolerances (rtol 1e-12)
    params = replace(paper_1994(), aerodynamics=False)
    m, eq = model_and_equilibrium(n, "aero", params=params)
    x0 = paper_perturbation(m, eq.x)
    x0[m.idx_eps(1)] += 50.0  # also excite the tether's axial mode
    x0[m.idx_euler.start + 1] += 0.05
    # without aerodynamics nothing damps the pitch: Theta passes the range check's 85 deg at ~1300 s; the integral
    # is exact through it (the 3-2-1 singularity is at 90 deg), so the check is off here
    tr = simulate(m, x0, m.params.orbit.period, rtol=1e-12, dt_output=50.0, stop_when=None)
    assert tr.success
    H = np.array([jacobi_integral(m, xk) for xk in tr.x])
    # the drift is measured against the energy that moves: the elastic + relative kinetic energy at t=0
    # (|H| itself is ~1e10 J of gravitational potential, which would make any relative drift look tiny)
    eps = x0[m.idx_eps_all]
    moving = 0.5 * m.params.tether.EA / m.sigma[0] * np.sum(eps**2)
    drift = np.max(np.abs(H - H[0])) / moving
    assert drift <= 1e-9, drift


def test_jacobi_check_detects_a_nonconservative_force():
    # with aerodynamics on (drag), the same measure drifts by orders of magnitude more than 1e-9
    m, eq = model_and_equilibrium(1, "aero")
    x0 = paper_perturbation(m, eq.x)
    tr = simulate(m, x0, 2000.0, rtol=1e-12, dt_output=50.0)
    H = np.array([jacobi_integral(m, xk) for xk in tr.x])
    moving = 0.5 * m.params.tether.EA / m.sigma[0] * x0[m.idx_eps(1)] ** 2
    assert np.max(np.abs(H - H[0])) / moving > 1e-6


def test_slack_segment_carries_no_force():
    m, eq = model_and_equilibrium(1, "aero")
    x = eq.x.copy()
    x[m.idx_eps(1)] = -10.0  # compressed by 10 m: slack
    out = m.evaluate_outputs(x)
    assert out["tensions"][0] == 0.0
    # slack: the dynamics are those of a vehicle with no tether at all (EA -> 0), to the last bit
    loose = build_model(replace(m.params, tether=replace(m.params.tether, EA=1e-300)), 1, tether_mass="none")
    assert np.array_equal(m.rhs(x), loose.rhs(x))
    # taut: the same comparison differs by exactly the tension EA eps / sigma along the segment
    taut = eq.x.copy()
    taut[m.idx_eps(1)] = 10.0
    assert m.evaluate_outputs(taut)["tensions"][0] == pytest.approx(1e4 * 10.0 / 100e3)
    dv3 = (m.rhs(taut) - loose.rhs(taut))[m.idx_v(1, 3)]
    assert dv3 == pytest.approx(-1e4 * 10.0 / 100e3 / 400.0, rel=1e-9)


def test_driven_slack_in_simulation():
    # an inward push on the vehicle makes the segment go slack; while slack, tension is exactly zero
    m, eq = model_and_equilibrium(1, "aero")
    x0 = eq.x.copy()
    x0[m.idx_v(1, 3)] = -40.0  # vehicle moving up the tether at 40 m/s (> omega_axial * stretch = 27 m/s)
    tr = simulate(m, x0, 600.0, dt_output=2.0)
    eps = tr.state("eps_1")
    slack = eps < 0
    assert slack.any(), "the test should drive the segment slack"
    assert np.all(tr.outputs["tensions"][slack, 0] == 0.0)
    assert np.all(tr.outputs["tensions"][~slack, 0] > 0.0)


def test_smooth_tension_law_approaches_exact():
    m_s = build_model(paper_1994(), 1, tension_law="smooth", smooth_width=1.0, tether_mass="none")
    m_e, eq = model_and_equilibrium(1, "aero")
    # at a 1.7 km stretch the softplus of width 1 m equals max(eps, 0) to machine precision
    assert np.allclose(m_s.rhs(eq.x), m_e.rhs(eq.x), atol=1e-14)
    x = eq.x.copy()
    x[m_e.idx_eps(1)] = -3.0
    assert m_s.evaluate_outputs(x)["tensions"][0] == pytest.approx(0.1 * np.log1p(np.exp(-3.0)), rel=1e-12)


def test_outputs_at_paper_equilibrium():
    m, eq = model_and_equilibrium(1, "aero")
    out = m.evaluate_outputs(eq.x)
    pos = out["positions"][:, 0]
    # geometry: the output position is (sigma + eps) e3
    L = m.sigma[0] + eq.x[m.idx_eps(1)]
    th = eq.x[m.idx_theta(1)]
    assert np.allclose(pos, [-L * np.sin(th), 0.0, -L * np.cos(th)], atol=1e-9)
    assert out["altitude"] == pytest.approx(np.hypot(pos[0], 6578e3 + pos[2]) - 6378.137e3, abs=1e-6)
    assert out["density"] == pytest.approx(USStandardAtmosphere1976().density(out["altitude"]), rel=1e-12)
    assert out["dynamic_pressure"] == pytest.approx(0.5 * out["density"] * out["airspeed"] ** 2, rel=1e-12)
    # airspeed: still air, the vehicle at rest in the rotating frame: V = n |r|
    assert out["airspeed"] == pytest.approx(m.params.orbit.mean_motion * (out["altitude"] + 6378.137e3), rel=1e-12)
    assert abs(out["alpha"]) < 1e-8 and abs(out["beta"]) < 1e-12  # aerodynamic trim at zero deflection
    assert out["tensions"][0] == pytest.approx(1e4 * eq.x[m.idx_eps(1)] / 100e3, rel=1e-12)


def test_trim_pitch_is_the_local_flight_path_angle():
    # Table 2's Phi_dot row has tan(Theta_e) ~ -0.004: the body aligns with the wind, which is tilted by
    # the angle between the vehicle's local horizontal and the LV frame's x axis, x/(R0 + z).
    m, eq = model_and_equilibrium(1, "aero")
    pos = m.evaluate_outputs(eq.x)["positions"][:, 0]
    Theta = eq.x[m.idx_euler.start + 1]
    assert Theta == pytest.approx(np.arctan2(pos[0], 6578e3 + pos[2]), rel=1e-3)
    assert np.tan(Theta) == pytest.approx(-0.0036, abs=3e-4)


def test_ussa1976_table_values():
    atm = USStandardAtmosphere1976()
    # U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562), Table I: 100 km 5.604e-7, 86 km 6.958e-6 kg/m^3
    assert atm.density(100e3) == pytest.approx(5.604e-7, rel=3e-3)
    assert atm.density(86e3) == pytest.approx(6.958e-6, rel=1e-3)
    assert atm.density(0.0) == pytest.approx(1.225, rel=1e-4)


def test_rotating_atmosphere_changes_the_wind_by_omega_earth_r():
    p = replace(paper_1994(), rotating_atmosphere=True)
    m_rot = build_model(p, 1, tether_mass="none")
    m, eq = model_and_equilibrium(1, "aero")
    V = m.evaluate_outputs(eq.x)["airspeed"]
    V_rot = m_rot.evaluate_outputs(eq.x)["airspeed"]
    r = m.evaluate_outputs(eq.x)["altitude"] + 6378.137e3
    assert V - V_rot == pytest.approx(7.2921e-5 * r, rel=1e-6)  # prograde equatorial: the air follows
    assert not m_rot.time_varying
    p_inc = replace(p, orbit=replace(p.orbit, inclination=np.radians(23.5)))
    m_inc = build_model(p_inc, 1, tether_mass="none")
    assert m_inc.time_varying
    with pytest.raises(RuntimeError, match="Incorrect number of inputs"):
        m_inc.f(eq.x, np.zeros(3))  # time-varying: f takes (x, u, t)  # time-varying: f takes (x, u, t)
    # at the ascending node (u = 0) the Earth's axis has an along-track component: a cross wind (beta != 0)
    assert abs(m_inc.evaluate_outputs(eq.x, t=0.0)["beta"]) > 1e-3


@pytest.mark.parametrize("control, nu", [("aero", 3), ("thrust", 6)])
def test_names_units_and_bad_calls(control, nu):
    m = build_model(paper_1994(), 2, control)
    assert m.nx == 18 and m.nu == nu and len(m.state_names) == 18 and len(m.state_units) == 18
    assert m.state_names[:3] == ("phi_1", "theta_1", "eps_1") and m.state_names[-3:] == ("p", "q", "r")
    assert m.state_names[9:12] == ("v1_1", "v2_1", "v3_1")
    with pytest.raises(ParameterError, match=r"`x` must have shape \(18,\)"):
        m.rhs(np.zeros(12))
    with pytest.raises(ParameterError, match=rf"`u` must have shape \({nu},\)"):
        m.rhs(np.zeros(18), np.zeros(nu + 1))
    with pytest.raises(ParameterError, match="segment index"):
        m.idx_theta(3)


def test_thrust_control_acts_in_body_axes():
    m = build_model(paper_1994(), 1, "thrust", tether_mass="none")  # the vehicle alone: 400 kg
    eq = find_equilibrium(m)
    x = eq.x
    base = m.rhs(x)
    # a body-x thrust of 1 N: the vehicle accelerates by 1/400 m/s^2 along the body x axis
    du = np.zeros(6)
    du[0] = 1.0
    dv = (m.rhs(x, du) - base)[[m.idx_v(1, k) for k in (1, 2, 3)]]
    assert np.linalg.norm(dv) == pytest.approx(1 / 400.0, rel=1e-9)
    # a torque Tm = 1 N m: q_dot changes by 1/Iyy
    du = np.zeros(6)
    du[4] = 1.0
    assert (m.rhs(x, du) - base)[m.idx_rates.start + 1] == pytest.approx(1 / 87.0, rel=1e-9)


# ----------------------------------------------------------------------------------------------
# the physics pieces of tether_ocp.dynamics, each alone
def _numeric(fun_of, *shapes):
    """A numeric function of a CasADi piece: symbols of the given sizes in, numpy arrays out."""
    import casadi as ca

    syms = [ca.SX.sym(f"a{i}", k) for i, k in enumerate(shapes)]
    outs = fun_of(*syms)
    outs = outs if isinstance(outs, (tuple, list)) else (outs,)
    f = ca.Function("piece", syms, list(outs))
    return lambda *args: [np.array(v).squeeze() for v in f(*args)] if len(outs) > 1 else np.array(f(*args)).squeeze()


@pytest.mark.parametrize("law", ["exact", "smooth"])
def test_tension_law_is_zero_when_slack_and_hooke_when_taut(law):
    from tether_ocp.dynamics import tension

    EA, sigma, w = 2.0e5, 1.0e5, 1.0
    T = _numeric(lambda e: tension(e, EA, sigma, law, w), 1)
    if law == "exact":
        assert T(-5.0) == 0.0 and T(0.0) == 0.0
        assert T(30.0) == pytest.approx(EA * 30.0 / sigma, rel=1e-15)
    else:  # softplus: positive, above the exact law, equal to it far from eps = 0
        assert 0 < T(-5.0) < EA / sigma * 0.01 and T(0.0) == pytest.approx(EA / sigma * np.log(2.0) * w, rel=1e-14)
        assert T(30.0) == pytest.approx(EA * 30.0 / sigma, rel=1e-12)


def test_gravity_gradient_torque_vanishes_along_the_local_vertical():
    from tether_ocp.dynamics import gravity_gradient

    inertia, mu, r = (10.0, 20.0, 25.0), 3.986e14, 6.5e6
    gg = _numeric(lambda rb: gravity_gradient(mu, inertia, rb), 3)
    for axis in range(3):  # a principal axis along the local vertical: no torque
        rb = np.zeros(3)
        rb[axis] = r
        assert np.allclose(gg(rb)[0], 0.0, atol=0.0)
    M = gg(r * np.array([np.sin(0.1), 0.0, np.cos(0.1)]))[0]  # pitched by 0.1 rad: a restoring pitch torque
    assert abs(M[1]) > 0 and M[0] == 0.0 and M[2] == 0.0
    # MacCullagh: |M| = 3 mu / r^3 (Izz - Ixx) sin(theta) cos(theta)
    assert abs(M[1]) == pytest.approx(3 * mu / r**3 * (25.0 - 10.0) * np.sin(0.1) * np.cos(0.1), rel=1e-12)


def test_wind_frame_is_orthonormal_and_along_the_relative_wind():
    import casadi as ca
    from tether_ocp.dynamics import wind_angles
    from tether_ocp.frames import wind_axes_in_body

    def piece(vb):
        V, alpha, beta = wind_angles(vb)
        return ca.horzcat(*wind_axes_in_body(alpha, beta)), V

    f = _numeric(piece, 3)
    for vb in (np.array([7500.0, 30.0, -200.0]), np.array([7000.0, -500.0, 900.0])):
        W, V = f(vb)
        assert np.allclose(W.T @ W, np.eye(3), atol=1e-15) and np.linalg.det(W) == pytest.approx(1.0, abs=1e-15)
        assert np.allclose(W[:, 0] * V, vb, rtol=1e-13)


def test_segment_kinematics_length_and_frame():
    import casadi as ca
    from tether_ocp.dynamics import segment_kinematics

    def piece(a):
        s = segment_kinematics(a[0], a[1], a[2], a[3:6], 1e5)
        return ca.horzcat(s.e1, s.e2, s.e3), s.r

    f = _numeric(piece, 6)
    E, r = f(np.array([0.1, 0.3, 40.0, 1.0, 2.0, 3.0]))
    assert np.allclose(E.T @ E, np.eye(3), atol=1e-15) and np.linalg.det(E) == pytest.approx(1.0, abs=1e-15)
    assert np.linalg.norm(r) == pytest.approx(1e5 + 40.0, rel=1e-15)


@pytest.mark.parametrize("atm", [USStandardAtmosphere1976(1.3), "exponential"])
def test_density_numbers_and_expressions_agree(atm):
    import casadi as ca
    from tether_ocp.atmosphere import ExponentialAtmosphere

    atm = ExponentialAtmosphere(5e-7, 100e3, 6e3) if atm == "exponential" else atm
    h = ca.SX.sym("h")
    f = ca.Function("rho", [h], [atm.density_expr(h)])
    hs = np.array([80e3, 95.5e3, 120e3])
    assert isinstance(atm.density(100e3), float) and atm.density(hs).shape == (3,)
    assert np.allclose(atm.density(hs), np.array(f(hs)).ravel(), rtol=1e-15, atol=0)


def test_model_repr_is_short_and_jacobians_are_cached():
    m, _ = model_and_equilibrium(1, "aero")
    text = repr(m)
    assert "n_segments=1" in text and "nx=12" in text and "'aero'" in text and len(text) < 300
    assert m.jacobians() is m.jacobians()


def _density_and_slope(atm):
    import casadi as ca

    h = ca.SX.sym("h")
    rho = atm.density_expr(h)
    return ca.Function("rho", [h], [rho, ca.jacobian(rho, h)]).map(1)


def test_ussa1976_inside_its_table_is_the_spline_bitwise():
    import casadi as ca
    from tether_ocp.atmosphere import _ussa1976_log_interpolant

    atm = USStandardAtmosphere1976(1.3)
    assert atm.altitude_range == (0.0, 1000e3)
    h = np.concatenate([np.linspace(0.0, 1000e3, 4001), np.arange(0.0, 1000e3 + 1, 1e3)])
    spline = 1.3 * np.exp(np.array(_ussa1976_log_interpolant()(h)).ravel())  # the formula before the tails
    assert atm.density(h).tobytes() == spline.tobytes()
    hs = ca.SX.sym("h")
    f = ca.Function("rho", [hs], [atm.density_expr(hs), ca.jacobian(atm.density_expr(hs), hs)])
    ref = ca.Function("ref", [hs], [1.3 * ca.exp(_ussa1976_log_interpolant()(hs)),
                                    ca.jacobian(1.3 * ca.exp(_ussa1976_log_interpolant()(hs)), hs)])
    for new, old in zip(f(h[None, :]), ref(h[None, :])):
        assert np.array(new).tobytes() == np.array(old).tobytes()


@pytest.mark.parametrize("edge", [0.0, 1000e3])
def test_ussa1976_is_continuous_with_its_slope_at_both_ends(edge):
    atm = USStandardAtmosphere1976()
    f = _density_and_slope(atm)
    d = 1e-6  # m
    (r_in, s_in), (r_out, s_out) = [[float(v) for v in f(edge + sgn * d)] for sgn in ((1, -1) if edge == 0.0 else (-1, 1))]
    assert r_out == pytest.approx(r_in, rel=1e-8) and s_out == pytest.approx(s_in, rel=1e-6)
    assert atm.density(edge + (-d if edge == 0.0 else d)) == pytest.approx(r_out, rel=1e-15)
    # the tail is exponential with the local scale height -rho / (d rho / dh) at the table's end
    H = -r_in / s_in
    far = edge + (-2e3 if edge == 0.0 else 300e3)
    assert atm.density(far) == pytest.approx(r_in * np.exp(-(far - edge) / H), rel=1e-6)
    assert 0 < atm.density(far) < 10.0 and (atm.density(far) < 1e-14 if edge else atm.density(far) > 1.225)


def test_ussa1976_no_longer_returns_one_outside_its_table():
    atm = USStandardAtmosphere1976()
    assert atm.density(1000.001e3) == pytest.approx(atm.density(1000e3), rel=1e-6)
    assert atm.density(1300e3) < atm.density(1000e3) < 1e-14
    assert atm.density(np.array([-1.0, 1300e3])).shape == (2,)


@pytest.mark.parametrize("bad, match", [
    ("abc", r"`x` must be a real array of shape \(12,\) for n_segments=1; got 'abc'"),
    (None, r"`x` must be a real array of shape \(12,\)"),
    ([True] * 12, "boolean array"),
    (np.r_[0.0, np.nan, np.zeros(10)], r"`x` must be finite; state `theta_1` \(index 1\) is nan"),
    (np.r_[np.zeros(11), np.inf], r"state `r` \(index 11\) is inf"),
    (1j * np.ones(12), "nonzero imaginary parts"),
])
def test_check_state_refuses_non_numbers(bad, match):
    m, _ = model_and_equilibrium(1, "aero")
    with pytest.raises(ParameterError, match=match):
        m.check_state(bad)


@pytest.mark.parametrize("bad, match", [("abc", r"`u` must be a real array of shape \(3,\)"),
                                        ([0.0, np.nan, 0.0], r"`u` must be finite; input `delta_r` \(index 1\) is nan"),
                                        ([True, False, True], "boolean array")])
def test_check_input_refuses_non_numbers(bad, match):
    m, eq = model_and_equilibrium(1, "aero")
    with pytest.raises(ParameterError, match=match):
        m.check_input(bad)
    assert np.array_equal(m.check_state(eq.x[:, None]), eq.x)  # a column is still accepted
