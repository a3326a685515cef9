"""The multiple-shooting OCP (Ipopt): linear-theory optimum, bounds, slack, infeasibility, errors."""

import shutil

import numpy as np
import pytest

from tether_ocp import ParameterError, SolverError, bryson, finite_horizon_lq, linearize
from tether_ocp.ocp import ControlBounds, OCPOptions, OCPSpec, TensionBounds, TerminalTarget, TetherSlack, solve_ocp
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
    with pytest.raises(ParameterError, match=r"spec.solver.*'ipopt', 'fatrop'"):
        solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, 10, solver="snopt"))
    with pytest.raises(ParameterError, match=r"spec.integrator.*solver 'fatrop'"):
        solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, 10, solver="fatrop", integrator="rk4"))
    with pytest.raises(ParameterError, match=r"spec.hessian.*'exact' with solver 'fatrop'"):
        solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, 10, solver="fatrop", hessian="limited-memory"))
    with pytest.raises(ParameterError, match=r"spec.integrator"):
        solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, 10, integrator="euler"))


@pytest.mark.slow
def test_nonlinear_ocp_with_both_constraints():
    m, eq, lin, Q, R, S_f, z_f, t_f = _problem()
    from tether_ocp import TimeVaryingFeedback, simulate

    lq = finite_horizon_lq(lin.A, lin.B, Q, R, S_f=S_f, z_f=z_f, t_f=t_f, grid_step=5.0)
    N = 50
    tr = simulate(m, eq.x, t_f, TimeVaryingFeedback(lq.t, lq.K_grid, lq.k_grid, eq.x, eq.u), t_eval=np.linspace(0, t_f, N + 1))
    bound = np.radians(10.0)
    # 20 s collocation steps, as bench/ocp.py (10 steps per interval, 1500 stage points, take many minutes)
    cons = (ControlBounds(-np.full(3, bound), np.full(3, bound)), TetherSlack())
    r = solve_ocp(m, _spec(m, eq, Q, R, S_f, z_f, t_f, N, substeps=2, warm_start=(tr.x, tr.u_applied[:-1]), constraints=cons))
    assert r.success, r.message
    assert np.all(np.abs(r.u) <= bound * (1 + 1e-6)) and r.x[:, m.idx_eps(1)].min() >= -1e-6
    # fatrop (Riccati-based interior point) on the same nonlinear NLP, one 40 s collocation step per interval as
    # bench/ocp.py runs it at N = 50: both solvers reach the same local optimum
    kw = dict(substeps=1, warm_start=(tr.x, tr.u_applied[:-1]), constraints=cons)
    ip = solve_ocp(m, _spec(m, eq, Q, R, S_f, z_f, t_f, N, **kw))
    fa = solve_ocp(m, _spec(m, eq, Q, R, S_f, z_f, t_f, N, solver="fatrop", **kw))
    assert ip.success and fa.success, (ip.message, fa.message)
    assert fa.cost == pytest.approx(ip.cost, rel=1e-6)
    np.testing.assert_allclose(fa.u, ip.u, atol=1e-4 * bound)


