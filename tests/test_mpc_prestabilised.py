"""Tests of tether_ocp.prestabilised_mpc: the reparametrisation u = u_eq − K δx + c is exact (same optimum as
the plain shrinking-horizon MPC when nothing binds, and when the bounds bind on every sample), the move-blocked
plan respects the bounds, the sampled inner gain stabilises where the continuous one does not, and a closed loop
on the paper model repeats bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from bad_input_table import n1
from tether_ocp import ActuatorLimits, build_model, find_equilibrium, linearize, lqr, paper_1994, simulate
from tether_ocp.discretize import discretize_zoh
from tether_ocp.errors import ControlDesignError
from tether_ocp.linearization import LinearSystem
from tether_ocp import prestabilised_mpc
from tether_ocp.prestabilised_mpc import PrestabilisedMPC, sampled_lqr_gain, shrinking_blocks
from tether_ocp.shrinking_mpc import ShrinkingHorizonMPC
from tether_ocp.weights import TERMINAL_LIMITS, maneuver_weights, target_weighted

# Both QPs solved tightly with polishing: the two formulations then agree to ~1e-9 relative (measured); 1e-6
# leaves margin for conditioning while any modelling error (a wrong block cost, a sign in the inner law, a
# pinned-past row that leaks) shows at O(1e-2) or more.
ACCURATE = dict(eps_abs=1e-10, eps_rel=1e-10, polish=True, max_iter=200_000)
RTOL = 1e-6


def linear_case(bound: float, seed: int = 4):
    """A random 4-state, 2-input linear system about a non-zero operating point, with a terminal target."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((4, 4)) / 2.0
    A -= (np.max(np.linalg.eigvals(A).real) - 0.1) * np.eye(4)  # one slightly unstable mode
    B = rng.standard_normal((4, 2))
    x_eq, u_eq = rng.standard_normal(4), np.array([0.1, -0.2])
    lin = LinearSystem(A=A, B=B, x_eq=x_eq, u_eq=u_eq, state_names=tuple("abcd"), input_names=("u1", "u2"))
    Q, R, S_f = np.diag([1.0, 0.5, 0.2, 0.1]), np.diag([0.5, 1.0]), 200.0 * np.eye(4)
    z_f = np.array([1.0, -0.5, 0.0, 0.3])
    limits = (u_eq - bound, u_eq + bound)
    return lin, Q, R, S_f, z_f, (x_eq, u_eq), limits, np.full(4, -np.inf), rng


def first_moves(mpc, x_eq, states, dt):
    return [np.asarray(mpc(k * dt, x_eq + dx)).copy() for k, dx in enumerate(states)]


@pytest.mark.parametrize("inner, block", [("lqr", 1), ("terminal_lq", 1), ("terminal_lq", 4)])
def test_unconstrained_plan_is_the_plain_mpc_optimum(inner, block):
    """No bound binds: the closed-loop parametrisation reaches the plain MPC's optimum. With the constant
    LQR gain and one sample per block the correction set is the input set (a bijection); with the terminal LQ
    inner law the optimal correction is zero, so any blocking reaches it."""
    lin, Q, R, S_f, z_f, eq, limits, x_min, rng = linear_case(bound=1e3)
    t_f, dt = 12.0, 1.0
    states = [0.3 * rng.standard_normal(4) for _ in range(3)]
    plain = ShrinkingHorizonMPC(lin, Q, R, S_f, z_f, eq, t_f, dt, limits, x_min, **ACCURATE)
    pre = PrestabilisedMPC(lin, Q, R, S_f, z_f, eq, t_f, dt, limits, x_min, block=block, inner=inner, **ACCURATE)
    # the calls at t = dt, 2 dt solve the QP with earlier blocks pinned (block = 1) against a fresh plain QP
    for u_plain, u_pre in zip(first_moves(plain, eq[0], states, dt), first_moves(pre, eq[0], states, dt)):
        np.testing.assert_allclose(u_pre, u_plain, rtol=RTOL, atol=RTOL * np.abs(u_plain).max())
    assert all(s.success for s in pre.steps)
    if inner == "terminal_lq":
        np.testing.assert_allclose(pre.corrections[0], 0.0, atol=1e-6 * np.abs(u_plain).max())
    # the plan's cost is the plain MPC's optimum of the same index (exactly sampled, both)
    assert pre.steps[0].cost == pytest.approx(plain.steps[0].cost, rel=1e-6)


