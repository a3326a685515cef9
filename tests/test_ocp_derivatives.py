"""The OCP's derivatives assembled interval by interval (OCPOptions.derivatives="interval", the default) are CasADi's own.

The Jacobian of the constraints and the Hessian of the Lagrangian built from the mapped interval functions' own SX
derivatives (tether_ocp.ocp._derivatives) must equal CasADi's AD of the whole expanded NLP at any point and any
multipliers, for every integrator and with the inner law, the linear hold and the angle-of-attack rows; and a solve
must then reach the same optimum in the same iterations as the earlier default (the whole NLP expanded)."""

import casadi as ca
import numpy as np
import pytest

from tether_ocp import ParameterError
from tether_ocp.ocp import AngleOfAttackBounds, ControlBounds, OCPOptions, OCPSpec, TetherSlack, solve_ocp
from tether_ocp.ocp._derivatives import call_derivatives
from tether_ocp.ocp.inner import inner_law
from tether_ocp.ocp.integrators import dynamics
from tether_ocp.ocp.solve import _aoa_function, _initial_guess, resolve_inner_gain
from tether_ocp.ocp.transcription import transcribe
from tether_ocp.weights import TERMINAL_LIMITS, maneuver_weights, max_control_vector, max_state_vector

from conftest import model_and_equilibrium


def _spec(options, gain, N=2, t_f=40.0, constraints=None):
    m, eq = model_and_equilibrium(1, "aero")
    Qb, R, S_f = maneuver_weights(m, eq.x, TERMINAL_LIMITS)
    z_f = np.zeros(m.nx)
    z_f[m.idx_theta(1)] = z_f[m.idx_phi(1)] = np.radians(0.05)
    lim = np.radians([5.0] * 3)
    cons = (ControlBounds(-lim, lim), TetherSlack(intermediate=True), AngleOfAttackBounds()) if constraints is None else constraints
    return m, OCPSpec(t_f=t_f, n_intervals=N, x0=eq.x, x_eq=eq.x, u_eq=eq.u, Q=1e-3 * Qb, R=R, S_f=S_f, z_f=z_f, constraints=cons,
                      state_scale=max_state_vector(m, eq.x), control_scale=max_control_vector(m), inner_gain=gain, options=options)


def _transcription(m, spec):
    f, nx, nu, xnames, _, dfdx = dynamics(m)
    K = resolve_inner_gain(m, spec)
    hold = spec.options.control_hold
    law = None if K is None and hold == "zero" else inner_law(f, nx, nu, spec.x_eq, spec.u_eq, K, hold)
    k_axial = m.params.tether.EA / np.asarray(m.sigma, float)
    return transcribe(f, nx, nu, xnames, spec, k_axial, dfdx, law, _aoa_function(m)), nx


@pytest.mark.parametrize("integrator, substeps, hold, gain", [
    ("radau", 2, "linear", "lqr"),      # the stabilised default of issue 12
    ("radau", 1, "zero", "lqr"),
    ("collocation", 2, "zero", None),
    ("exponential", 1, "zero", None),
    ("rk4", 2, "zero", None),           # the slack rows at the RK4 substeps use F's third output
])
def test_interval_derivatives_equal_casadis_own(integrator, substeps, hold, gain):
    lim = np.radians([5.0] * 3)
    # RK4's angle-of-attack rows at the substeps take F's outputs as inputs (not affine in x): see the fallback test
    cons = (ControlBounds(-lim, lim), TetherSlack(intermediate=True)) if integrator == "rk4" else None
    m, spec = _spec(OCPOptions(integrator=integrator, substeps=substeps, degree=2, control_hold=hold), gain, constraints=cons)
    tr, nx = _transcription(m, spec)
    d = call_derivatives(tr)
    assert set(d) == {"jac_g", "hess_lag"}
    w, f, g = tr.nlp["x"], tr.nlp["f"], tr.nlp["g"]
    lf, lg = ca.MX.sym("lf"), ca.MX.sym("lg", g.sparsity())
    ref = ca.Function("ref", [w, lf, lg], [ca.jacobian(g, w), ca.triu(ca.hessian(lf * f + ca.dot(lg, g), w)[0])]).expand()
    rng = np.random.default_rng(1)
    w0 = _initial_guess(tr, spec, nx)[0]
    for _ in range(2):  # a point off the warm start, random multipliers
        wv, lam = w0 + 0.05 * rng.standard_normal(w0.size), rng.standard_normal(g.numel())
        J_ref, H_ref = (x.sparse() for x in ref(wv, 0.7, lam))
        J, H = d["jac_g"](wv, [])[1].sparse(), d["hess_lag"](wv, [], 0.7, lam).sparse()
        # the same sums of the same products in another order: round-off of the largest entry
        assert abs(J - J_ref).max() <= 1e-11 * abs(J_ref).max()
        assert abs(H - H_ref).max() <= 1e-11 * abs(H_ref).max()


def test_interval_derivatives_reach_the_expanded_nlps_optimum_in_the_same_iterations():
    opts = OCPOptions(integrator="radau", substeps=2, degree=3, control_hold="linear")
    runs = {}
    for der in ("interval", "expand"):  # "expand" is the default
        m, spec = _spec(OCPOptions(**{**opts.__dict__, "derivatives": der}), "lqr", N=4, t_f=80.0)
        runs[der] = solve_ocp(m, spec)
        assert runs[der].success, runs[der].message
    a, b = runs["interval"], runs["expand"]
    assert a.iterations == b.iterations
    assert abs(a.cost - b.cost) <= 1e-8 * abs(b.cost)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-8 * np.max(np.abs(b.u)))


def test_threaded_interval_derivatives_are_the_serial_ones():
    # OCPOptions(threads=2): CasADi's thread map of the same blocks, the same numbers bit for bit, the same solve
    m, spec = _spec(OCPOptions(integrator="radau", substeps=2, degree=2, control_hold="linear"), "lqr", N=4, t_f=80.0)
    tr, nx = _transcription(m, spec)
    serial, threaded = call_derivatives(tr), call_derivatives(tr, 2)
    wv = _initial_guess(tr, spec, nx)[0]
    lam = np.random.default_rng(2).standard_normal(tr.nlp["g"].numel())
    assert np.array_equal(serial["jac_g"](wv, [])[1].sparse().toarray(), threaded["jac_g"](wv, [])[1].sparse().toarray())
    assert np.array_equal(serial["hess_lag"](wv, [], 0.7, lam).sparse().toarray(), threaded["hess_lag"](wv, [], 0.7, lam).sparse().toarray())
    runs = [solve_ocp(m, _spec(OCPOptions(integrator="radau", substeps=2, degree=2, control_hold="linear", derivatives="interval",
                                          threads=t), "lqr", N=4, t_f=80.0)[1]) for t in (1, 2)]
    assert runs[0].success and runs[0].iterations == runs[1].iterations and runs[0].cost == runs[1].cost
    with pytest.raises(ParameterError, match="threads"):
        OCPOptions(threads=0)


def test_a_call_fed_by_another_calls_outputs_falls_back_to_the_expanded_nlp():
    # RK4 with the angle-of-attack bound: the bound's points are F's substep states, so the structure is absent
    m, spec = _spec(OCPOptions(integrator="rk4", substeps=2), None, N=2, t_f=40.0)
    tr, _ = _transcription(m, spec)
    assert call_derivatives(tr) == {}
    from tether_ocp.ocp.solve import _derivative_options
    assert _derivative_options(tr, spec.options) == {"expand": True}


def test_derivatives_option_is_checked():
    with pytest.raises(ParameterError, match="derivatives"):
        OCPOptions(derivatives="sx")