@pytest.mark.parametrize("integrator, substeps", [("collocation", 4), ("exponential", 1), ("rk4", 10)])
def test_ocp_integrator_against_the_simulator(integrator, substeps):
    # the OCP's own discretized dynamics (the constraints Ipopt enforces), replayed under a piecewise-constant
    # elevator schedule (random +-2 deg steps; aileron and rudder at trim, since random roll commands spin the
    # vehicle), against the CVODES simulator at rtol 1e-10 on the same schedule (nonlinear model); then with
    # a quarter of the step, to show the error converges
    from tether_ocp import simulate
    from tether_ocp.ocp import integrate_controls

    m, eq, lin, Q, R, S_f, z_f, t_f = _problem(t_f=1000.0)
    N = 20
    h = t_f / N
    rng = np.random.default_rng(3)
    u = np.tile(eq.u, (N, 1))
    u[:, 0] += np.radians(2.0) * rng.uniform(-1, 1, N)

    class Schedule:  # a sampled controller: called at every sample time and held
        sample_time = h

        def __call__(self, t, xx):
            return u[min(int(round(t / h)), N - 1)]

    tr = simulate(m, eq.x, t_f, Schedule(), t_eval=np.arange(N + 1) * h)
    assert tr.success
    exc = np.maximum(np.max(np.abs(tr.x - eq.x), axis=0), 1e-12)
    names = list(m.state_names)
    # the elevator moves the in-plane states; phi_1 and the lateral states barely move (excursion ~0)
    inplane = [names.index(s) for s in ("theta_1", "eps_1", "v3_1", "Theta", "q")]
    errs = []
    for sub in (substeps, 4 * substeps):
        x = integrate_controls(m, _spec(m, eq, Q, R, S_f, z_f, t_f, N, substeps=sub, integrator=integrator), u)
        errs.append(np.max(np.abs(x - tr.x), axis=0) / exc)
    coarse, fine = errs
    # measured (error / excursion of theta_1, eps_1, v3_1, Theta, q): collocation at 12.5 s steps 2e-4, 2e-3,
    # 3e-2, 0.58, 0.68 (the 18 s pitch mode is not resolved; the ablation study uses 25 s: 4e-4 on theta_1), at
    # 3.1 s 1e-7, 1e-6, 2e-5, 4e-4, 4e-4; rk4 at 5 s 2e-4 .. 0.84, at 1.25 s 2e-6 .. 7e-3; exponential at 50 s
    # 2e-4, 1e-4, 1e-3, 2e-2, 2e-2 (the pitch mode's linear part is exact), at 12.5 s 7e-7, 2e-6, 3e-5, 5e-4, 5e-4
    assert coarse[names.index("theta_1")] < 1e-3, dict(zip(names, coarse))
    assert np.max(fine[inplane]) < 1e-2, dict(zip(names, fine))
    assert np.all(fine[inplane] < 0.1 * coarse[inplane]), (coarse[inplane], fine[inplane])


def test_exponential_collocation_resolves_the_pitch_mode_where_collocation_cannot():
    # the same 25 s steps (two per 50 s interval), the same random elevator schedule: the pitch attitude and
    # rate after exponential collocation against plain Gauss-Legendre collocation, both against CVODES
    from tether_ocp import simulate
    from tether_ocp.ocp import integrate_controls

    m, eq, lin, Q, R, S_f, z_f, t_f = _problem(t_f=1000.0)
    N, h = 20, 50.0
    u = np.tile(eq.u, (N, 1))
    u[:, 0] += np.radians(2.0) * np.random.default_rng(3).uniform(-1, 1, N)

    class Schedule:
        sample_time = h

        def __call__(self, t, xx):
            return u[min(int(round(t / h)), N - 1)]

    tr = simulate(m, eq.x, t_f, Schedule(), t_eval=np.arange(N + 1) * h)
    exc = np.max(np.abs(tr.x - eq.x), axis=0)
    pitch = [list(m.state_names).index(s) for s in ("Theta", "q")]
    err = {}
    for integ in ("exponential", "collocation"):
        x = integrate_controls(m, _spec(m, eq, Q, R, S_f, z_f, t_f, N, substeps=2, integrator=integ), u)
        err[integ] = np.max(np.abs(x - tr.x)[:, pitch], axis=0) / exc[pitch]
    # measured: exponential 1.1e-2 and 1.8e-2, collocation (2 steps of 25 s) above 0.5
    assert np.all(err["exponential"] < 0.05), err
    assert np.all(err["collocation"] > 10 * err["exponential"]), err


def test_exponential_collocation_is_the_exact_zero_order_hold_on_a_linear_model():
    # linear dynamics: the remainder f - A (x - x_eq) is B (u - u_eq), constant on the interval, which the
    # interpolation reproduces exactly; so the nodes must match the matrix-exponential ZOH discretization
    from scipy.linalg import expm

    from tether_ocp.discretize import phi_functions
    from tether_ocp.ocp import integrate_controls

    m, eq, lin, Q, R, S_f, z_f, t_f = _problem(t_f=400.0)
    N, h = 8, 50.0
    u = eq.u + np.radians(1.0) * np.random.default_rng(5).uniform(-1, 1, (N, m.nu))
    x = integrate_controls(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, N, substeps=1, integrator="exponential"), u)
    n = m.nx
    big = expm(np.block([[lin.A * h, lin.B * h], [np.zeros((m.nu, n + m.nu))]]))
    Ad, Bd = big[:n, :n], big[:n, n:]
    z = np.zeros(n)
    for k in range(N):
        z = Ad @ z + Bd @ (u[k] - eq.u)
        scale = np.maximum(np.abs(z), 1e-6 * max_state_vector(m, eq.x))
        assert np.all(np.abs(x[k + 1] - eq.x - z) <= 1e-8 * scale), k
    # the phi-functions against their scalar closed forms
    for zz in (-3.0, -1e-3, 0.5, 2.0):
        e, p1, p2, p3 = (float(v[0, 0]) for v in phi_functions(np.array([[zz]]), 3))
        assert e == pytest.approx(np.exp(zz), rel=1e-13)
        assert p1 == pytest.approx(np.expm1(zz) / zz, rel=1e-10)
        assert p2 == pytest.approx((np.expm1(zz) - zz) / zz**2, rel=1e-7)
        assert p3 == pytest.approx((np.expm1(zz) - zz - zz**2 / 2) / zz**3, rel=1e-4 if abs(zz) < 1e-2 else 1e-9)


