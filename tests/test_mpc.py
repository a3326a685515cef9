"""Tests of tether_ocp.mpc: exact discretization, LQ equivalence, constraints, a second solver,
warm starts, closed loop, infeasibility and argument checks."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from tether_ocp.errors import ControlDesignError, ParameterError, ShapeError
from tether_ocp.mpc import LinearMPC, MPCStep, discretize_cost, discretize_zoh
from tether_ocp.shrinking_mpc import TIGHT_ACCURACY, ShrinkingHorizonMPC

# OSQP settings for "exact" comparisons: ADMM to 1e-8 (below ~1e-9 ADMM can stall on round-off)
# followed by polishing (an active-set KKT solve with iterative refinement). On the LQ problems
# below polishing succeeds and the first move matches the Riccati recursion to ~1e-15 relative;
# without it, ADMM at 1e-6 gives ~1e-7 and at 1e-4 ~1e-5 (measured). So 1e-5 relative asserts the
# QP is the LQ problem (any modelling error, e.g. a wrong sign or a missing factor 2 in the cross
# term, shows at O(1)) while leaving orders of margin for conditioning.
TIGHT = dict(eps_abs=1e-8, eps_rel=1e-8, polish=True, max_iter=100_000)


def random_system(n: int, m: int, seed: int, *, unstable: bool = True):
    """A random controllable continuous system with (optionally) one unstable real mode."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) / np.sqrt(n)
    A -= (np.max(np.linalg.eigvals(A).real) - (0.3 if unstable else -0.2)) * np.eye(n)
    B = rng.standard_normal((n, m))
    return A, B, rng


def backward_riccati(Ad, Bd, Q, R, N, P_terminal, horizon):
    """Gains K_0..K_{H-1} of the finite-horizon discrete LQ problem (cross weight N), by recursion."""
    P = P_terminal
    gains = []
    for _ in range(horizon):
        K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad + N.T)
        P = Q + Ad.T @ P @ Ad - (Ad.T @ P @ Bd + N) @ K
        P = 0.5 * (P + P.T)
        gains.append(K)
    return gains[::-1]


# ---------------------------------------------------------------- discretization
def test_zoh_double_integrator_closed_form():
    dt = 0.7
    Ad, Bd = discretize_zoh([[0, 1], [0, 0]], [[0], [1]], dt)  # singular A: no A^-1 in the formula
    np.testing.assert_allclose(Ad, [[1, dt], [0, 1]], rtol=0, atol=1e-14)
    np.testing.assert_allclose(Bd, [[dt**2 / 2], [dt]], rtol=0, atol=1e-14)


