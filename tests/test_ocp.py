"""The multiple-shooting OCP (Ipopt): linear-theory optimum, bounds, slack, infeasibility, errors."""

import numpy as np
import pytest

from tether_ocp import ParameterError, SolverError, bryson, finite_horizon_lq, linearize
from tether_ocp.ocp import ControlBounds, OCPSpec, TerminalTarget, TetherSlack, solve_ocp
from tether_ocp.weights import TERMINAL_LIMITS, max_control_vector, max_state_vector

from conftest import model_and_equilibrium

TERMINAL = TERMINAL_LIMITS


def _problem(control="aero", angle=1.0, t_f=2000.0):
    m, eq = model_and_equilibrium(1, control)
    lin = linearize(m, eq)
    Qb, R = bryson(max_state_vector(m, eq.x), max_control_vector(m))
    S_f = np.diag(1.0 / max_state_vector(m, eq.x, TERMINAL) ** 2)
    z_f = np.zeros(m.nx)
    z_f[m.idx_theta(1)] = z_f[m.idx_phi(1)] = np.radians(angle)
    return m, eq, lin, 1e-3 * Qb, R, S_f, z_f, t_f


def _spec(m, eq, Q, R, S_f, z_f, t_f, N, **kw):
    return OCPSpec(t_f=t_f, N=N, x0=eq.x, x_eq=eq.x, u_eq=eq.u, Q=Q, R=R, S_f=S_f, z_f=z_f, substeps=kw.pop("substeps", 4),
                   state_scale=max_state_vector(m, eq.x), control_scale=max_control_vector(m), **kw)


def test_unconstrained_linear_ocp_matches_the_terminal_lq_optimum():
    m, eq, lin, Q, R, S_f, z_f, t_f = _problem()
    J_lq = finite_horizon_lq(lin.A, lin.B, Q, R, S_f=S_f, z_f=z_f, t_f=t_f, grid_step=5.0).cost(np.zeros(m.nx))
    costs = []
    for N in (50, 200):
        r = solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, N, substeps=max(1, 400 // N)))
        assert r.success, r.message
        costs.append(r.cost)
    # piecewise-constant controls cannot beat the continuous optimum; the gap shrinks like h^2
    # (measured: +0.80 % at N = 50, +0.02 % at N = 200)
    assert costs[0] >= J_lq * (1 - 1e-9) and costs[1] >= J_lq * (1 - 1e-9)
    assert costs[1] - J_lq < 0.1 * (costs[0] - J_lq) + 1e-6 * J_lq
    assert costs[1] == pytest.approx(J_lq, rel=2e-3)


def test_bounds_hold_at_every_node_and_cost_rises():
    m, eq, lin, Q, R, S_f, z_f, t_f = _problem()
    free = solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, 50))
    bound = np.radians(2.0)
    assert np.max(np.abs(free.u)) > bound  # the bound will bite
    r = solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, 50, constraints=(ControlBounds(-np.full(3, bound), np.full(3, bound)),)))
    assert r.success, r.message
    assert np.all(np.abs(r.u) <= bound * (1 + 1e-6))
    assert r.cost >= free.cost
    act = {a["name"]: a for a in r.activity}
    assert act["control_bounds"]["n_active"] > 0 and act["control_bounds"]["multiplier_sum"] > 0
    r.check()


def test_slack_constraint_keeps_the_tether_taut():
    # a fast radial move: bring the vehicle 1.8 km up the tether in 400 s with thrusters (cheap thrust,
    # R / 100), i.e. 63 m inside the unstretched length. The linear law, whose tether can push, flies it
    # with eps < 0 (a slack tether); with TetherSlack the OCP keeps the tether taut and stops at eps = 0.
    m, eq = model_and_equilibrium(1, "thrust")
    lin = linearize(m, eq)
    Qb, R = bryson(max_state_vector(m, eq.x), max_control_vector(m))
    R = 1e-2 * R
    z_f = np.zeros(m.nx)
    z_f[m.idx_eps(1)] = -1800.0
    S_f = np.diag(1.0 / max_state_vector(m, eq.x, TERMINAL) ** 2)
    spec = dict(t_f=400.0, N=80)
    free = solve_ocp(lin, _spec(m, eq, 1e-3 * Qb, R, S_f, z_f, spec["t_f"], spec["N"]))
    assert free.success and free.x[:, m.idx_eps(1)].min() < 0
    taut = solve_ocp(lin, _spec(m, eq, 1e-3 * Qb, R, S_f, z_f, spec["t_f"], spec["N"], constraints=(TetherSlack(intermediate=True),)))
    assert taut.success, taut.message
    assert taut.x[:, m.idx_eps(1)].min() >= -1e-6 and taut.cost >= free.cost
    assert {a["name"] for a in taut.activity if a["n_active"]} & {"slack", "slack_intermediate"}


def test_infeasible_specification_is_a_result_naming_the_constraint():
    m, eq, lin, Q, R, S_f, z_f, t_f = _problem(angle=5.0, t_f=200.0)
    tiny = np.radians(0.01)
    spec = _spec(m, eq, Q, R, S_f, z_f, t_f, 20, constraints=(ControlBounds(-np.full(3, tiny), np.full(3, tiny)), TerminalTarget()),
                 max_iter=100)
    r = solve_ocp(lin, spec)
    assert not r.success
    # at the infeasible point Ipopt returns, the named constraint that cannot hold is reported
    named = {k: v for k, v in r.violations.items() if k not in ("dynamics", "initial_state")}
    assert max(named, key=named.get) in r.message or "terminal" in r.message or "control_bounds" in r.message
    with pytest.raises(SolverError, match="terminal|control_bounds"):
        r.check()


def test_bad_specifications():
    m, eq, lin, Q, R, S_f, z_f, t_f = _problem()
    with pytest.raises(ParameterError, match=r"spec.N"):
        solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, 0))
    with pytest.raises(ParameterError, match=r"spec.t_f"):
        solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, -1.0, 10))
    with pytest.raises(ParameterError, match="ControlBounds"):
        solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, 10, constraints=(ControlBounds(np.ones(3), -np.ones(3)),)))
    with pytest.raises(ParameterError, match="model"):
        solve_ocp("model", _spec(m, eq, Q, R, S_f, z_f, t_f, 10))


@pytest.mark.slow
def test_nonlinear_ocp_with_both_constraints():
    m, eq, lin, Q, R, S_f, z_f, t_f = _problem()
    from tether_ocp import TimeVaryingFeedback, simulate

    lq = finite_horizon_lq(lin.A, lin.B, Q, R, S_f=S_f, z_f=z_f, t_f=t_f, grid_step=5.0)
    N = 50
    tr = simulate(m, eq.x, t_f, TimeVaryingFeedback(lq.t, lq.K_grid, lq.k_grid, eq.x, eq.u), t_eval=np.linspace(0, t_f, N + 1))
    bound = np.radians(10.0)
    r = solve_ocp(m, _spec(m, eq, Q, R, S_f, z_f, t_f, N, substeps=10, warm_start=(tr.x, tr.u_applied[:-1]),
                           constraints=(ControlBounds(-np.full(3, bound), np.full(3, bound)), TetherSlack())))
    assert r.success, r.message
    assert np.all(np.abs(r.u) <= bound * (1 + 1e-6)) and r.x[:, m.idx_eps(1)].min() >= -1e-6