def test_fatrop_and_ipopt_agree_on_a_constrained_linear_problem():
    # the same NLP, two interior-point solvers with different linear algebra (MUMPS on the whole KKT system;
    # fatrop's Riccati recursion over the stage-ordered variables): same optimum, bounds and activity
    m, eq, lin, Q, R, S_f, z_f, t_f = _problem()
    bound = np.radians(2.0)
    kw = dict(substeps=1, constraints=(ControlBounds(-np.full(3, bound), np.full(3, bound)), TetherSlack()))
    ip = solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, 40, **kw))
    fa = solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, 40, solver="fatrop", **kw))
    assert ip.success and fa.success, (ip.message, fa.message)
    assert fa.status == "Solve_Succeeded" and fa.iterations > 0
    assert fa.cost == pytest.approx(ip.cost, rel=1e-7)
    np.testing.assert_allclose(fa.u, ip.u, atol=1e-6 * bound)
    np.testing.assert_allclose(fa.x, ip.x, atol=1e-6 * np.max(np.abs(ip.x - eq.x)))
    assert np.all(np.abs(fa.u) <= bound * (1 + 1e-6))
    act_ip, act_fa = ({a["name"]: a for a in r.activity} for r in (ip, fa))
    assert act_fa["control_bounds"]["n_active"] == act_ip["control_bounds"]["n_active"] > 0
    assert act_fa["control_bounds"]["multiplier_sum"] == pytest.approx(act_ip["control_bounds"]["multiplier_sum"], rel=1e-4)
    # the iteration limit is reported as such
    short = solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, 40, solver="fatrop", max_iter=2, **kw))
    assert not short.success and short.status == "Maximum_Iterations_Exceeded"


def test_initial_stage_values_solve_each_intervals_collocation_equations():
    # the initial guess: per interval, stage values from the warm-start node under its control (no chaining);
    # the collocation residuals Ipopt / fatrop start from are then zero, where the linear interpolation of the
    # nodes leaves them of order one (the 18 s pitch mode within a 20 s step)
    from tether_ocp.ocp.integrators import _interval
    from tether_ocp.ocp.solve import _stage_guess

    m, eq, lin, Q, R, S_f, z_f, t_f = _problem()
    N, h = 6, 20.0
    spec = _spec(m, eq, Q, R, S_f, z_f, N * h, N, substeps=1)
    rng = np.random.default_rng(7)
    Dx = max_state_vector(m, eq.x)
    xw = eq.x + 0.3 * Dx * rng.uniform(-1, 1, (N + 1, m.nx))
    uw = eq.u + np.radians(3.0) * rng.uniform(-1, 1, (N, m.nu))
    F, stage_solver, offsets, _ = _interval(m.f_t, m.nx, m.nu, spec, eq.x, eq.u, Q, R, Dx)
    stage_t = (np.arange(N)[:, None] * h + offsets[None, :]).ravel()
    zw = _stage_guess(F, stage_solver, xw, uw, h, N, m.nx, offsets.size, stage_t)
    assert np.array_equal(_stage_guess(F, None, xw, uw, h, N, m.nx, offsets.size, stage_t), np.column_stack(
        [np.interp(stage_t, np.arange(N + 1) * h, xw[:, i]) for i in range(m.nx)]))
    tn = np.arange(N + 1) * h
    zl = np.column_stack([np.interp(stage_t, tn, xw[:, i]) for i in range(m.nx)])
    n_in = offsets.size
    for k in range(N):
        res = [np.abs(np.array(F(xw[k], z[k * n_in:(k + 1) * n_in].T, uw[k], k * h, np.zeros((m.nx, n_in)))[2])).max() for z in (zw, zl)]
        assert res[0] < 1e-8 < 1e-2 < res[1], (k, res)