def test_zoh_matches_quadrature():
    A, B, _ = random_system(5, 2, seed=1)
    dt = 0.9
    Ad, Bd = discretize_zoh(A, B, dt)
    integral, _ = scipy.integrate.quad_vec(lambda s: scipy.linalg.expm(A * s) @ B, 0.0, dt, epsabs=1e-13)
    np.testing.assert_allclose(Ad, scipy.linalg.expm(A * dt), rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(Bd, integral, rtol=1e-9, atol=1e-12)  # quad_vec accuracy


def test_sampled_cost_matches_quadrature():
    """Van Loan's blocks equal the integral of the cost along the exact ZOH response."""
    A, B, rng = random_system(4, 2, seed=2)
    Q = np.diag([1.0, 2.0, 0.5, 0.0])
    R = np.array([[2.0, 0.3], [0.3, 1.0]])
    dt = 0.8
    Qd, Rd, Nd = discretize_cost(A, B, Q, R, dt)
    n, m = B.shape
    F = np.zeros((n + m, n + m))
    F[:n, :n], F[:n, n:] = A, B
    W = scipy.linalg.block_diag(Q, R)
    integral, _ = scipy.integrate.quad_vec(lambda s: scipy.linalg.expm(F.T * s) @ W @ scipy.linalg.expm(F * s), 0, dt, epsabs=1e-13)
    np.testing.assert_allclose(np.block([[Qd, Nd], [Nd.T, Rd]]), integral, rtol=1e-9, atol=1e-12)
    # plug in: one sample's cost from a given (x0, u0)
    x0, u0 = rng.standard_normal(n), rng.standard_normal(m)
    cost, _ = scipy.integrate.quad_vec(
        lambda s: (lambda z: z @ W @ z)(scipy.linalg.expm(F * s) @ np.concatenate([x0, u0])), 0, dt, epsabs=1e-13
    )
    assert x0 @ Qd @ x0 + 2 * x0 @ Nd @ u0 + u0 @ Rd @ u0 == pytest.approx(cost, rel=1e-9)


def test_sampled_cost_dare_converges_to_care_second_order():
    """With the exactly sampled cost, the discrete Riccati solution tends to the continuous one as dt -> 0.

    Holding the input over a sample restricts the control by O(dt); since the continuous optimum is
    stationary with respect to the control, the value (hence P) changes by O(dt^2): halving dt
    divides the error by ~4.
    """
    A, B, _ = random_system(3, 1, seed=3)
    Q, R = np.eye(3), np.eye(1)
    Pc = scipy.linalg.solve_continuous_are(A, B, Q, R)
    errors = []
    for dt in (0.04, 0.02, 0.01):
        Ad, Bd = discretize_zoh(A, B, dt)
        Qd, Rd, Nd = discretize_cost(A, B, Q, R, dt)
        Pd = scipy.linalg.solve_discrete_are(Ad, Bd, Qd, Rd, s=Nd)
        errors.append(np.linalg.norm(Pd - Pc) / np.linalg.norm(Pc))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    np.testing.assert_allclose(ratios, 4.0, rtol=0.02)


# ---------------------------------------------------------------- equivalence with LQ
@pytest.mark.parametrize("bounds", ["none", "huge"])
@pytest.mark.parametrize("cross", [False, True])
def test_first_move_equals_finite_horizon_lq(bounds, cross):
    n, m, H, dt = 4, 2, 15, 0.2
    A, B, rng = random_system(n, m, seed=4)
    Q = np.diag([3.0, 1.0, 0.0, 2.0])
    R = np.array([[1.0, 0.2], [0.2, 0.5]])
    N = 0.1 * rng.standard_normal((n, m)) if cross else np.zeros((n, m))
    N[2] = 0.0  # Q[2, 2] = 0: a cross term there would make the stage cost indefinite
    L = rng.standard_normal((n, n))
    P_terminal = L @ L.T  # an arbitrary positive semidefinite terminal weight
    x_eq, u_eq = rng.standard_normal(n), rng.standard_normal(m)  # deviations must be handled inside
    box = {} if bounds == "none" else dict(u_min=u_eq - 1e6, u_max=u_eq + 1e6, x_min=x_eq - 1e6, x_max=x_eq + 1e6)
    mpc = LinearMPC(A, B, Q, R, dt=dt, horizon=H, x_eq=x_eq, u_eq=u_eq, N=N if cross else None,
                    terminal=P_terminal, **box, **TIGHT)
    K0 = backward_riccati(mpc.Ad, mpc.Bd, Q, R, N, P_terminal, H)[0]
    for _ in range(3):
        x = x_eq + rng.standard_normal(n)
        step = mpc.step(x)
        assert step.success, step.status
        expected = u_eq - K0 @ (x - x_eq)
        np.testing.assert_allclose(step.u - u_eq, expected - u_eq, rtol=1e-5, atol=1e-8 * np.abs(expected - u_eq).max())


def test_riccati_terminal_gives_infinite_horizon_lqr_move():
    """With P = DARE solution the Riccati recursion is stationary, so u_0 = u_eq - K_inf (x - x_eq)."""
    n, m = 5, 2
    A, B, rng = random_system(n, m, seed=5)
    Q, R = np.eye(n), np.diag([1.0, 3.0])
    mpc = LinearMPC(A, B, Q, R, dt=0.1, horizon=4, x_eq=np.zeros(n), u_eq=np.zeros(m), **TIGHT)
    Ad, Bd = mpc.Ad, mpc.Bd
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    np.testing.assert_allclose(mpc.terminal_cost, P, rtol=1e-12)
    x = rng.standard_normal(n)
    step = mpc.step(x)
    np.testing.assert_allclose(step.u, -K @ x, rtol=1e-5)
    # the plan is the LQR closed-loop trajectory
    np.testing.assert_allclose(step.predicted_x[1], (Ad - Bd @ K) @ x, rtol=1e-5)
    np.testing.assert_allclose(step.cost, x @ P @ x, rtol=1e-5)


def test_tracking_a_steady_reference_is_lq_about_it():
    """For a steady pair (r, s) of the discrete model, the first move is s - K_0 (x - r)."""
    n, m, H = 4, 2, 10
    A, B, rng = random_system(n, m, seed=6)
    Q, R = np.eye(n), np.eye(m)
    x_eq, u_eq = np.zeros(n), np.zeros(m)
    mpc = LinearMPC(A, B, Q, R, dt=0.3, horizon=H, x_eq=x_eq, u_eq=u_eq, **TIGHT)
    s = rng.standard_normal(m)
    r = np.linalg.solve(np.eye(n) - mpc.Ad, mpc.Bd @ s)
    K = backward_riccati(mpc.Ad, mpc.Bd, Q, R, np.zeros((n, m)), mpc.terminal_cost, H)[0]
    x = rng.standard_normal(n)
    for x_ref, u_ref in [(r, s), (np.tile(r, (H + 1, 1)), np.tile(s, (H, 1)))]:
        step = mpc.step(x, x_ref=x_ref, u_ref=u_ref)
        np.testing.assert_allclose(step.u, s - K @ (x - r), rtol=1e-5)
    regulate = mpc.step(x)  # references dropped again: back to regulation about (x_eq, u_eq)
    np.testing.assert_allclose(regulate.u, -K @ x, rtol=1e-5)


# ---------------------------------------------------------------- constraints
def constrained_case(seed=7, H=12):
    n, m = 4, 2
    A, B, rng = random_system(n, m, seed=seed)
    Q, R = np.eye(n), 0.1 * np.eye(m)
    x_eq, u_eq = np.array([0.5, 0, 0, 0]), np.array([0.2, -0.1])
    bounds = dict(u_min=[-0.3, -0.5], u_max=[0.5, 0.4], x_min=[0.0, -np.inf, -np.inf, -np.inf], x_max=[np.inf, 0.8, np.inf, np.inf])
    x = x_eq + np.array([1.0, 0.7, -0.8, 0.6])
    return A, B, Q, R, x_eq, u_eq, bounds, x, H


def test_bounds_hold_and_cost_exceeds_unconstrained():
    A, B, Q, R, x_eq, u_eq, bounds, x, H = constrained_case()
    mpc = LinearMPC(A, B, Q, R, dt=0.2, horizon=H, x_eq=x_eq, u_eq=u_eq, **bounds, eps_abs=1e-6, eps_rel=1e-6)
    free = LinearMPC(A, B, Q, R, dt=0.2, horizon=H, x_eq=x_eq, u_eq=u_eq, **TIGHT)
    step, free_step = mpc.step(x), free.step(x)
    assert step.success and free_step.success
    tol = 1e-5  # OSQP primal residual <= eps_abs + eps_rel * max|.| ~ 1e-5 at these magnitudes
    U, X = step.predicted_u, step.predicted_x
    assert np.all(U >= np.asarray(bounds["u_min"])) and np.all(U <= np.asarray(bounds["u_max"]))  # clipped: exact
    assert np.all(X[1:] >= np.asarray(bounds["x_min"]) - tol) and np.all(X[1:] <= np.asarray(bounds["x_max"]) + tol)
    np.testing.assert_allclose(X[0], x)
    np.testing.assert_allclose(X[1:] - x_eq, (X[:-1] - x_eq) @ mpc.Ad.T + (U - u_eq) @ mpc.Bd.T, atol=tol)
    # the bounds are really active here, and constraining costs something
    assert np.any(np.isclose(U, bounds["u_max"], atol=tol) | np.isclose(U, bounds["u_min"], atol=tol))
    assert np.min(X[1:, 0]) < tol or np.max(X[1:, 1]) > 0.8 - tol
    assert not np.all(np.isclose(free_step.predicted_u, U, atol=1e-3))
    assert step.cost >= free_step.cost * (1 - 1e-6)


def test_osqp_agrees_with_ipopt_on_constrained_tracking():
    """The same QP written independently with casadi.Opti and solved by Ipopt."""
    A, B, Q, R, x_eq, u_eq, bounds, x, H = constrained_case(H=10)
    n, m = B.shape
    t = np.arange(H + 1)
    x_ref = x_eq + np.outer(0.2 * np.sin(0.4 * t), [1, 0.5, 0, -1])  # a maneuver target, per stage
    u_ref = u_eq + np.outer(0.1 * np.cos(0.3 * t[:-1]), [1, -1])
    mpc = LinearMPC(A, B, Q, R, dt=0.2, horizon=H, x_eq=x_eq, u_eq=u_eq, **bounds, **TIGHT)
    step = mpc.step(x, x_ref=x_ref, u_ref=u_ref)
    assert step.success and step.state_constrained  # the QP with the state-bound rows was needed

    opti = ca.Opti()
    X, U = opti.variable(n, H + 1), opti.variable(m, H)
    Ad, Bd, P = mpc.Ad, mpc.Bd, mpc.terminal_cost
    J = 0
    for k in range(H):
        ex, eu = X[:, k] - x_ref[k], U[:, k] - u_ref[k]
        J += ca.bilin(Q, ex, ex) + ca.bilin(R, eu, eu)
        opti.subject_to(X[:, k + 1] - x_eq == Ad @ (X[:, k] - x_eq) + Bd @ (U[:, k] - u_eq))
        opti.subject_to(opti.bounded(bounds["u_min"], U[:, k], bounds["u_max"]))
        opti.subject_to(X[0, k + 1] >= 0.0)
        opti.subject_to(X[1, k + 1] <= 0.8)
    eN = X[:, H] - x_ref[H]
    opti.minimize(J + ca.bilin(P, eN, eN))
    opti.subject_to(X[:, 0] == x)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "tol": 1e-12, "sb": "yes"})
    sol = opti.solve()
    # both solvers at ~1e-9: agreement to 1e-4 (the brief's figure) holds with room to spare
    np.testing.assert_allclose(step.predicted_u, np.atleast_2d(sol.value(U)).T, atol=1e-4)
    np.testing.assert_allclose(step.predicted_x, sol.value(X).T, atol=1e-4)
    assert step.cost == pytest.approx(sol.value(opti.f), rel=1e-6)


