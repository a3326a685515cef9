"""The OCP that sees the attitude it commands (issue 12): inner gain, Radau collocation, linear hold, the
angle-of-attack bound, the one-interval defect against the simulator, and the n_intervals alias."""

import numpy as np
import pytest

from tether_ocp import ParameterError, finite_horizon_lq, linearize, lqr
from tether_ocp.ocp import (AngleOfAttackBounds, ControlBounds, OCPOptions, OCPSpec, TetherSlack, interval_defects, radau_iia, refine_substeps,
                            resolve_inner_gain, solve_ocp)
from tether_ocp.weights import TERMINAL_LIMITS, maneuver_weights, max_control_vector, max_state_vector

from conftest import model_and_equilibrium

#: the default discretization of the stabilised OCP (issue 12): LQR inner gain, two 3-point Radau IIA steps per
#: interval, the correction continuous and piecewise linear
STABILISED = OCPOptions(integrator="radau", substeps=2, degree=3, control_hold="linear")


def _short(angle_deg=0.1, t_f=200.0, N=10, constraints=(), options=STABILISED, gain="lqr"):
    """A short move of theta_1 and phi_1 with the study's weights (1e-3 Bryson Q, Bryson R, terminal S_f)."""
    m, eq = model_and_equilibrium(1, "aero")
    Qb, R, S_f = maneuver_weights(m, eq.x, TERMINAL_LIMITS)
    z_f = np.zeros(m.nx)
    z_f[m.idx_theta(1)] = z_f[m.idx_phi(1)] = np.radians(angle_deg)
    spec = OCPSpec(t_f=t_f, n_intervals=N, x0=eq.x, x_eq=eq.x, u_eq=eq.u, Q=1e-3 * Qb, R=R, S_f=S_f, z_f=z_f,
                   constraints=constraints, state_scale=max_state_vector(m, eq.x), control_scale=max_control_vector(m),
                   inner_gain=gain, options=options)
    return m, eq, spec


def test_radau_coefficients_integrate_and_differentiate_polynomials_exactly():
    for d in (1, 2, 3, 5):
        tau, C, D, B = radau_iia(d)
        assert tau[-1] == 1.0 and D[-1] == 1.0 and np.all(D[:-1] == 0.0)  # stiffly accurate: the last point is the end
        nodes = np.concatenate([[0.0], tau])
        for k in range(d + 1):  # degree <= d polynomials: exact derivatives at the points
            assert C.T @ nodes**k == pytest.approx(k * tau ** max(k - 1, 0) if k else np.zeros(d), abs=1e-11)
        for k in range(2 * d - 1):  # Radau quadrature is exact to degree 2d - 2
            assert B @ nodes**k == pytest.approx(1.0 / (k + 1), abs=1e-12)
    with pytest.raises(ParameterError, match="degree"):
        radau_iia(10)


def test_one_interval_defects_meet_the_thresholds_at_the_default():
    # limits that bind (+-2 deg), slack and the angle-of-attack bound, 20 s intervals: each interval replayed by CVODES
    # (rtol 1e-10) from the plan's node under the plan's law. Issue 12's thresholds: attitude and rates <= 1 % of
    # their excursion, tether states <= 0.1 %. (Measured: Euler angles 0.009 %, rates 0.03 %, tether 1.4e-5.)
    lim = np.radians(2.0)
    m, eq, spec = _short(constraints=(ControlBounds(-np.full(3, lim), np.full(3, lim)), TetherSlack(intermediate=True),
                                      AngleOfAttackBounds()))
    r = solve_ocp(m, spec)
    assert r.success, r.message
    assert r.constraints["control_bounds"].n_active > 0
    d = interval_defects(m, spec, r)
    attitude = ("Phi", "Theta", "Psi", "p", "q", "r")
    assert max(d[s] for s in attitude) <= 1e-2, d
    assert max(v for s, v in d.items() if s not in attitude) <= 1e-3, d
    # the plan's total input respects the bounds at the nodes, and the index is the one on the total input
    assert np.all(np.abs(r.trajectory.u) <= lim * (1 + 1e-6))
    assert r.correction.shape == (spec.N + 1, m.nu) and r.inner_gain.shape == (m.nu, m.nx)


def test_angle_of_attack_bound_binds_and_is_reported():
    # a 0.3 deg limit on a 0.2 deg move: the optimum without it reaches 67 deg of alpha and 90 deg of beta (measured;
    # Table 1's aerodynamics have no stall), with it |alpha|, |beta| stay at the limit at the nodes and in between
    lim = np.radians(0.3)
    m, eq, spec = _short(angle_deg=0.2, N=5, constraints=(AngleOfAttackBounds(limit=lim),))
    r = solve_ocp(m, spec)
    assert r.success, r.message
    rep = r.constraints["angle_of_attack"]
    assert rep.n_active > 0 and rep.multiplier_sum > 0 and rep.max_violation <= 1e-7
    ab = np.array([[m.evaluate_outputs(x, u)[k] for k in ("alpha", "beta")] for x, u in zip(r.trajectory.x, r.trajectory.u)])
    assert np.max(np.abs(ab)) <= lim + 1e-7  # Ipopt's constraint tolerance (1e-8 scaled) and the node's input


def _fields(spec):
    return dict(t_f=spec.t_f, n_intervals=spec.N, x0=spec.x0, x_eq=spec.x_eq, u_eq=spec.u_eq, Q=spec.Q, R=spec.R, S_f=spec.S_f,
                z_f=spec.z_f, constraints=spec.constraints, state_scale=spec.state_scale, control_scale=spec.control_scale,
                inner_gain=spec.inner_gain, options=spec.options)


