"""The time-varying LQR along a plan (tether_ocp.tvlqr): exact replay on a linear model, the Riccati solution against
finite_horizon_lq on an LTI plan, the LQ cost of a deviation (½ δx0ᵀ S(0) δx0), and tracking on the nonlinear model."""

from __future__ import annotations

import dataclasses
import functools

import casadi as ca
import numpy as np
import pytest

from conftest import model_and_equilibrium
from tether_ocp import StateFeedback, Trajectory, finite_horizon_lq, linearize, lqr, simulate
from tether_ocp.tvlqr import TVLQRFeedback, tvlqr
from tether_ocp.weights import maneuver_weights, TERMINAL_LIMITS


@functools.cache
def linear_case():
    """The n = 1 aero model's linearization as a TetherModel (f = A δx + B δu), Bryson weights, the LQR."""
    model, eq = model_and_equilibrium(1, "aero")
    lin = linearize(model, eq)
    x, u = model.x_sym, model.u_sym
    xdot = ca.mtimes(ca.DM(lin.A), x - eq.x) + ca.mtimes(ca.DM(lin.B), u - eq.u)
    f_t = ca.Function("f", [x, u, model.t_sym], [xdot], ["x", "u", "t"], ["xdot"])
    f = ca.Function("f", [x, u], [xdot], ["x", "u"], ["xdot"])
    linear = dataclasses.replace(model, f=f, f_t=f_t, xdot_expr=xdot)
    Qb, R, S_f = maneuver_weights(model, eq.x, TERMINAL_LIMITS)
    return model, linear, eq, lin, Qb, R, S_f, lqr(lin.A, lin.B, Qb, R).K


class _Schedule:
    """A sampled controller: the LQR about the trim plus a known input schedule, held over `sample_time`."""

    def __init__(self, eq, K, steps, sample_time):
        self.eq, self.K, self.steps, self.sample_time = eq, K, steps, sample_time

    def __call__(self, t, x):
        k = min(int(round(t / self.sample_time)), len(self.steps) - 1)
        return self.eq.u - self.K @ (x - self.eq.x) + self.steps[k]


def _plan(model, eq, K, t_f=120.0, dt=4.0, amplitude=np.radians(1.0)):
    """A zero-order-hold plan of `model`: trim, then a schedule of deflections (so u* jumps at every sample)."""
    n = int(round(t_f / dt))
    steps = amplitude * np.sin(0.2 * np.arange(n)[:, None] * np.array([1.0, 2.0, 3.0]))
    ctl = _Schedule(eq, K, steps, dt)
    plan = simulate(model, eq.x, t_f, ctl, t_eval=np.linspace(0.0, t_f, n + 1))
    assert plan.success, plan.message
    return plan


def _excursion(plan):
    return np.maximum(np.ptp(plan.x, axis=0), 1e-12)


def test_replay_of_a_plan_on_the_linear_model_is_exact():
    """x − x* = 0 stays 0: the plan flown by its TVLQR from its own x0 reproduces it, up to the Hermite
    interpolation of x* between the sub-grid points, which converges at fourth order in the sub-step."""
    _, linear, eq, _, Qb, R, S_f, K = linear_case()
    plan = _plan(linear, eq, 0 * K)
    errors = {}
    for h in (1.0, 0.5):
        law = tvlqr(linear, plan, Qb, R, S_f, max_step=h)
        assert isinstance(law, TVLQRFeedback) and law.success, law.message
        flown = simulate(linear, plan.x[0], plan.t[-1], law, t_eval=plan.t)
        errors[h] = (np.abs(flown.x - plan.x).max(axis=0) / _excursion(plan)).max()
    # measured 7.1e-6 at 1 s and 4.5e-7 at 0.5 s (CVODES at rtol 1e-10 contributes ~4e-8): O(h^4)
    assert errors[0.5] < 1e-6, errors
    assert errors[1.0] / errors[0.5] > 10, errors
    # the applied input is the plan's, held: off by at most the feedback of that error
    du = np.abs(flown.u_applied[:-1] - plan.u[:-1]).max()
    assert du < 1e-4 * np.abs(plan.u - eq.u).max()