# ---------------------------------------------------------------- the two solvers: DAQP (condensed, default) and OSQP (sparse)
def test_daqp_condensed_qp_equals_tight_osqp_sparse_qp_where_bounds_bind():
    """The condensed QP solved by DAQP has the optimum of the sparse QP solved by OSQP at eps 1e-9 with
    polishing: same plan, states and cost, with input and state bounds active and per-stage references
    (the linear cost's condensed form), over a closed loop (DAQP warm-started from its last working set)."""
    A, B, Q, R, x_eq, u_eq, bounds, x, H = constrained_case(H=10)
    t = np.arange(H + 1)
    x_ref = x_eq + np.outer(0.2 * np.sin(0.4 * t), [1, 0.5, 0, -1])
    u_ref = u_eq + np.outer(0.1 * np.cos(0.3 * t[:-1]), [1, -1])
    args = dict(dt=0.2, horizon=H, x_eq=x_eq, u_eq=u_eq, **bounds)
    dense = LinearMPC(A, B, Q, R, **args)
    sparse = LinearMPC(A, B, Q, R, **args, solver="osqp", eps_abs=1e-9, eps_rel=1e-9, polish=True, max_iter=200_000)
    assert dense.solver == "daqp" and dense._relaxed is None  # the default builds no OSQP problem
    saturated = constrained = 0
    for k in range(8):
        refs = (x_ref, u_ref) if k % 2 else (None, None)  # references on and off: the linear cost changes
        a, b = dense.step(x, *refs), sparse.step(x, *refs)
        assert a.success and b.success and a.status == "solved" and a.message == ""
        # 1e-6: the agreement asked for; OSQP at 1e-9 with polishing lands within ~1e-9 here
        np.testing.assert_allclose(a.predicted_u, b.predicted_u, rtol=0, atol=1e-6)
        np.testing.assert_allclose(a.predicted_x, b.predicted_x, rtol=0, atol=1e-6)
        assert a.cost == pytest.approx(b.cost, rel=1e-7)
        saturated += bool(np.any(np.isclose(a.predicted_u, bounds["u_max"], atol=1e-9) |
                                 np.isclose(a.predicted_u, bounds["u_min"], atol=1e-9)))
        constrained += a.state_constrained
        x = x_eq + dense.Ad @ (x - x_eq) + dense.Bd @ (a.u - u_eq)
    assert saturated >= 2 and constrained >= 1  # both kinds of bound shaped some of these optima
    assert dense.history[-1].iterations < dense.history[0].iterations  # the working set carried over