def test_fatrop_stage_order_is_a_permutation_by_stage():
    from tether_ocp.ocp.transcription import _variable_order

    nx, nu, N, n_in = 3, 2, 4, 2
    pos = _variable_order("fatrop", nx, nu, N, n_in)
    assert sorted(pos) == list(range(pos.size))
    nX, nU = nx * (N + 1), nu * N
    stage = nx + nu + nx * n_in
    for k in range(N):  # x_k, then u_k, then the stage values of interval k
        assert list(pos[k * nx:(k + 1) * nx]) == list(range(k * stage, k * stage + nx))
        assert list(pos[nX + k * nu:nX + (k + 1) * nu]) == list(range(k * stage + nx, k * stage + nx + nu))
        z0 = nX + nU + k * nx * n_in
        assert list(pos[z0:z0 + nx * n_in]) == list(range(k * stage + nx + nu, (k + 1) * stage))
    assert list(pos[N * nx:nX]) == list(range(N * stage, N * stage + nx))
    assert list(_variable_order("ipopt", nx, nu, N, n_in)) == list(range(pos.size))


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None, reason="JIT needs a C compiler")
def test_jit_compiled_nlp_gives_the_same_optimum():
    m, eq, lin, Q, R, S_f, z_f, t_f = _problem()
    kw = dict(substeps=1, constraints=(ControlBounds(-np.full(3, 0.05), np.full(3, 0.05)),))
    ref = solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, 10, **kw))
    jit = solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, 10, jit=True, **kw))
    assert ref.success and jit.success
    assert jit.cost == pytest.approx(ref.cost, rel=1e-9)


def test_gauss_legendre_coefficients_integrate_and_differentiate_polynomials_exactly():
    from tether_ocp.ocp import gauss_legendre

    for d in (1, 2, 3, 5):
        tau, C, D, B = gauss_legendre(d)
        nodes = np.concatenate([[0.0], tau])
        for k in range(d + 1):  # degree <= d polynomials: derivative at the points, end value, integral
            vals = nodes**k
            assert C.T @ vals == pytest.approx(k * tau ** max(k - 1, 0) if k else np.zeros(d), abs=1e-12)
            assert D @ vals == pytest.approx(1.0, abs=1e-12)
        for k in range(2 * d):  # Gauss quadrature is exact to degree 2d - 1
            assert B @ nodes**k == pytest.approx(1.0 / (k + 1), abs=1e-12)
    with pytest.raises(ParameterError, match="degree"):
        gauss_legendre(0)


def test_gauss_newton_hessian_was_removed():
    # it cycled on this problem (README); asking for it says so
    m, eq, lin, Q, R, S_f, z_f, t_f = _problem()
    with pytest.raises(ParameterError, match="gauss-newton.*removed.*cycles"):
        _spec(m, eq, Q, R, S_f, z_f, t_f, 40, hessian="gauss-newton")
    with pytest.raises(ParameterError, match="gauss-newton.*removed"):
        OCPOptions(hessian="gauss-newton")


def test_options_forward_and_results_are_typed():
    # the earlier flat keywords fill OCPSpec.options and read back; N may be a numpy integer; the result's
    # typed reports, the earlier activity dicts and the Trajectory agree
    from dataclasses import replace

    from tether_ocp.ocp import ConstraintReport
    from tether_ocp.trajectory import Trajectory

    m, eq, lin, Q, R, S_f, z_f, t_f = _problem()
    bound = np.radians(2.0)
    cons = (ControlBounds(-np.full(3, bound), np.full(3, bound)),)
    old = _spec(m, eq, Q, R, S_f, z_f, t_f, np.int64(20), substeps=1, max_iter=77, integrator="collocation", constraints=cons)
    new = replace(old, options=OCPOptions(substeps=1, max_iter=77))  # the earlier keywords, given, override `options`
    assert old.options == new.options and old.max_iter == 77 and old.substeps == 1 and old.integrator == "collocation"
    assert isinstance(old.N, int) and replace(old, max_iter=5).options.max_iter == 5
    with pytest.raises(AttributeError):
        old.no_such_option
    with pytest.raises(ParameterError, match="spec.substeps"):
        OCPOptions(substeps=0)
    with pytest.raises(ParameterError, match="spec.jit"):
        OCPOptions(jit=1)
    r1, r2 = solve_ocp(lin, old), solve_ocp(lin, new)
    assert r1.success and r1.cost == r2.cost and r1.iterations == r2.iterations
    rep = r1.constraints["control_bounds"]
    assert isinstance(rep, ConstraintReport) and rep.n_active > 0 and rep.n_total == 20 * m.nu
    assert r1.activity == [r.as_dict() for r in r1.reports] and r1.activity[0]["active_times_s"] == list(rep.active_times_s)
    tr = r1.trajectory
    assert isinstance(tr, Trajectory) and tr.n_t == 21 and tr.state_names == tuple(m.state_names)
    np.testing.assert_array_equal(tr.u[:-1], r1.u)
    np.testing.assert_array_equal(tr.u[-1], r1.u[-1])
    with pytest.raises(ParameterError, match="spec.x0"):
        solve_ocp(lin, replace(old, x0=np.full(m.nx, np.nan)))
    with pytest.raises(ParameterError, match="warm_start"):
        solve_ocp(lin, replace(old, warm_start=(np.zeros((3, m.nx)), np.zeros((20, m.nu)))))