@pytest.mark.parametrize("method", ["frozen", "ode"])
def test_riccati_on_an_lti_plan_equals_finite_horizon_lq(method):
    """Holding the trim (A, B constant): S(t) is finite_horizon_lq's, symmetric PSD, on every sub-grid point."""
    _, linear, eq, lin, Qb, R, _, _ = linear_case()
    t_f = 40.0
    t = np.linspace(0.0, t_f, 5)
    plan = Trajectory(t, np.tile(eq.x, (t.size, 1)), np.tile(eq.u, (t.size, 1)), linear.state_names, linear.input_names)
    S_f = Qb  # a terminal weight of the running weight's size: the ODE is not stiff near t_f
    law = tvlqr(linear, plan, Qb, R, S_f, method=method, max_step=2.0)
    assert law.success, law.message
    lq = finite_horizon_lq(lin.A, lin.B, Qb, R, S_f=S_f, z_f=np.zeros(linear.nx), t_f=t_f, grid_step=2.0)
    S_ref = lq.S(law.t_grid)
    scale = np.sqrt(np.outer(np.diag(S_ref[0]), np.diag(S_ref[0])))
    err = np.abs(law.S_grid - S_ref) / scale
    # "frozen" is exact for constant A, B (the same flow map); Radau at rtol 1e-9 with atol 1e-9 of the weights
    assert err.max() < (1e-9 if method == "frozen" else 1e-6), err.max()
    assert np.allclose(law.S_grid, law.S_grid.transpose(0, 2, 1), rtol=0, atol=1e-12 * np.abs(law.S_grid).max())
    assert np.linalg.eigvalsh(law.S_grid / scale).min() > -1e-9
    K_ref = np.linalg.solve(R, lin.B.T @ S_ref[0])
    assert np.allclose(law.K_grid[0], K_ref, rtol=1e-6, atol=1e-9 * np.abs(K_ref).max())


def test_a_deviation_costs_half_dx0_S0_dx0_and_shrinks():
    """On the linear model the deviation from the plan obeys the LQ problem the TVLQR solved: its index is
    ½ δx0ᵀ S(0) δx0 (Bryson & Ho, Sec. 5.2), and the TVLQR shrinks it where the open-loop replay does not."""
    _, linear, eq, _, Qb, R, S_f, K = linear_case()
    plan = _plan(linear, eq, 0 * K)
    law = tvlqr(linear, plan, Qb, R, S_f)
    dx0 = np.zeros(linear.nx)
    dx0[linear.state_names.index("theta_1")] = np.radians(0.2)
    dx0[linear.state_names.index("q")] = 2e-3
    grid = np.linspace(0.0, plan.t[-1], 1801)
    flown = simulate(linear, plan.x[0] + dx0, plan.t[-1], law, t_eval=grid)
    ref = law.reference_trajectory(grid)
    dx, du = flown.x - ref.x, flown.u_applied - ref.u
    run = np.einsum("ti,ij,tj->t", dx, Qb, dx) + np.einsum("ti,ij,tj->t", du, R, du)
    J = 0.5 * np.trapezoid(run, grid) + 0.5 * dx[-1] @ S_f @ dx[-1]
    J_star = 0.5 * dx0 @ law.S_grid[0] @ dx0
    # trapezoid on 1/15 s samples of a motion whose fastest closed-loop mode is ~1 rad/s: ~1e-3 relative
    assert J == pytest.approx(J_star, rel=3e-3)
    # an attitude deviation: the TVLQR damps it within 40 s; the plan's input alone leaves the 18 s pitch oscillation
    att = _attitude_kick(linear)
    fb = simulate(linear, plan.x[0] + att, 40.0, law, t_eval=plan.t[:11])
    free = simulate(linear, plan.x[0] + att, 40.0, _Schedule(eq, 0 * K, plan.u[:-1] - eq.u, 4.0), t_eval=plan.t[:11])
    size = lambda d: float(np.sqrt(d @ Qb @ d))  # noqa: E731 (Bryson-weighted size of a deviation)
    assert size(fb.x[-1] - plan.x[10]) < 0.05 * size(att)
    assert size(free.x[-1] - plan.x[10]) > 0.3 * size(att)


def _attitude_kick(model):
    dx = np.zeros(model.nx)
    dx[model.state_names.index("Theta")] = np.radians(0.5)
    dx[model.state_names.index("q")] = 2e-3
    return dx