def test_daqp_failure_is_a_step_with_status_and_message():
    """Infeasible state bound (scalar ẋ = x + u, |u| <= 1, x >= 0 from x = -2): DAQP's exit flag -1 is a
    failed step naming the solver, not an exception; the next feasible step is solved from a fresh model."""
    mpc = LinearMPC([[1.0]], [[1.0]], [[1.0]], [[1.0]], dt=0.1, horizon=5, x_eq=[0.0], u_eq=[0.0],
                    u_min=-1.0, u_max=1.0, x_min=0.0)
    bad = mpc.step([-2.0])
    assert not bad.success and bad.status == "primal infeasible"
    assert "DAQP exit flag -1" in bad.message and np.isnan(bad.cost)
    good = mpc.step([0.5])
    assert good.success and good.predicted_x[1:, 0].min() >= -1e-12
    osqp = LinearMPC([[1.0]], [[1.0]], [[1.0]], [[1.0]], dt=0.1, horizon=5, x_eq=[0.0], u_eq=[0.0],
                     u_min=-1.0, u_max=1.0, x_min=0.0, solver="osqp").step([-2.0])
    assert not osqp.success and "OSQP" in osqp.message and "infeasible" in osqp.status


# ---------------------------------------------------------------- warm start, vectors only
class _PublicOnly:
    """Stands in for the `osqp.OSQP` object of a `_mpc_qp.QP` after setup: forwards the public per-solve
    methods and records which vectors each `update` passes; any other attribute (the compiled
    `_solver`, a matrix or rho update, settings, setup) fails the test."""

    def __init__(self, solver, calls):
        self._osqp, self._calls = solver, calls

    def update(self, **kw):
        self._calls.append(sorted(kw))
        return self._osqp.update(**kw)

    def warm_start(self, x=None, y=None):
        return self._osqp.warm_start(x=x, y=y)

    def solve(self, raise_error=None):
        assert raise_error is False  # explicit: no deprecation warning, failures reported by status
        return self._osqp.solve(raise_error=False)

    def __getattr__(self, name):
        pytest.fail(f"OSQP `{name}` used per step")


def test_warm_start_reuses_solver_and_updates_only_vectors():
    """Per step only OSQP's public update (vectors only), warm_start and solve are called."""
    A, B, Q, R, x_eq, u_eq, bounds, x, H = constrained_case(H=20)
    mpc = LinearMPC(A, B, Q, R, dt=0.2, horizon=H, x_eq=x_eq, u_eq=u_eq, **bounds, eps_abs=1e-5, eps_rel=1e-5,
                    warm_start="previous", solver="osqp")  # OSQP-specific: its public per-step calls
    qps = [mpc._relaxed, mpc._full]  # the QP without and with the state-bound rows
    solvers = [qp.solver for qp in qps]
    calls = []
    for qp in qps:
        qp.solver = _PublicOnly(qp.solver, calls)
    first, second = mpc.step(x), mpc.step(x)
    assert first.success and second.success
    assert second.iterations < first.iterations / 5  # started at the solution: one or two termination checks
    np.testing.assert_allclose(second.u, first.u, atol=1e-4)
    n_before_ref = len(calls)
    mpc.step(x, x_ref=x_eq + 0.1)
    mpc.step(x)
    assert [qp.solver._osqp for qp in qps] == solvers
    assert calls and all(set(c) <= {"q", "l", "u"} for c in calls)  # no Px/Ax: the factorization is kept
    assert all(c == ["l", "u"] for c in calls[:n_before_ref])  # q passed only when it changes
    assert any("q" in c for c in calls[n_before_ref:])


def test_from_linear_system_is_the_raw_matrix_controller():
    """`LinearMPC.from_linear_system(lin, ...)` equals the raw-matrix form on lin's matrices and operating point."""
    from types import SimpleNamespace

    A, B, Q, R, x_eq, u_eq, bounds, x, H = constrained_case(H=15)
    lin = SimpleNamespace(A=A, B=B, x_eq=x_eq, u_eq=u_eq, state_names=tuple(f"x{i}" for i in range(4)),
                          input_names=("u0", "u1"))
    raw = LinearMPC(A, B, Q, R, dt=0.2, horizon=H, x_eq=x_eq, u_eq=u_eq, **bounds)
    wrapped = LinearMPC.from_linear_system(lin, Q, R, dt=0.2, horizon=H, **bounds)
    assert wrapped.state_names == lin.state_names and wrapped.input_names == ("u0", "u1") and raw.state_names is None
    for _ in range(10):
        a, b = raw.step(x), wrapped.step(x)
        assert (a.success, a.status, a.iterations, a.state_constrained) == (b.success, b.status, b.iterations, b.state_constrained)
        np.testing.assert_array_equal(a.predicted_u, b.predicted_u)
        x = raw.Ad @ (x - x_eq) + raw.Bd @ (a.u - u_eq) + x_eq
    with pytest.raises(ParameterError, match=r"`x_eq` comes from `lin`"):
        LinearMPC.from_linear_system(lin, Q, R, dt=0.2, horizon=H, x_eq=x_eq)


