"""The benchmarks' baselines are correct (issue 14, "Tests"): each is checked quickly against the package.

The benches in ``bench/`` stay out of ``make test``; what they compare against must still be right, or a
speed-up over it means nothing: the Davison–Maki stepper against the package's Riccati flow, the
vectorized central differences against the exact Jacobian, the solve_ivp baseline and the independent
BDF reference against ``simulate``, and scipy's CARE with the package's refinement against ``lqr``.
"""

import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

from _common import bdf_reference, casadi_rhs_and_jacobian, error_relative_to_excursion, ivp_baseline  # noqa: E402
from conftest import model_and_equilibrium, paper_perturbation  # noqa: E402
from tether_ocp import linearize, simulate  # noqa: E402
from tether_ocp.finite_horizon import finite_horizon_lq  # noqa: E402
from tether_ocp.simulation import default_abstol  # noqa: E402


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def test_the_davison_maki_baseline_matches_the_packages_riccati_flow_both_kernels():
    import riccati  # bench/riccati.py
    import tether_ocp._riccati_flow as flow

    m, eq = model_and_equilibrium(1, "aero")
    lin = linearize(m, eq)
    A, B = np.asarray(lin.A), np.asarray(lin.B)
    nx = A.shape[0]
    Q, R, S_f, z_f = np.eye(nx), np.eye(3), 100 * np.eye(nx), np.r_[1e-2, -1e-2, np.zeros(nx - 2)]
    kw = dict(S_f=S_f, z_f=z_f, t_f=600.0, grid_step=10.0)
    S_dm = riccati.davison_maki(A, B, Q, R, S_f, z_f, 600.0, 10.0)
    lq = finite_horizon_lq(A, B, Q, R, **kw)
    assert "Davison" in lq.message
    keep, flow._DM_MAX_SUBSTEPS = flow._DM_MAX_SUBSTEPS, -1  # the scattering form with doubling (stiff fallback)
    try:
        lq_sc = finite_horizon_lq(A, B, Q, R, **kw)
    finally:
        flow._DM_MAX_SUBSTEPS = keep
    assert "scattering" in lq_sc.message
    # three computations, two independent algorithms: agreement at the rounding level of cond(S) (observed 4e-11)
    assert _rel(S_dm, lq.S_grid) < 1e-13 and _rel(S_dm, lq_sc.S_grid) < 1e-9


def test_vectorized_central_differences_match_the_exact_jacobian():
    import linearize as bench_linearize  # bench/linearize.py

    m, eq = model_and_equilibrium(1, "aero")
    lin = linearize(m, eq)
    A_fd, B_fd = bench_linearize.VectorizedFD(m, 1e-6)(eq.x, eq.u)
    A_r, B_r = bench_linearize.richardson(m, eq.x, eq.u)
    rel = bench_linearize.rel_err
    # central differences: truncation h^2 plus rounding eps/h, h = 1e-6 of a typical size (observed 3e-6)
    assert rel(A_fd, np.asarray(lin.A)) < 1e-4 and rel(B_fd, np.asarray(lin.B)) < 1e-4
    # the fourth-order reference is far closer (observed 5e-9)
    assert rel(A_r, np.asarray(lin.A)) < 1e-7 and rel(B_r, np.asarray(lin.B)) < 1e-7


def test_the_solve_ivp_baseline_and_the_bdf_reference_agree_with_simulate():
    m, eq = model_and_equilibrium(1, "aero")
    x0 = paper_perturbation(m, eq.x)
    T, grid = 600.0, np.linspace(0.0, 600.0, 31)
    xdot = m.f(m.x_sym, np.zeros(m.nu))
    ref = bdf_reference(xdot, m.x_sym, x0, grid, default_abstol(m) / 100)
    ours = simulate(m, x0, T, t_eval=grid)
    e_ours = error_relative_to_excursion(ours.x, ref, eq.x)
    assert e_ours < 1e-7  # two methods (Adams, BDF) at rtol 1e-10 and 1e-13 agree (observed ~1e-9)
    rhs, jac = casadi_rhs_and_jacobian(xdot, m.x_sym)
    assert np.allclose(rhs(0.0, x0), m.rhs(x0), rtol=1e-14, atol=0) and np.allclose(jac(0.0, eq.x), lin_A(m, eq), rtol=1e-12)
    b = ivp_baseline("DOP853", rhs, jac, x0, T, grid, ref, eq.x, max(e_ours, 1e-8), default_abstol(m), cap=30.0)
    assert b["met"] and b["err"] <= max(e_ours, 1e-8) and 1e-13 <= b["rtol"] <= 1e-6


def lin_A(m, eq):
    return np.asarray(linearize(m, eq).A)


@pytest.mark.parametrize("n", [12, 40])
def test_scipys_care_with_the_packages_refinement_equals_lqr(n):
    from tether_ocp._care import _refined_stabilizing
    from tether_ocp.lqr import _prepare, lqr

    rng = np.random.default_rng(n)
    A = rng.standard_normal((n, n)) / np.sqrt(n) + 0.1 * np.eye(n)
    B, Q, R = rng.standard_normal((n, 3)), np.eye(n), np.eye(3)
    X = sla.solve_continuous_are(A, B, Q, R)
    S, K, E, residual, _ = _refined_stabilizing(_prepare(A, B, Q, R, None), 0.5 * (X + X.T), np.ones(n), None)
    res = lqr(A, B, Q, R)
    assert residual <= 1e-12 and res.riccati_residual <= 1e-12
    # the same stabilizing solution: residuals ~1e-13 times the CARE's conditioning (here ‖S‖ ~ 1e6; observed 2e-11)
    assert _rel(S, res.S) < 1e-9 and np.max(E.real) < 0