def test_tracks_a_nonlinear_plan_from_a_perturbed_start():
    """The nonlinear model, a plan recorded from a sampled LQR closed loop with a deflection schedule: the
    unperturbed replay reproduces it, and from a perturbed start the deviation decays."""
    model, _, eq, _, Qb, R, S_f, K = linear_case()
    plan = _plan(model, eq, 0 * K)
    law = tvlqr(model, plan, Qb, R, S_f)
    assert law.success, law.message
    exc = _excursion(plan)
    same = simulate(model, plan.x[0], plan.t[-1], law, t_eval=plan.t)
    # the Hermite reference at the default 1 s sub-step (measured 1.9e-5 of the excursion; 7e-6 on the linear model)
    assert (np.abs(same.x - plan.x).max(axis=0) / exc).max() < 1e-4
    dx0 = _attitude_kick(model)
    flown = simulate(model, plan.x[0] + dx0, 40.0, law, t_eval=plan.t[:11])
    size = lambda d: float(np.sqrt(d @ Qb @ d))  # noqa: E731 (Bryson-weighted size of a deviation)
    assert size(flown.x[-1] - plan.x[10]) < 0.05 * size(dx0)
    # saturation as given: the same law with limits wide open applies the same input
    assert np.allclose(law(10.0, plan.x[1]), law.commanded(plan.x[1], 10.0))


def test_the_numeric_and_symbolic_laws_agree():
    """commanded() (numpy) and symbolic() (CasADi, what simulate integrates) give the same input everywhere."""
    _, linear, eq, _, Qb, R, S_f, K = linear_case()
    plan = _plan(linear, eq, 0 * K, t_f=60.0)
    hold = StateFeedback(K, eq.x, eq.u)
    law = tvlqr(linear, plan, Qb, R, S_f, u_hold="linear", reference="linear", after=hold)
    x, t = ca.SX.sym("x", linear.nx), ca.SX.sym("t")
    F = ca.Function("u", [x, t], [law.symbolic(x, t)])
    rng = np.random.default_rng(0)
    for tk in np.concatenate([rng.uniform(0.0, 60.0, 20), plan.t, [70.0]]):
        xk = plan.x[0] + 1e-3 * rng.standard_normal(linear.nx) * _excursion(plan)
        assert np.allclose(np.array(F(xk, tk)).ravel(), law.commanded(xk, tk), rtol=1e-10, atol=1e-14)
    assert np.allclose(law.commanded(plan.x[-1], 70.0), hold.commanded(plan.x[-1]))


def test_a_plan_made_by_a_feedback_law_gives_a_continuous_reference_under_that_law():
    """`plan_law`: a plan made by a time-varying law with a fast inner gain (u = u_eq - K (x - x_eq) + c(t), c linear
    between 10 s nodes), sampled at 1 s. Integrated under its law, the reference meets every next sample (measured 5e-9
    of the excursion) and the TVLQR from x0 flies the plan to 0.5 % (the linear hold of u* inside a second); from the
    1 s input samples alone (linear hold) the reference jumps by 4.7 % at every sample and the flight is off as much."""
    from tether_ocp import TimeVaryingFeedback
    model, _, eq, _, Qb, R, S_f, K = linear_case()
    t_n = np.linspace(0.0, 100.0, 11)
    c = np.radians(2.0) * np.sin(0.3 * np.arange(11)[:, None] * np.array([1.0, 2.0, 3.0]))
    own = TimeVaryingFeedback(t_n, np.repeat(K[None], 11, axis=0), c, eq.x, eq.u)
    plan = simulate(model, eq.x, 100.0, own, dt_output=1.0)
    exc = _excursion(plan)
    jump, off = {}, {}
    for name, kw in (("law", {"plan_law": own}), ("linear", {})):
        law = tvlqr(model, plan, Qb, R, S_f, u_hold="linear", **kw)
        assert law.success, law.message
        tab = law._table  # each sub-interval's end against the next one's start: the reference's jump at a sample
        jump[name] = float((np.abs(tab["Y1"][:-1] - tab["Y0"][1:]).max(axis=0) / exc).max())
        flown = simulate(model, eq.x, 100.0, law, dt_output=1.0)
        off[name] = float((np.abs(flown.x - plan.x).max(axis=0) / exc).max())
    assert np.allclose(law.u_ref[:-1], plan.u[:-1], atol=1e-12)  # the linear-hold law's u* are the samples
    assert jump["law"] < 1e-6 and jump["linear"] > 1e-2, jump
    assert off["law"] < 1e-2 and off["law"] < 0.2 * off["linear"], off