@pytest.mark.parametrize("cross", [False, True])
def test_shifted_warm_start_is_the_next_optimum_for_the_nominal_model(cross):
    """Principle of optimality: with the Riccati terminal cost, an input bound active early in the
    plan and an unclipped tail, the last plan advanced one stage with the move −K x_N appended
    (and the matching multipliers) is the optimum of the next QP at the predicted state."""
    n, m, H, dt = 4, 2, 15, 0.2
    A, B, rng = random_system(n, m, seed=11)
    Qc, Rc = np.eye(n), 0.1 * np.eye(m)
    Q, R, N = discretize_cost(A, B, Qc, Rc, dt) if cross else (Qc, Rc, None)
    x_eq, u_eq = np.zeros(n), np.zeros(m)
    mpc = LinearMPC(A, B, Q, R, dt=dt, horizon=H, x_eq=x_eq, u_eq=u_eq, N=N, u_min=-0.5, u_max=0.5, **TIGHT,
                    solver="osqp")  # the shifted primal-dual start is OSQP's
    x = 0.5 * rng.standard_normal(n)  # saturates the first ~6 moves
    first = mpc.step(x)
    assert first.success and np.any(np.abs(first.predicted_u[0]) > 0.5 - 1e-9)  # saturated now
    assert np.all(np.abs(first.predicted_u[-1]) < 0.4)  # ... but not at the tail
    zs, ys = (a.copy() for a in mpc._shifted(mpc._relaxed, mpc._q_zero))
    second = mpc.step(first.predicted_x[1])
    assert second.success
    z, y = mpc._relaxed.last
    np.testing.assert_allclose(zs, z, atol=1e-6)
    np.testing.assert_allclose(ys, y, atol=1e-6 * np.abs(y).max())


def test_osqp_settings_for_warm_started_steps():
    """The settings bench/mpc.py was measured with: termination checked every 4 iterations on the
    residuals only (no OSQP 1.x duality-gap test), adaptive rho only every 50 iterations, no polishing."""
    A, B, Q, R, x_eq, u_eq, bounds, x, H = constrained_case()
    mpc = LinearMPC(A, B, Q, R, dt=0.2, horizon=H, x_eq=x_eq, u_eq=u_eq, **bounds, solver="osqp")
    for qp in (mpc._relaxed, mpc._full):
        st = qp.solver.settings
        assert (st.check_termination, st.check_dualgap, st.warm_starting, st.polishing) == (4, 0, 1, 0)
        assert st.adaptive_rho and st.adaptive_rho_interval == 50
        assert (st.eps_abs, st.eps_rel) == (3e-5, 3e-5)
    inputs_only = LinearMPC(A, B, Q, R, dt=0.2, horizon=H, x_eq=x_eq, u_eq=u_eq, u_min=bounds["u_min"],
                            u_max=bounds["u_max"], warm_start="previous", solver="osqp")
    steps = [inputs_only.step(x) for _ in range(3)]  # the same QP again, started at its solution
    assert all(s.success for s in steps) and steps[0].iterations % 4 == 0
    assert steps[-1].iterations == 4  # stops at the first check


def test_inactive_state_bounds_skip_the_full_qp():
    """A relaxed optimum that satisfies the state bounds is the optimum: same move, no full solve."""
    A, B, Q, R, x_eq, u_eq, bounds, x, H = constrained_case()
    loose = dict(bounds, x_min=[-50.0, -np.inf, -np.inf, -np.inf], x_max=[np.inf, 50.0, np.inf, np.inf])
    with_rows = LinearMPC(A, B, Q, R, dt=0.2, horizon=H, x_eq=x_eq, u_eq=u_eq, **loose, **TIGHT)
    no_rows = LinearMPC(A, B, Q, R, dt=0.2, horizon=H, x_eq=x_eq, u_eq=u_eq, u_min=bounds["u_min"],
                        u_max=bounds["u_max"], **TIGHT)
    a, b = with_rows.step(x), no_rows.step(x)
    assert a.success and not a.state_constrained
    np.testing.assert_allclose(a.predicted_u, b.predicted_u, atol=1e-9)


def pendulum_run(warm_start: str, x0=(0.8, 0.0), steps=150, solver="daqp"):
    """Inverted-pendulum-like plant ẋ1 = x2, ẋ2 = x1 + u with |u| <= 1, MPC in closed loop."""
    A, B = np.array([[0.0, 1.0], [1.0, 0.0]]), np.array([[0.0], [1.0]])
    mpc = LinearMPC(A, B, np.eye(2), 0.1 * np.eye(1), dt=0.1, horizon=25, x_eq=np.zeros(2), u_eq=np.zeros(1),
                    u_min=-1.0, u_max=1.0, warm_start=warm_start, solver=solver)
    x = np.array(x0)
    for k in range(steps):
        x = mpc.Ad @ x + mpc.Bd @ mpc(k * mpc.sample_time, x)
    return mpc, x


