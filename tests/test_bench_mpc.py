"""The baselines and the exact reference of bench/mpc.py solve the LinearMPC's QP (issue 14, "Tests").

The condensed QP (inputs only, states eliminated; bench/_mpc_baselines.condense) solved exactly by the active-set
KKT loop must give the plan of the sparse QP that LinearMPC hands to OSQP (solved tightly, with polishing), and
each baseline solver (DAQP if installed, qpOASES and HPIPM through CasADi's conic, Ipopt) must return the first
input of that same optimum, at a state where the inputs saturate (so the bounds shape the answer).
"""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import _mpc_baselines as mb  # noqa: E402
import mpc as bench_mpc  # noqa: E402  (bench/mpc.py)

HORIZON = 20


@pytest.fixture(scope="module")
def setup():
    case = bench_mpc.paper_case()
    K = bench_mpc.lqr_gain(case)
    kick, _ = bench_mpc.disturbances(case, K, case.kick_factor, seed=0)
    mpc = bench_mpc.make_mpc(case, HORIZON)
    return case, mpc, mb.condense(mpc), case.x_eq + kick


def test_the_condensed_qp_has_the_sparse_qps_optimum(setup):
    case, mpc, cond, x = setup
    tight = bench_mpc.make_mpc(case, HORIZON, eps_abs=1e-9, eps_rel=1e-9, polish=True, max_iter=200_000)
    step = tight.step(x)
    assert step.success
    U, verified = mb.exact_input(cond, x - case.x_eq)
    assert verified
    plan = (step.predicted_u - case.u_eq).ravel()
    # 1e-6 rad: the agreement asked for; OSQP at eps 1e-9 with polishing lands within 1e-9 rad here (1e-8: 5e-6)
    assert np.max(np.abs(U - plan)) < 1e-6
    assert np.sum(np.isclose(np.abs(U), bench_mpc.DEFLECTION_LIMIT, rtol=0, atol=1e-9)) >= 1  # a bound is active
    # the condensed states reproduce the sparse plan's predicted states
    X = (cond.Phi @ (x - case.x_eq) + cond.Gam @ U).reshape(HORIZON + 1, -1) + case.x_eq
    assert np.max(np.abs(X - step.predicted_x) / case.x_scale) < 1e-4  # OSQP: dynamics met to its eps x state size


def test_the_active_set_loop_recovers_the_optimum_from_a_wrong_working_set(setup):
    case, _, cond, x = setup
    U, _ = mb.exact_input(cond, x - case.x_eq)
    wrong = np.where(U > 0, -1.0, 1.0) * bench_mpc.DEFLECTION_LIMIT  # every input at the opposite bound
    U2, verified = mb.exact_input(cond, x - case.x_eq, guess=wrong)
    assert verified
    assert np.max(np.abs(U2 - U)) < 1e-9


@pytest.mark.parametrize("name", ["daqp", "qpoases", "hpipm", "ipopt"])
def test_each_baseline_returns_the_exact_first_input(setup, name):
    case, mpc, cond, x = setup
    solver = {"daqp": lambda: mb.DaqpCondensed(mpc, cond), "qpoases": lambda: mb.QpoasesCondensed(mpc, cond),
              "hpipm": lambda: mb.HpipmSparse(mpc), "ipopt": lambda: mb.IpoptQP(mpc)}[name]()
    U, _ = mb.exact_input(cond, x - case.x_eq)
    for _ in range(2):  # the cold solve and a warm one at the same state
        u, _, ok = solver(x)
        assert ok
        # 1e-6 rad: Ipopt's tol 1e-8 and HPIPM's absolute 1e-8 residuals leave ~1e-8 rad here
        assert np.max(np.abs(u - case.u_eq - U[: mpc.n_inputs])) < 1e-6


def test_default_daqp_is_exact_where_osqp_at_its_default_tolerance_is_far_off():
    """Issue 14 item 5, the bench's worst kind of state: horizon 50, the cold first step of scenario seed 2. OSQP at
    LinearMPC's default eps (3e-5) stops ~50 % of the bound range away from the exact QP's first input (measured
    49.8 %); the default solver (DAQP on the condensed QP) returns the exact one, cold and warm."""
    case = bench_mpc.paper_case()
    K = bench_mpc.lqr_gain(case)
    kick, _ = bench_mpc.disturbances(case, K, case.kick_factor, seed=2)
    x = case.x_eq + kick
    dense, sparse = bench_mpc.make_mpc(case, 50), bench_mpc.make_mpc(case, 50, solver="osqp")
    U, verified = mb.exact_input(mb.condense(dense), kick)
    assert verified
    exact = case.u_eq + U[:3]
    span = 2 * bench_mpc.DEFLECTION_LIMIT
    osqp = sparse.step(x)
    assert osqp.success and np.max(np.abs(osqp.u - exact)) / span > 0.10  # the failure this solver fixes
    for _ in range(2):  # cold, then warm from its own working set
        step = dense.step(x)
        assert step.success and step.status == "solved"
        assert np.max(np.abs(step.u - exact)) < 1e-6  # rad; DAQP stops at the KKT point: round-off