def test_binding_bounds_give_the_plain_constrained_optimum():
    """Bounds on every sample (block = 1, every sample checked): the same constrained QP as the plain MPC."""
    lin, Q, R, S_f, z_f, eq, limits, x_min, rng = linear_case(bound=0.4)
    t_f, dt = 12.0, 1.0
    states = [0.3 * rng.standard_normal(4) for _ in range(3)]
    plain = ShrinkingHorizonMPC(lin, Q, R, S_f, z_f, eq, t_f, dt, limits, x_min, **ACCURATE)
    pre = PrestabilisedMPC(lin, Q, R, S_f, z_f, eq, t_f, dt, limits, x_min, block=1, **ACCURATE)
    for u_plain, u_pre in zip(first_moves(plain, eq[0], states, dt), first_moves(pre, eq[0], states, dt)):
        np.testing.assert_allclose(u_pre, u_plain, rtol=RTOL, atol=1e-7)
    plan = pre.steps[0].predicted_u
    lo, hi = limits
    assert np.all(plan >= lo - 1e-7) and np.all(plan <= hi + 1e-7)
    assert np.any(np.isclose(plan, lo, atol=1e-7) | np.isclose(plan, hi, atol=1e-7)), "the bounds must bind"
    free = PrestabilisedMPC(lin, Q, R, S_f, z_f, eq, t_f, dt, (lo - 1e3, hi + 1e3), x_min, block=1, **ACCURATE)
    free(0.0, eq[0] + states[0])
    assert pre.steps[0].cost > free.steps[0].cost