def test_shifted_warm_start_saves_iterations_in_closed_loop():
    shifted, _ = pendulum_run("shift", solver="osqp")  # the primal-dual shift is OSQP's warm start
    previous, _ = pendulum_run("previous", solver="osqp")
    total = lambda m: sum(s.iterations for s in m.history)
    assert total(shifted) < 0.8 * total(previous)


# ---------------------------------------------------------------- closed loop
def test_closed_loop_unstable_with_saturation_converges():
    mpc, x = pendulum_run("shift")  # from x1 = 0.8: the null-controllable region of |u| <= 1 is |x1 + x2| < 1
    steps = mpc.history
    assert all(s.success for s in steps)
    assert sum(abs(s.u[0]) > 1 - 1e-9 for s in steps) >= 5  # saturated for a while
    assert np.linalg.norm(x) < 1e-4
    np.testing.assert_allclose(mpc.history_times, np.arange(150) * 0.1)


def test_closed_loop_12_state_random_system_converges():
    n, m = 12, 3
    A, B, rng = random_system(n, m, seed=8)
    mpc = LinearMPC(A, B, np.eye(n), np.eye(m), dt=0.2, horizon=20, x_eq=np.zeros(n), u_eq=np.zeros(m),
                    u_min=-1.0, u_max=1.0)
    x = 6.0 * rng.standard_normal(n) / np.sqrt(n)
    for k in range(120):
        x = mpc.Ad @ x + mpc.Bd @ mpc(0.2 * k, x)
    assert all(s.success for s in mpc.history)
    assert any(np.max(np.abs(s.u)) > 1 - 1e-9 for s in mpc.history)
    assert np.linalg.norm(x) < 1e-3


def test_controller_interface_uses_reference():
    A, B, Q, R, x_eq, u_eq, bounds, x, H = constrained_case(H=8)
    seen = []
    def reference(t):
        seen.append(t)
        return x_eq + 0.05 * t, None
    mpc = LinearMPC(A, B, Q, R, dt=0.2, horizon=H, x_eq=x_eq, u_eq=u_eq, reference=reference, **TIGHT)
    u = mpc(1.0, x)
    assert seen == [1.0] and u.shape == (2,) and mpc.sample_time == 0.2
    np.testing.assert_allclose(u, mpc.step(x, x_ref=x_eq + 0.05).u, rtol=1e-6)
    assert isinstance(mpc.history[0], MPCStep) and len(mpc.history) == 2
    mpc.reset()
    assert mpc.history == () and mpc.history_times.shape == (0,)


# ---------------------------------------------------------------- infeasibility and fallback
def test_infeasible_state_bound_reports_and_falls_back():
    """Scalar ẋ = x + u, |u| <= 1, x >= 0: from x = -2 the bound is out of reach within one sample."""
    mpc = LinearMPC([[1.0]], [[1.0]], [[1.0]], [[1.0]], dt=0.1, horizon=5, x_eq=[0.0], u_eq=[0.0],
                    u_min=-1.0, u_max=1.0, x_min=0.0)
    bad = mpc.step([-2.0])
    assert not bad.success and "infeasible" in bad.status
    assert bad.u.tolist() == [0.0]  # no plan yet: u_eq clipped to the bounds
    assert np.all(np.isnan(bad.predicted_x)) and np.isnan(bad.cost)

    good = mpc.step([0.5])
    assert good.success
    first, second = mpc.step([-2.0]), mpc.step([-2.0])
    assert not first.success and not second.success
    np.testing.assert_array_equal(first.u, good.predicted_u[1])  # the last plan, shifted
    np.testing.assert_array_equal(second.u, good.predicted_u[2])
    for _ in range(3):
        last = mpc.step([-2.0])
    np.testing.assert_array_equal(last.u, [0.0])  # plan exhausted after `horizon` samples
    assert mpc.step([0.5]).success  # and it recovers


def test_iteration_limit_does_not_raise():
    A, B, Q, R, x_eq, u_eq, bounds, x, H = constrained_case()
    mpc = LinearMPC(A, B, Q, R, dt=0.2, horizon=H, x_eq=x_eq, u_eq=u_eq, **bounds, max_iter=1)
    step = mpc.step(x)
    assert not step.success and step.status == "maximum iterations reached"
    np.testing.assert_array_equal(step.u, u_eq)


def test_u_eq_is_clipped_in_fallback():
    # u_eq within bounds is required, so clipping is a no-op there; check the fallback stays feasible
    mpc = LinearMPC([[1.0]], [[1.0]], [[1.0]], [[1.0]], dt=0.1, horizon=3, x_eq=[0.0], u_eq=[0.5],
                    u_min=0.5, u_max=1.0, x_min=0.0)
    step = mpc.step([-5.0])
    assert not step.success and 0.5 <= step.u[0] <= 1.0


# ---------------------------------------------------------------- bad input
def base_args(**changes):
    kw = dict(A=np.array([[0.0, 1.0], [0.0, 0.0]]), B=np.array([[0.0], [1.0]]), Q=np.eye(2), R=np.eye(1), dt=0.1, horizon=5,
              x_eq=np.zeros(2), u_eq=np.zeros(1))
    kw.update(changes)
    return kw


def make(**changes):
    kw = base_args(**changes)
    return LinearMPC(kw.pop("A"), kw.pop("B"), kw.pop("Q"), kw.pop("R"), **kw)