def test_collocation_and_rk4_agree_on_the_linear_optimum():
    m, eq, lin, Q, R, S_f, z_f, t_f = _problem()
    col = solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, 50, substeps=4))
    rk = solve_ocp(lin, _spec(m, eq, Q, R, S_f, z_f, t_f, 50, substeps=20, integrator="rk4"))
    assert col.success and rk.success
    # the same discrete problem up to the integrators' errors (rk4 at 2 s steps, collocation at 10 s)
    assert col.cost == pytest.approx(rk.cost, rel=2e-3)


@pytest.mark.slow
def test_tension_bounds_hold_and_are_reported():
    _tension_bounds_case(N=40, substeps=4)


def test_tension_bounds_hold_and_are_reported_on_a_coarse_grid():
    # the quick sibling of the slow test (136-499 s on the shared machine): the same reel-in on 10 intervals
    _tension_bounds_case(N=10, substeps=2)


def _tension_bounds_case(N, substeps):
    # nonlinear model (TensionBounds needs the segment lengths): a 1 km reel-in by thrust in 400 s drops the
    # tension below 60 % of its equilibrium value unless bounded
    m, eq = model_and_equilibrium(1, "thrust")
    Qb, R = bryson(max_state_vector(m, eq.x), max_control_vector(m))
    z_f = np.zeros(m.nx)
    z_f[m.idx_eps(1)] = -1000.0
    S_f = np.diag(1.0 / max_state_vector(m, eq.x, TERMINAL) ** 2)
    T_eq = m.params.tether.EA * eq.x[m.idx_eps(1)] / m.sigma[0]
    spec = _spec(m, eq, 1e-3 * Qb, 1e-2 * R, S_f, z_f, 400.0, N, substeps=substeps)
    free = solve_ocp(m, spec)
    t_min = 0.6 * T_eq
    assert free.success and (m.params.tether.EA * free.x[:, m.idx_eps(1)] / m.sigma[0]).min() < t_min
    r = solve_ocp(m, _spec(m, eq, 1e-3 * Qb, 1e-2 * R, S_f, z_f, 400.0, N, substeps=substeps, constraints=(TensionBounds(t_min=t_min),)))
    assert r.success, r.message
    tension = m.params.tether.EA * r.x[1:, m.idx_eps(1)] / m.sigma[0]
    assert tension.min() >= t_min * (1 - 1e-6) and r.cost >= free.cost
    act = {a["name"]: a for a in r.activity}
    assert act["tension"]["n_active"] > 0 and act["tension"]["multiplier_sum"] > 0


# ---------------------------------------------------------------- issue 13: early, named errors
def _lin2():
    from tether_ocp.linearization import LinearSystem
    return LinearSystem(A=np.array([[0.0, 1.0], [0.0, 0.0]]), B=np.array([[0.0], [1.0]]), x_eq=np.zeros(2), u_eq=np.zeros(1),
                        state_names=("p", "v"), input_names=("a",))


def _spec2(**kw):
    return OCPSpec(**(dict(t_f=1.0, N=4, x0=np.zeros(2), x_eq=np.zeros(2), u_eq=np.zeros(1), Q=np.eye(2), R=np.eye(1),
                           S_f=np.eye(2), z_f=np.array([1.0, 0.0])) | kw))