def _linear_problem(N=50):
    m, eq = model_and_equilibrium(1, "aero")
    lin = linearize(m, eq)
    Qb, R, S_f = maneuver_weights(m, eq.x, TERMINAL_LIMITS)
    z_f = np.zeros(m.nx)
    z_f[m.idx_theta(1)] = z_f[m.idx_phi(1)] = np.radians(1.0)
    base = dict(t_f=2000.0, N=N, x0=eq.x, x_eq=eq.x, u_eq=eq.u, Q=1e-3 * Qb, R=R, S_f=S_f, z_f=z_f,
                state_scale=max_state_vector(m, eq.x), control_scale=max_control_vector(m))
    return m, eq, lin, base, lqr(lin.A, lin.B, Qb, R).K


@pytest.mark.slow
def test_inner_gain_on_the_linear_model_reaches_the_plain_optimum():
    # u = u_eq - K (x - x_eq) + c is a change of variables, exact in continuous time: both the plain plan and the
    # inner-gain plan approach the continuous optimum (the terminal LQ's) from above, the inner-gain one faster.
    # Measured at N = 50: plain (4 Gauss steps per interval) +0.86 %, inner gain (Radau 4 points, linear hold) +0.11 %.
    m, eq, lin, base, K = _linear_problem()
    J_lq = finite_horizon_lq(lin.A, lin.B, base["Q"], base["R"], S_f=base["S_f"], z_f=base["z_f"], t_f=base["t_f"],
                             grid_step=5.0).cost(np.zeros(m.nx))
    plain = solve_ocp(lin, OCPSpec(**base, options=OCPOptions(substeps=4)))
    inner = solve_ocp(lin, OCPSpec(**base, inner_gain=K, options=OCPOptions(integrator="radau", degree=4, control_hold="linear")))
    assert plain.success and inner.success, (plain.message, inner.message)
    assert J_lq * (1 - 1e-6) <= inner.cost <= J_lq * (1 + 3e-3)
    assert abs(inner.cost - plain.cost) <= (plain.cost - J_lq) + 3e-3 * J_lq
    # the reported input is the law on the plan's own states at the nodes
    x_eq, u_eq = np.asarray(eq.x), np.asarray(eq.u)
    assert np.allclose(inner.u, u_eq + inner.correction[:-1] - (inner.x[:-1] - x_eq) @ K.T)


def test_a_zero_inner_gain_is_exactly_the_plain_formulation():
    # the same discretization (Radau, u held) with K = 0: the reparametrisation changes nothing, to solver precision
    m, eq, lin, base, K = _linear_problem(N=20)
    opts = OCPOptions(integrator="radau", degree=3, substeps=2)
    plain = solve_ocp(lin, OCPSpec(**base, options=opts))
    inner = solve_ocp(lin, OCPSpec(**base, inner_gain=np.zeros_like(K), options=opts))
    assert inner.cost == pytest.approx(plain.cost, rel=1e-9)
    assert np.allclose(inner.u, plain.u, rtol=1e-6, atol=1e-9) and np.allclose(inner.correction, plain.u - eq.u, atol=1e-9)


def test_n_intervals_is_the_documented_name_and_N_its_alias():
    m, eq, spec = _short()
    assert spec.n_intervals == spec.N == 10
    same = OCPSpec(**{**_fields(spec), "n_intervals": None}, N=10)
    assert same.n_intervals == 10
    with pytest.raises(ParameterError, match="must agree"):
        OCPSpec(**{**_fields(spec), "n_intervals": 10}, N=12)
    with pytest.raises(ParameterError, match="n_intervals"):
        OCPSpec(**{**_fields(spec), "n_intervals": None})


def test_lqr_inner_gain_is_the_bryson_lqr_of_the_linearization():
    m, eq, spec = _short()
    lin = linearize(m, eq)
    Qb, R, _ = maneuver_weights(m, eq.x)
    K = resolve_inner_gain(m, spec)
    assert np.allclose(K, lqr(lin.A, lin.B, Qb, R).K, rtol=1e-8, atol=1e-12)
    # it turns the lightly damped 18 s pitch mode into fast, well-damped real modes (|Re| > 0.2 /s), none oscillating
    fast = np.linalg.eigvals(lin.A - lin.B @ K)
    fast = fast[np.abs(fast) > 0.1]
    assert np.all(fast.real < -0.2) and np.all(np.abs(fast.imag) < 1e-9)


def test_refine_substeps_doubles_until_the_defects_meet_the_tolerance():
    # one 3-point Radau step per 40 s interval leaves 38 % of the pitch rate's excursion in one interval; doubling the
    # substeps once, from the plan's own nodes, brings every state under 1 % (measured 0.6 %), and the loop stops there
    m, eq, spec = _short(N=5, options=OCPOptions(integrator="radau", substeps=1, degree=3, control_hold="linear"))
    r = solve_ocp(m, spec)
    assert r.success, r.message
    assert max(interval_defects(m, spec, r).values()) > 0.1
    ref = refine_substeps(m, spec, r, 1e-2, max_substeps=8)
    assert ref.result.success and ref.spec.options.substeps == 2 and [h["substeps"] for h in ref.history] == [2]
    assert max(ref.defects.values()) <= 1e-2
    assert ref.defects == interval_defects(m, ref.spec, ref.result)
    # a tolerance per state name checks only those states; nothing to refine leaves the plan as it is
    same = refine_substeps(m, spec, r, {"eps_1": 1.0})
    assert same.result is r and same.history == []
    with pytest.raises(ParameterError, match="max_defect"):
        refine_substeps(m, spec, r, {"not_a_state": 0.01})
    with pytest.raises(ParameterError, match="max_substeps"):
        refine_substeps(m, spec, r, 0.01, max_substeps=0)