def test_blocked_plan_respects_the_bounds_and_costs_more():
    """Move blocking with bounds at every sample: feasible plan inside the bounds, cost >= the unblocked optimum."""
    lin, Q, R, S_f, z_f, eq, limits, x_min, rng = linear_case(bound=0.4)
    x0 = eq[0] + 0.3 * rng.standard_normal(4)
    costs = {}
    for block in (1, 3):
        mpc = PrestabilisedMPC(lin, Q, R, S_f, z_f, eq, 12.0, 1.0, limits, x_min, block=block, check_every=1, **ACCURATE)
        u = mpc(0.0, x0)
        st = mpc.steps[0]
        assert st.success and mpc.n_blocks == 12 // block
        # the plan's corrections c_i = δu_i + K δx_i at the block starts, replayed sample by sample on the ZOH model:
        # every total input is within the bounds and the block-start states are the plan's
        C = st.predicted_u - eq[1] + (st.predicted_x[:-1] - eq[0]) @ mpc.K.T
        Ad, Bd = discretize_zoh(lin.A, lin.B, 1.0)
        dx, us = x0 - eq[0], []
        for k in range(12):
            if k % block == 0:
                np.testing.assert_allclose(dx + eq[0], st.predicted_x[k // block], atol=1e-9)
            du = -mpc.K @ dx + C[k // block]
            us.append(du + eq[1])
            dx = Ad @ dx + Bd @ du
        us = np.array(us)
        assert np.all(us >= limits[0] - 1e-6) and np.all(us <= limits[1] + 1e-6)
        np.testing.assert_allclose(us[0], u, atol=1e-9)
        costs[block] = st.cost
    assert costs[3] >= costs[1] * (1 - 1e-9)


def test_sampled_inner_gain_stabilises_where_the_continuous_gain_does_not():
    """On the paper model the continuous Bryson LQR gain (closed-loop poles to -21 rad/s) is unstable when held
    for 2 s; the sampled LQR gain of the same weights is stable, and the constructor refuses the former."""
    model, eq, lin = n1("aero")
    Qb, R, S_f = maneuver_weights(model, eq.x, TERMINAL_LIMITS)
    Ad, Bd = discretize_zoh(lin.A, lin.B, 2.0)
    K_c = lqr(lin.A, lin.B, Qb, R).K
    K_d = sampled_lqr_gain(lin.A, lin.B, Qb, R, 2.0)
    assert np.max(np.abs(np.linalg.eigvals(Ad - Bd @ K_c))) > 10.0
    assert np.max(np.abs(np.linalg.eigvals(Ad - Bd @ K_d))) < 1.0
    x_min = np.full(model.nx, -np.inf)
    with pytest.raises(ControlDesignError, match="`K` must stabilise"):
        PrestabilisedMPC(lin, 1e-3 * Qb, R, S_f, np.zeros(model.nx), eq, 20.0, 2.0,
                         ActuatorLimits.symmetric(np.radians([10.0] * 3)), x_min, K=K_c)


def aero_run():
    """A short saturating aero maneuver on the nonlinear paper model (theta_1, phi_1 +0.5 deg in 400 s, 20 blocks)."""
    model, eq, lin = n1("aero")
    Qb, R, S_f = maneuver_weights(model, eq.x, TERMINAL_LIMITS)
    z_f = np.zeros(model.nx)
    z_f[[model.state_names.index("theta_1"), model.state_names.index("phi_1")]] = np.radians(0.5)
    x_min = np.full(model.nx, -np.inf)
    x_min[model.idx_eps_all] = 0.0
    limits = ActuatorLimits.symmetric(np.radians([10.0] * 3))
    mpc = PrestabilisedMPC(lin, 1e-3 * Qb, R, S_f, z_f, eq, 400.0, 2.0, limits, x_min, block=10)
    return simulate(model, eq.x, 400.0, mpc, dt_output=5.0, limits=limits), mpc, limits


def test_aero_closed_loop_repeats_bit_for_bit():
    """Deterministic OSQP settings (fixed rho adaptation interval, no time limit): two runs are identical."""
    first, mpc1, limits = aero_run()
    second, mpc2, _ = aero_run()
    assert first.success and second.success and all(s.success for s in mpc1.steps)
    assert np.array_equal(first.x, second.x) and np.array_equal(first.u_applied, second.u_applied)
    assert np.array_equal(np.array(mpc1.corrections), np.array(mpc2.corrections))
    assert [s.iterations for s in mpc1.steps] == [s.iterations for s in mpc2.steps]
    assert np.all(np.abs(first.u_commanded) <= limits.u_max + 1e-15)  # the MPC itself respects the limits
    assert np.abs(first.u_commanded).max() == pytest.approx(np.radians(10.0)), "the run should saturate"


def test_first_qp_starts_from_the_nominal_plan(monkeypatch):
    """The first QP of a flight is warm-started from the nominal plan (solved at 1e-9 by the constructor). On the
    ablation's fast 2 deg maneuver at +-10 deg (massless tether, terminal weight 2 x S_f, target states 5 x more)
    a cold start at the flight's 1e-5 leaves the first input more than 1 % of the bound range off the exact QP's
    (measured 10.3 %); from the nominal plan it is within 0.01 %, from x_eq and from a perturbed state, and again
    after a reset that follows a flight (OSQP's own last iterate is then another block's)."""
    model = build_model(paper_1994(), 1, "aero", tether_mass="none")
    eq = find_equilibrium(model)
    lin = linearize(model, eq)
    Qb, R, S_f = maneuver_weights(model, eq.x, TERMINAL_LIMITS)
    target = np.isin(model.state_names, ["theta_1", "phi_1"])
    z_f = np.where(target, np.radians(2.0), 0.0)
    x_min = np.where(np.isin(np.arange(model.nx), model.idx_eps_all), 0.0, -np.inf)
    Q_inner = 1e-3 * Qb
    att = [model.state_names.index(s) for s in ("Phi", "Theta", "Psi", "p", "q", "r")]
    Q_inner[att, att] = Qb[att, att]
    limits = ActuatorLimits.symmetric(np.radians([10.0] * 3))
    make = lambda **kw: PrestabilisedMPC(lin, 1e-3 * Qb, R, 2.0 * target_weighted(S_f, target, 5.0), z_f, eq, 1000.0, 2.0, limits,  # noqa: E731
                                         x_min, block=17, inner_weights=(Q_inner, R), **kw)
    span = 2 * np.radians(10.0)
    for dtheta in (0.0, 5.0):
        x0 = eq.x.copy()
        x0[model.state_names.index("Theta")] += np.radians(dtheta)
        mpc, u_exact = make(), make(**ACCURATE)(0.0, x0)
        u = mpc(0.0, x0)
        assert np.max(np.abs(u - u_exact)) <= 1e-4 * span, (dtheta, np.degrees(u), np.degrees(u_exact))
        mpc(34.0, x0 + 0.1 * (lin.A @ (x0 - eq.x)))  # a second block, then a new flight
        mpc.reset()
        assert np.array_equal(mpc(0.0, x0), u)
    monkeypatch.setattr(prestabilised_mpc, "_NOMINAL_EPS", 1e-5)  # the nominal solve as cold as the flight's
    monkeypatch.setattr(prestabilised_mpc, "_NOMINAL_MAX_ITER", 10_000)
    assert np.max(np.abs(make()(0.0, eq.x) - make(**ACCURATE)(0.0, eq.x))) > 1e-2 * span


def test_osqp_settings_are_not_timing_dependent():
    """What OSQP actually holds: rho adapted on an iteration count, no time limit below OSQP's 1e10 s default."""
    lin, Q, R, S_f, z_f, eq, limits, x_min, _ = linear_case(bound=1.0)
    held = PrestabilisedMPC(lin, Q, R, S_f, z_f, eq, 4.0, 1.0, limits, x_min)._qp.solver.settings
    assert held.adaptive_rho_interval > 0 and held.adaptive_rho == 1
    assert held.time_limit >= 1e10


@pytest.mark.parametrize("n_samples, n_blocks", [(1500, 30), (500, 30), (10, 10), (10, 3), (7, 1)])
def test_shrinking_blocks_partition_the_maneuver(n_samples, n_blocks):
    lengths = shrinking_blocks(n_samples, n_blocks)
    assert len(lengths) == n_blocks and sum(lengths) == n_samples and min(lengths) >= 1
    assert all(a >= b for a, b in zip(lengths, lengths[1:])), "non-increasing toward the end"


def test_given_block_lengths_are_used():
    """A block sequence: the QP is solved at the start of each block and nowhere else."""
    lin, Q, R, S_f, z_f, eq, limits, x_min, _ = linear_case(bound=1e3)
    mpc = PrestabilisedMPC(lin, Q, R, S_f, z_f, eq, 10.0, 1.0, limits, x_min, block=(5, 3, 2))
    for k in range(10):
        mpc(float(k), eq[0])
    assert mpc.block_lengths == (5, 3, 2) and len(mpc.steps) == 3