@pytest.mark.parametrize("bad, match", [
    (dict(Q=-np.eye(2)), r"`spec.Q` must be positive semidefinite; its smallest eigenvalue is -1"),
    (dict(Q=np.array([[1.0, 1e-3], [0.0, 1.0]])), r"`spec.Q` must be symmetric"),
    (dict(Q=np.array([[1.0, 3.0], [1.0, 1.0]])), r"`spec.Q` must be symmetric"),
    (dict(R=-np.eye(1)), r"`spec.R` must be positive definite"),
    (dict(S_f=np.diag([1.0, -1e-3])), r"`spec.S_f` must be positive semidefinite"),
    (dict(S_f=np.diag([1.0, np.inf])), r"`spec.S_f` must be finite"),
])
def test_solve_ocp_checks_the_weights_like_lqr_before_building(bad, match):
    import time
    t0 = time.perf_counter()
    with pytest.raises(ParameterError, match=match):
        solve_ocp(_lin2(), _spec2(**bad))
    assert time.perf_counter() - t0 < 1.0


@pytest.mark.parametrize("bad, match", [
    (dict(tol=np.nan), "`spec.tol`"), (dict(max_iter=True), "`spec.max_iter`"), (dict(max_iter=np.nan), "`spec.max_iter`"),
    (dict(max_iter=-1), "`spec.max_iter`"), (dict(substeps=0), "`spec.substeps`"), (dict(degree=10), "`spec.degree`"),
    (dict(degree=2.0), "`spec.degree`"), (dict(tol=-1e-8), "`spec.tol`"),
])
def test_numeric_options_are_refused_at_construction(bad, match):
    with pytest.raises(ParameterError, match=match):
        OCPOptions(**bad)
    with pytest.raises(ParameterError, match=match):
        _spec2(**bad)


def test_numpy_integer_N_is_an_N():
    r = solve_ocp(_lin2(), _spec2(N=np.int64(4)))
    assert r.success and r.u.shape == (4, 1)


@pytest.mark.parametrize("opts, match", [
    ({"no_such_option": 1}, r"'no_such_option'.*No such IPOPT option"),
    ({"max_iter": "many"}, r"'max_iter'.*type mismatch"),
    ({"mu_strategy": "bogus"}, r"'mu_strategy'.*not a valid setting"),
    ({"print_level": 0, "tol": -1.0}, r"'tol' = -1\.0"),
])
def test_bad_ipopt_options_are_a_parameter_error_naming_the_option(opts, match):
    with pytest.raises(ParameterError, match=r"`spec.ipopt_options`.*" + match):
        OCPOptions(ipopt_options=opts)


def test_valid_ipopt_options_give_the_same_solution():
    plain = solve_ocp(_lin2(), _spec2())
    tuned = solve_ocp(_lin2(), _spec2(ipopt_options={"mu_strategy": "monotone"}))
    assert tuned.success and np.array_equal(plain.u, tuned.u)


@pytest.mark.skipif(not __import__("casadi").has_nlpsol("fatrop"), reason="no fatrop plugin")
def test_bad_fatrop_options_are_a_parameter_error():
    with pytest.raises(ParameterError, match=r"`spec.fatrop_options`.*'no_such_option'"):
        OCPOptions(solver="fatrop", fatrop_options={"no_such_option": 1})


def test_solve_time_statuses_without_a_point_are_not_blamed_on_a_constraint():
    from tether_ocp.ocp.solve import _message
    viol = {"terminal": 0.5, "dynamics": 0.0}
    assert _message(False, "Invalid_Option", viol).startswith("Invalid_Option: Ipopt refused an option value")
    assert "worst-violated" not in _message(False, "Invalid_Number_Detected", viol)
    assert _message(False, "Infeasible_Problem_Detected", viol) == "Infeasible_Problem_Detected; worst-violated constraint: terminal (violation 0.5)"
    assert "worst-violated constraint: terminal" in _message(False, "Maximum_Iterations_Exceeded", viol)
    assert _message(True, "Solve_Succeeded", viol) == "Solve_Succeeded"


def test_conflicting_bounds_are_named_by_constraint_not_by_lbx_index():
    with pytest.raises(ParameterError, match=r"`control_bounds` and `push` cannot all hold: on input 0 at t = 0 s") as err:
        solve_ocp(_lin2(), _spec2(constraints=(ControlBounds([-0.1], [0.1]), ControlBounds([0.5], [1.0], name="push"))))
    assert "LBX" not in str(err.value)


def test_an_infeasible_terminal_target_is_a_failed_result_naming_the_conflict():
    r = solve_ocp(_lin2(), _spec2(constraints=(ControlBounds([-0.1], [0.1]), TerminalTarget(("p",)))))
    assert r.success is False and r.status == "Infeasible_Problem_Detected"
    assert "dropping control_bounds or terminal makes the problem feasible" in r.message