@pytest.mark.parametrize(
    "changes, error, match",
    [
        (dict(A=np.ones((2, 3))), ShapeError, r"`A` must be square"),
        (dict(B=np.ones((3, 1))), ShapeError, r"`B` must have shape \(2, "),
        (dict(Q=-np.eye(2)), ParameterError, r"`Q` must be positive semidefinite"),
        (dict(Q=np.array([[1.0, 1.0], [0.0, 1.0]])), ParameterError, r"`Q` must be symmetric"),
        (dict(R=np.zeros((1, 1))), ParameterError, r"`R` must be positive definite"),
        (dict(R=np.eye(2)), ShapeError, r"`R` must have shape \(1, 1\)"),
        (dict(dt=0.0), ParameterError, r"`dt` must be a positive finite number.*got 0.0"),
        (dict(dt=float("nan")), ParameterError, r"`dt` must be a positive"),
        (dict(horizon=0), ParameterError, r"`horizon` must be an integer >= 1; got 0"),
        (dict(horizon=2.5), ParameterError, r"`horizon` must be an integer >= 1; got 2.5"),
        (dict(horizon=True), ParameterError, r"`horizon` must be an integer"),
        (dict(x_eq=np.zeros(3)), ShapeError, r"`x_eq` must have shape \(2,\); got shape \(3,\)"),
        (dict(u_min=1.0, u_max=-1.0), ParameterError, r"`u_min` must be <= `u_max`.*1 > -1 at index 0"),
        (dict(u_min=0.5), ParameterError, r"`u_eq` must lie within \[`u_min`, `u_max`\]; got 0 outside"),
        (dict(x_min=[0.0, 0.1]), ParameterError, r"`x_eq` must lie within \[`x_min`, `x_max`\].*index 1"),
        (dict(x_min=[np.nan, 0.0]), ParameterError, r"`x_min` must not hold NaN"),
        (dict(x_max=[-np.inf, 1.0]), ParameterError, r"`x_max` may not be -inf"),
        (dict(N=np.ones((2, 1)) * 5), ParameterError, r"`\[\[Q, N\], \[N\^T, R\]\]` must be positive semidefinite"),
        (dict(terminal="lqr"), ParameterError, r"`terminal` must be 'riccati' or an \(n, n\) matrix; got 'lqr'"),
        (dict(terminal=-np.eye(2)), ParameterError, r"`terminal` must be positive semidefinite"),
        (dict(terminal=np.eye(3)), ShapeError, r"`terminal` must have shape \(2, 2\)"),
        (dict(eps_abs=-1.0), ParameterError, r"`eps_abs` must be a non-negative finite number; got -1.0"),
        (dict(eps_abs=0.0, eps_rel=0.0), ParameterError, r"must not both be 0"),
        (dict(max_iter=0), ParameterError, r"`max_iter` must be an integer >= 1"),
        (dict(polish="yes"), ParameterError, r"`polish` must be a bool"),
        (dict(reference=3), ParameterError, r"`reference` must be a callable"),
        (dict(warm_start="cold"), ParameterError, r"`warm_start` must be one of 'shift', 'previous'; got 'cold'"),
        (dict(solver="qpoases"), ParameterError, r"`solver` must be one of 'daqp', 'osqp'; got 'qpoases'"),
    ],
)
def test_bad_arguments_raise(changes, error, match):
    with pytest.raises(error, match=match):
        make(**changes)


def test_unstabilizable_riccati_terminal_raises():
    # an unstable mode (A = 1) the input cannot reach
    with pytest.raises(ControlDesignError, match=r"`terminal`='riccati' needs a stabilizing solution"):
        make(A=np.diag([1.0, -1.0]), B=np.array([[0.0], [1.0]]))


@pytest.mark.parametrize(
    "call, error, match",
    [
        (lambda m: m.step(np.zeros(3)), ShapeError, r"`x` must have shape \(2,\)"),
        (lambda m: m.step([np.nan, 0.0]), ParameterError, r"`x` must be finite"),
        (lambda m: m.step(np.zeros(2), x_ref=np.zeros((5, 2))), ShapeError, r"`x_ref` must have shape \(2,\) or \(6, 2\)"),
        (lambda m: m.step(np.zeros(2), u_ref=np.zeros((6, 1))), ShapeError, r"`u_ref` must have shape \(1,\) or \(5, 1\)"),
    ],
)
def test_bad_step_arguments_raise(call, error, match):
    mpc = make(A=np.array([[0.0, 1.0], [0.0, 0.0]]))
    with pytest.raises(error, match=match):
        call(mpc)


@pytest.mark.parametrize("fn", [lambda: discretize_zoh(np.eye(2), np.ones((2, 1)), -1.0),
                                lambda: discretize_cost(np.eye(2), np.ones((2, 1)), np.eye(2), -np.eye(1), 1.0)])
def test_discretization_checks(fn):
    with pytest.raises(ParameterError, match=r"`dt` must be a positive|`R` must be positive"):
        fn()


