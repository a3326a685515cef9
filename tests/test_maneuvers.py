"""The terminal LQ law flown on the nonlinear model: time-varying feedback, linear agreement, hold trim."""

import numpy as np
import pytest

from tether_ocp import ParameterError, TimeVaryingFeedback, bryson, find_equilibrium, finite_horizon_lq, linearize, simulate
from tether_ocp.weights import StateLimits, max_control_vector, max_state_vector, target_weighted

from conftest import model_and_equilibrium


@pytest.mark.parametrize("control", ["aero", "thrust"])
def test_small_maneuver_nonlinear_follows_the_linear_optimum(control):
    # a 0.01 deg maneuver: the nonlinear closed loop must follow the linear optimal trajectory to ~1e-2 of the move
    m, eq = model_and_equilibrium(1, control)
    lin = linearize(m, eq)
    Q, R = bryson(max_state_vector(m, eq.x), max_control_vector(m))
    z_f = np.zeros(m.nx)
    z_f[m.idx_theta(1)] = z_f[m.idx_phi(1)] = np.radians(0.01)
    terminal = StateLimits(tether_angle=np.radians(1e-4), stretch=0.05, attitude=np.radians(0.01), tether_rate=1e-8,
                           stretch_rate=1e-4, body_rate=1e-5)  # the maneuver study's TERMINAL, scaled to a 100x smaller move
    S_f = np.diag(1.0 / max_state_vector(m, eq.x, terminal) ** 2)
    lq = finite_horizon_lq(lin.A, lin.B, 1e-3 * Q, R, S_f=S_f, z_f=z_f, t_f=2000.0, grid_step=5.0)
    tr = simulate(m, eq.x, 2000.0, TimeVaryingFeedback.from_lq(lq, eq), t_eval=lq.t)
    assert tr.success
    lin_traj = lq.simulate_linear(np.zeros(m.nx), lq.t)
    x_lin, u_lin = lin_traj.x, lin_traj.u
    for i in (m.idx_theta(1), m.idx_phi(1)):
        err = np.max(np.abs((tr.x[:, i] - eq.x[i]) - x_lin[:, i]))
        assert err <= 2e-2 * np.radians(0.01), (m.state_names[i], err)
    # the law's applied control matches u = -K x + k on the linear trajectory at the start
    assert np.allclose(tr.u_applied[0] - eq.u, u_lin[0], rtol=1e-6, atol=1e-12)


def test_time_varying_feedback_validation():
    with pytest.raises(ParameterError, match="t_grid"):
        TimeVaryingFeedback(np.array([0.0, 0.0]), np.zeros((2, 1, 2)), np.zeros((2, 1)), np.zeros(2), np.zeros(1))
    with pytest.raises(ParameterError, match="K_grid"):
        TimeVaryingFeedback(np.array([0.0, 1.0]), np.zeros((2, 2, 2)), np.zeros((2, 1)), np.zeros(2), np.zeros(1))


def test_hold_trim_needs_a_steady_force_and_aero_needs_large_alpha():
    # holding the tether 1 deg off its equilibrium angle needs a steady force: a few newtons of thrust, or,
    # aerodynamically, a lift that Table 1's lift slope (C_z_alpha = -1) only gives at an implausible alpha
    m, eq = model_and_equilibrium(1, "thrust")
    held = {"theta_1": eq.x[m.idx_theta(1)] + np.radians(1.0), "phi_1": np.radians(1.0)}
    trim = find_equilibrium(m, held=held, controls="free", x0=eq.x)
    assert trim.success and trim.residual <= 1e-9
    T = np.linalg.norm(trim.u[:3])
    assert 1.0 < T < 20.0
    out = m.evaluate_outputs(trim.x, trim.u)
    assert abs(out["alpha"]) < np.radians(30.0)
    ma, eqa = model_and_equilibrium(1, "aero")
    trim_a = find_equilibrium(ma, held=held, controls="free", x0=eqa.x)
    assert trim_a.success
    assert abs(ma.evaluate_outputs(trim_a.x, trim_a.u)["alpha"]) > np.radians(30.0)


def test_target_weighted_scales_the_targets_quadratic_form_and_keeps_the_rest():
    # the ablation MPC's terminal weight: a deviation of the target states alone costs `scale` x more, one of the
    # other states alone the same, and the result is W S W with W = diag(sqrt(scale) on the targets) as a matrix product
    rng = np.random.default_rng(3)
    G = rng.standard_normal((5, 5))
    S, target = G @ G.T, np.array([True, False, True, False, False])
    Sw = target_weighted(S, target, 5.0)
    np.testing.assert_allclose(Sw, np.diag(np.where(target, 5.0 ** 0.5, 1.0)) @ S @ np.diag(np.where(target, 5.0 ** 0.5, 1.0)), rtol=1e-14)
    x = rng.standard_normal(5)
    xt, xo = np.where(target, x, 0.0), np.where(target, 0.0, x)
    assert xt @ Sw @ xt == pytest.approx(5.0 * (xt @ S @ xt), rel=1e-13)
    assert xo @ Sw @ xo == pytest.approx(xo @ S @ xo, rel=1e-13)
    np.testing.assert_array_equal(Sw, Sw.T)
    assert np.linalg.eigvalsh(Sw).min() > 0