# ---------------------------------------------------------------- shrinking horizon
def test_shrinking_horizon_mpc_first_move_is_the_full_horizon_mpc():
    """At t = 0 the shrinking-horizon MPC is a LinearMPC over the whole maneuver with the sampled
    weights, terminal S_f and the target x_eq + z_f at the last stage; later the horizon shrinks to
    the remaining samples and the input bounds hold."""
    from types import SimpleNamespace

    A, B, Q, R, x_eq, u_eq, bounds, x, _ = constrained_case()
    lin = SimpleNamespace(A=A, B=B)
    S_f, z_f, t_f, dt = 50.0 * np.eye(4), np.array([0.3, 0.0, -0.2, 0.0]), 3.0, 0.2
    limits = SimpleNamespace(u_min=np.array(bounds["u_min"]), u_max=np.array(bounds["u_max"]))
    x_min = np.array(bounds["x_min"])
    mpc = ShrinkingHorizonMPC(lin, Q, R, S_f, z_f, (x_eq, u_eq), t_f, dt, limits, x_min)
    assert mpc.n_steps == 15 and mpc.sample_time == dt
    u0 = mpc(0.0, x)
    Qd, Rd, Nd = discretize_cost(A, B, Q + 1e-9 * np.eye(4), R, dt)
    full = LinearMPC(A, B, Qd, Rd, N=Nd, dt=dt, horizon=15, x_eq=x_eq, u_eq=u_eq, terminal=S_f, x_min=x_min,
                     u_min=limits.u_min, u_max=limits.u_max, **TIGHT_ACCURACY)
    x_ref = np.tile(x_eq, (16, 1))
    x_ref[-1] += z_f
    ref = full.step(x, x_ref)
    assert ref.success and mpc.steps[0].success
    np.testing.assert_array_equal(u0, ref.u)
    assert mpc.steps[0].cost == ref.cost
    for k in range(1, 20):  # past t_f the last one-move controller is reused
        x = full.Ad @ (x - x_eq) + full.Bd @ (u0 - u_eq) + x_eq
        u0 = mpc(k * dt, x)
        assert np.all(u0 >= limits.u_min - 1e-9) and np.all(u0 <= limits.u_max + 1e-9)
    assert [s.predicted_u.shape[0] for s in mpc.steps] == [*range(15, 0, -1), 1, 1, 1, 1, 1]
    assert mpc.setup_time > 0 and all(set(mpc.active(s)) <= {"control_bounds", "slack"} for s in mpc.steps)
    assert "control_bounds" in mpc.active(mpc.steps[0])  # the kick saturates the first move


# ---------------------------------------------------------------- on the package's tether model
def test_paper_model_closed_loop_with_slack_bound():
    """One-segment tether, aerodynamic control: a saturating libration disturbance is handled with
    ε ≥ 0 on the stretch and |δ| <= 0.35 rad, every step solves, and the LQR value x'Px decreases.

    (With |δ| <= 0.35 the slightly unstable libration is recoverable only up to ~60-80 m/s of
    in-plane swing rate in the linear model, for clipped LQR and MPC alike; 40 m/s is inside.)"""
    from tether_ocp import build_model, find_equilibrium, linearize, paper_1994
    from tether_ocp.weights import max_state_vector

    model = build_model(paper_1994(), n_segments=1, control="aero", tether_mass="none")
    eq = find_equilibrium(model)
    lin = linearize(model, eq)
    Q = np.diag(1.0 / max_state_vector(model, eq.x) ** 2)
    R = np.eye(3) / 0.35**2
    x_min = np.full(model.nx, -np.inf)
    x_min[model.idx_eps(1)] = 0.0
    mpc = LinearMPC(lin.A, lin.B, Q, R, dt=10.0, horizon=20, x_eq=eq.x, u_eq=eq.u,
                    u_min=eq.u - 0.35, u_max=eq.u + 0.35, x_min=x_min)
    dx = np.zeros(model.nx)
    dx[model.idx_v(1, 1)] = 40.0  # m/s in-plane swing rate (~4e-4 rad/s of libration)
    x = eq.x + dx
    P = mpc.terminal_cost
    value0 = dx @ P @ dx
    for k in range(150):
        u = mpc(10.0 * k, x)
        x = eq.x + mpc.Ad @ (x - eq.x) + mpc.Bd @ (u - eq.u)
    steps = mpc.history
    assert all(s.success for s in steps)
    assert sum(np.max(np.abs(s.u - eq.u)) > 0.35 - 1e-9 for s in steps) >= 3
    assert all(np.all(s.predicted_x[1:, model.idx_eps(1)] >= -1e-3) for s in steps)
    assert (x - eq.x) @ P @ (x - eq.x) < value0


# ---------------------------------------------------------------- issue 13: ShrinkingHorizonMPC checks at construction
def _shrinking_args(**kw):
    from tether_ocp.linearization import LinearSystem
    lin = LinearSystem(A=np.array([[0.0, 1.0], [0.0, 0.0]]), B=np.array([[0.0], [1.0]]), x_eq=np.zeros(2), u_eq=np.zeros(1),
                       state_names=("p", "v"), input_names=("a",))
    return dict(lin=lin, Q=np.eye(2), R=np.eye(1), S_f=np.eye(2), z_f=np.zeros(2), eq=(np.zeros(2), np.zeros(1)), t_f=1.0,
                dt=0.1, limits=(np.array([-1.0]), np.array([1.0])), x_min=np.full(2, -np.inf)) | kw


@pytest.mark.parametrize("bad, match", [
    (dict(Q=-np.eye(2)), "`Q` must be positive semidefinite"),
    (dict(R=np.zeros((1, 1))), "`R` must be positive definite"),
    (dict(S_f=np.array([[1.0, 2.0], [0.0, 1.0]])), "`S_f` must be symmetric"),
    (dict(limits=(np.array([0.5]), np.array([1.0]))), "`u_eq` must lie within"),
    (dict(lin="lin"), "`lin` must be a LinearSystem"),
])
def test_shrinking_horizon_mpc_refuses_bad_weights_and_bounds_at_construction(bad, match):
    with pytest.raises(ParameterError, match=match):
        ShrinkingHorizonMPC(**_shrinking_args(**bad))
    ShrinkingHorizonMPC(**_shrinking_args())  # the valid one builds
