"""Tests of tether_ocp.finite_horizon: the finite-horizon LQ terminal/tracking law (paper Eqs. 16, 20–23).

Kinds: closed forms (scalar Riccati equation, S_f = S∞), the infinite-horizon limit against
scipy's CARE, an independent Hamiltonian-exponential solution, a direct discretized QP of the same
problem (with its predicted second-order gap), the necessary conditions (co-state sign), two
methods agreeing, and bad input.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.integrate import quad, simpson

from tether_ocp.errors import ParameterError, ShapeError
from tether_ocp.finite_horizon import FiniteHorizonLQ, finite_horizon_lq


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


# a small lightly damped, coupled system used by several tests (one input, three states)
A3 = np.array([[0.0, 1.0, 0.0], [-1.0, -0.1, 0.5], [0.0, 0.0, -0.3]])
B3 = np.array([[0.0], [1.0], [0.5]])
Q3 = np.diag([1.0, 0.5, 0.2])
R3 = np.array([[0.3]])
SF3 = np.diag([10.0, 5.0, 1.0])
ZF3 = np.array([1.0, 0.0, -0.5])
ZR3 = np.array([0.2, 0.0, 0.1])
X03 = np.array([0.5, -0.3, 0.2])


def _random_system(n: int, m: int, seed: int):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) / np.sqrt(n)
    B = rng.normal(size=(n, m))
    L = rng.normal(size=(n, n))
    return A, B, L @ L.T / n + 0.1 * np.eye(n), np.diag(rng.uniform(0.5, 2.0, m)), rng


# ---------------------------------------------------------------- closed forms and limits
def test_terminal_weight_equal_to_care_solution_gives_constant_riccati():
    # S∞ is a fixed point of the Riccati flow: S_f = S∞ gives S(t) ≡ S∞ (to roundoff)
    S_inf = scipy.linalg.solve_continuous_are(A3, B3, Q3, R3)
    lq = finite_horizon_lq(A3, B3, Q3, R3, S_f=S_inf, z_f=np.zeros(3), t_f=50.0)
    assert lq.method == "exact"
    assert _rel(lq.S_grid, np.broadcast_to(S_inf, lq.S_grid.shape)) < 1e-12
    assert _rel(lq.S([0.3, 17.77, 49.9]), np.broadcast_to(S_inf, (3, 3, 3))) < 1e-12
    K_inf = np.linalg.solve(R3, B3.T @ S_inf)
    assert _rel(lq.gain(0.0), K_inf) < 1e-12
    assert np.max(np.abs(lq.s_grid)) == 0.0 and np.max(np.abs(lq.k_grid)) == 0.0  # z_f = 0, z_r = 0


def test_gain_tends_to_lqr_gain_as_horizon_grows():
    A, B, Q, R, _ = _random_system(5, 2, seed=3)
    S_inf = scipy.linalg.solve_continuous_are(A, B, Q, R)
    K_inf = np.linalg.solve(R, B.T @ S_inf)
    slowest = -np.max(np.linalg.eigvals(A - B @ K_inf).real)
    errors = []
    for horizon in (5.0, 20.0, 80.0):
        lq = finite_horizon_lq(A, B, Q, R, S_f=np.zeros((5, 5)), z_f=np.zeros(5), t_f=horizon, t0=0.0)
        errors.append(_rel(lq.gain(0.0), K_inf))
    assert errors[0] > errors[1] > errors[2]
    # Δ(t0) decays like e^{−2 |Re λ_slowest| T} (slowest closed-loop mode ≈ 0.24/s): at T = 80 that
    # is e^{−38}, below roundoff, so what is left is the CARE solution's own accuracy
    assert 2 * slowest * 80.0 > 35
    assert errors[2] < 1e-11


@pytest.mark.parametrize("a", [-1.0, 0.0, 0.7])
@pytest.mark.parametrize("s_f", [0.0, 0.3, 10.0])
@pytest.mark.parametrize("method", ["exact", "ode"])
def test_scalar_riccati_closed_form(a, s_f, method):
    # dS/dτ = q + 2aS − gS² (τ = t_f − t, g = b²/r) separates: with the roots S± = (a ± β)/g,
    # β = √(a² + gq): (S − S+)/(S − S−) = C e^{−2βτ}, C = (s_f − S+)/(s_f − S−).
    b, q, r, t_f = 0.8, 2.0, 0.5, 3.0
    g = b * b / r
    beta = np.sqrt(a * a + g * q)
    Sp, Sm = (a + beta) / g, (a - beta) / g
    C = (s_f - Sp) / (s_f - Sm)

    def S_exact(t):
        e = C * np.exp(-2 * beta * (t_f - t))
        return (Sp - Sm * e) / (1 - e)

    z_f = 0.7
    lq = finite_horizon_lq([[a]], [[b]], [[q]], [[r]], S_f=[[s_f]], z_f=[z_f], t_f=t_f, method=method, grid_step=0.25)
    t = np.array([0.0, 0.1, 1.234, 2.5, 2.99, 3.0])
    tol = 1e-13 if method == "exact" else 1e-8  # exact: roundoff (observed 1e-15); ode: Radau rtol 1e-10
    assert _rel(lq.S(t)[:, 0, 0], S_exact(t)) < tol
    assert _rel(lq.S_grid[:, 0, 0], S_exact(lq.t)) < tol
    # s(τ) = s_f exp(∫_0^τ (a − g S) dρ) for z_r = 0 (homogeneous Eq. 23), by adaptive quadrature
    for ti in (0.0, 1.234):
        expo = quad(lambda rho: a - g * S_exact(t_f - rho), 0.0, t_f - ti, epsabs=1e-14, epsrel=1e-13)[0]
        assert abs(lq.s(ti)[0] - s_f * z_f * np.exp(expo)) <= tol * max(1.0, s_f * z_f)


def test_agrees_with_hamiltonian_exponential_on_short_horizon():
    # independent of the CARE: [X; Y](τ) = e^{−Hτ} [I; S_f], S = Y X⁻¹ (well conditioned for τ ≤ 2 here)
    A, B, Q, R, rng = _random_system(4, 2, seed=11)
    S_f = np.diag(rng.uniform(0, 3, 4))
    G = B @ np.linalg.solve(R, B.T)
    H = np.block([[A, -G], [-Q, -A.T]])
    lq = finite_horizon_lq(A, B, Q, R, S_f=S_f, z_f=np.zeros(4), t_f=2.0, t0=0.0, grid_step=0.1)
    for t in (1.9, 1.05, 0.0):
        XY = scipy.linalg.expm(-H * (2.0 - t)) @ np.vstack([np.eye(4), S_f])
        assert _rel(lq.S(t), XY[4:] @ np.linalg.inv(XY[:4])) < 1e-11


# ---------------------------------------------------------------- against a direct QP of the same problem
def _zoh_qp_cost(A, B, Q, R, S_f, z_f, z_r, x0, horizon, N) -> float:
    """Optimum of the LQ problem over piecewise-constant u on N equal steps (exact ZOH, exact cost).

    ``w = (x, u, 1)`` obeys ``ẇ = F w`` on a step; the exact stage cost is ``½ w_kᵀ M w_k`` with
    ``M = ∫_0^h e^{Fᵀρ} Q_w e^{Fρ} dρ`` (Van Loan). The equality-constrained QP is solved by a
    sparse KKT system.
    """
    n, m = B.shape
    h = horizon / N
    z = np.zeros(n) if z_r is None else z_r
    nw = n + m + 1
    F = np.zeros((nw, nw))
    F[:n, :n], F[:n, n : n + m] = A, B
    Qw = np.zeros((nw, nw))
    Qw[:n, :n], Qw[n : n + m, n : n + m] = Q, R
    Qw[:n, -1] = Qw[-1, :n] = -Q @ z
    Qw[-1, -1] = z @ Q @ z
    X = scipy.linalg.expm(np.block([[-F.T, Qw], [np.zeros((nw, nw)), F]]) * h)
    Phi = X[nw:, nw:]
    M = Phi.T @ X[:nw, nw:]
    M = 0.5 * (M + M.T)
    Ad, Bd = Phi[:n, :n], Phi[:n, n : n + m]
    nx = n * (N + 1)
    nz = nx + m * N
    ix = lambda k: np.arange(n * k, n * k + n)  # noqa: E731
    iu = lambda k: np.arange(nx + m * k, nx + m * k + m)  # noqa: E731
    rows, cols, vals = [], [], []

    def put(r, c, blk):
        rr, cc = np.meshgrid(r, c, indexing="ij")
        rows.append(rr.ravel()), cols.append(cc.ravel()), vals.append(np.asarray(blk).ravel())

    g = np.zeros(nz)
    const = 0.0
    for k in range(N):
        xi, ui = ix(k), iu(k)
        put(xi, xi, M[:n, :n]), put(ui, ui, M[n : n + m, n : n + m])
        put(xi, ui, M[:n, n : n + m]), put(ui, xi, M[n : n + m, :n])
        g[xi] += M[:n, -1]
        g[ui] += M[n : n + m, -1]
        const += 0.5 * M[-1, -1]
    put(ix(N), ix(N), S_f)
    g[ix(N)] -= S_f @ z_f
    const += 0.5 * z_f @ S_f @ z_f
    Hq = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(nz, nz)).tocsr()
    rows, cols, vals = [], [], []
    put(ix(0), ix(0), np.eye(n))
    for k in range(N):
        r = ix(k + 1)
        put(r, ix(k + 1), np.eye(n)), put(r, ix(k), -Ad), put(r, iu(k), -Bd)
    C = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(nx, nz)).tocsr()
    d = np.zeros(nx)
    d[:n] = x0
    sol = spla.spsolve(sp.bmat([[Hq, C.T], [C, None]]).tocsc(), np.concatenate([-g, d]))
    v = sol[:nz]
    return float(0.5 * v @ (Hq @ v) + g @ v + const)


@pytest.mark.parametrize("z_r", [None, ZR3], ids=["z_r=0", "z_r=const"])
def test_cost_equals_direct_qp_optimum(z_r):
    horizon, N = 4.0, 200
    lq = finite_horizon_lq(A3, B3, Q3, R3, S_f=SF3, z_f=ZF3, z_r=z_r, t_f=horizon)
    J = lq.cost(X03)
    J_qp = _zoh_qp_cost(A3, B3, Q3, R3, SF3, ZF3, z_r, X03, horizon, N)
    # The QP optimizes the same (exactly integrated) cost over piecewise-constant u, a subset of
    # the continuous problem's controls: J_qp ≥ J*. Replacing the optimal u by its step averages
    # costs ½·(h²/12)∫u̇ᵀRu̇ dt to leading order (the state cost of the zero-mean, in-step error is
    # O(h⁴)), so the gap is predicted, not just bounded; its relative error is O(h²) (≈ 1e-5 here).
    h = horizon / N
    t = np.linspace(0.0, horizon, 4001)
    u = lq.simulate_linear(X03, t).u
    du = np.gradient(u[:, 0], t)
    predicted_gap = h**2 / 24 * simpson(du * R3[0, 0] * du, x=t)
    assert J_qp > J
    assert abs((J_qp - J) / predicted_gap - 1.0) < 1e-3


def test_simulated_trajectory_cost_equals_cost_formula():
    lq = finite_horizon_lq(A3, B3, Q3, R3, S_f=SF3, z_f=ZF3, z_r=ZR3, t_f=4.0)
    t = np.linspace(0.0, 4.0, 4001)
    traj = lq.simulate_linear(X03, t)
    x, u = traj.x, traj.u
    e = x - ZR3
    running = np.einsum("ti,ij,tj->t", e, Q3, e) + np.einsum("ti,ij,tj->t", u, R3, u)
    J = 0.5 * (x[-1] - ZF3) @ SF3 @ (x[-1] - ZF3) + 0.5 * simpson(running, x=t)
    assert abs(J - lq.cost(X03)) < 1e-10 * abs(J)  # Simpson, h = 1e-3: error ~h⁴·‖(·)⁗‖


def test_costate_split_sign_satisfies_necessary_conditions():
    # Integrate the Hamiltonian system (Eq. 21 with z_r) forward from λ0 = S x0 − s (this module's
    # split): it must follow the feedback trajectory and end at λ_f = S_f(x_f − z_f). The text's
    # λ0 = S x0 + s (after Eq. 21) misses that terminal condition.
    lq = finite_horizon_lq(A3, B3, Q3, R3, S_f=SF3, z_f=ZF3, z_r=ZR3, t_f=4.0)
    n = 3
    G = B3 @ np.linalg.solve(R3, B3.T)
    H = np.zeros((2 * n + 1, 2 * n + 1))  # (x, λ, 1)
    H[:n, :n], H[:n, n : 2 * n], H[n : 2 * n, :n], H[n : 2 * n, n : 2 * n] = A3, -G, -Q3, -A3.T
    H[n : 2 * n, -1] = Q3 @ ZR3
    x_fb = lq.simulate_linear(X03, [0.0, 1.5, 4.0]).x
    for sign, should_match in ((-1.0, True), (+1.0, False)):
        lam0 = lq.S(0.0) @ X03 + sign * lq.s(0.0)
        w = [scipy.linalg.expm(H * t) @ np.concatenate([X03, lam0, [1.0]]) for t in (1.5, 4.0)]
        x_f, lam_f = w[-1][:n], w[-1][n : 2 * n]
        ok = _rel(lam_f, SF3 @ (x_f - ZF3)) < 1e-9 and _rel(w[0][:n], x_fb[1]) < 1e-9
        assert ok == should_match


# ---------------------------------------------------------------- terminal conditions and structure
def test_terminal_conditions_symmetry_and_psd():
    lq = finite_horizon_lq(A3, B3, Q3, R3, S_f=SF3, z_f=ZF3, z_r=ZR3, t_f=7.0, t0=1.0, grid_step=0.05)
    assert lq.t[0] == 1.0 and lq.t[-1] == 7.0
    assert _rel(lq.S_grid[-1], SF3) < 1e-14 and _rel(lq.s(7.0), SF3 @ ZF3) < 1e-14
    assert abs(lq.c_grid[-1] - ZF3 @ SF3 @ ZF3) < 1e-13
    assert np.max(np.abs(lq.S_grid - lq.S_grid.transpose(0, 2, 1))) == 0.0
    assert np.min(np.linalg.eigvalsh(lq.S_grid)) > -1e-12 * np.max(np.abs(lq.S_grid))
    assert _rel(lq.K_grid, np.einsum("ij,tjk->tik", np.linalg.solve(R3, B3.T), lq.S_grid)) < 1e-14
    assert _rel(lq.feedforward(lq.t[5]), lq.k_grid[5]) < 1e-14


def test_large_terminal_weight_reaches_target():
    miss = []
    for w in (1e4, 1e6):
        lq = finite_horizon_lq(A3, B3, Q3, R3, S_f=w * np.eye(3), z_f=ZF3, t_f=6.0)
        x = lq.simulate_linear(X03, [6.0]).x
        miss.append(np.linalg.norm(x[-1] - ZF3) / np.linalg.norm(ZF3))
    # the miss distance is O(1/‖S_f‖) for a controllable system: ×100 weight → ~×1/100 miss
    assert miss[1] < 1e-4 and 50 < miss[0] / miss[1] < 200


def test_dense_values_between_grid_points_are_exact():
    lq = finite_horizon_lq(A3, B3, Q3, R3, S_f=SF3, z_f=ZF3, z_r=ZR3, t_f=4.0, grid_step=0.5)
    fine = finite_horizon_lq(A3, B3, Q3, R3, S_f=SF3, z_f=ZF3, z_r=ZR3, t_f=4.0, grid_step=0.01)
    t = fine.t[1:-1:37]
    assert _rel(lq.S(t), fine.S(t)) < 1e-12 and _rel(lq.s(t), fine.s(t)) < 1e-12 and _rel(lq.c(t), fine.c(t)) < 1e-12
    assert _rel(lq.simulate_linear(X03, t).x, fine.simulate_linear(X03, t).x) < 1e-12


def test_stiff_long_horizon_is_stable():
    # eigenvalues from −2000 to ±5i and a slow unstable mode, 10⁴ s: no overflow, S(t0) → S∞
    rng = np.random.default_rng(5)
    blocks = [np.array([[-2000.0]]), np.array([[0.0, 5.0], [-5.0, -1e-3]]), np.array([[2e-3]]), np.array([[-1e-4]])]
    T = np.linalg.qr(rng.normal(size=(5, 5)))[0]
    A = T @ scipy.linalg.block_diag(*blocks) @ T.T
    B, Q, R = rng.normal(size=(5, 2)), np.eye(5), np.eye(2)
    z_f = np.zeros(5)
    z_f[:2] = 1e-2
    lq = finite_horizon_lq(A, B, Q, R, S_f=100 * np.eye(5), z_f=z_f, t_f=1e4, grid_step=10.0)
    assert np.all(np.isfinite(lq.S_grid)) and np.all(np.isfinite(lq.s_grid))
    assert _rel(lq.S_grid[0], scipy.linalg.solve_continuous_are(A, B, Q, R)) < 1e-10
    assert _rel(lq.S_grid[-1], 100 * np.eye(5)) < 1e-14


# ---------------------------------------------------------------- two methods agree
def test_exact_and_ode_methods_agree_on_random_6_state_system():
    A, B, Q, R, rng = _random_system(6, 2, seed=7)
    S_f = np.diag(rng.uniform(0.0, 3.0, 6))
    z_f, z_r = rng.normal(size=6), rng.normal(size=6)
    kw = dict(S_f=S_f, z_f=z_f, z_r=z_r, t_f=3.0, grid_step=0.1)
    ex = finite_horizon_lq(A, B, Q, R, method="exact", **kw)
    od = finite_horizon_lq(A, B, Q, R, method="ode", **kw)
    assert (ex.method, od.method) == ("exact", "ode") and od.success
    # Radau at rtol 1e-10 (observed 1e-11..1e-10 on the grid and in its dense output)
    assert _rel(od.S_grid, ex.S_grid) < 1e-8 and _rel(od.s_grid, ex.s_grid) < 1e-8
    assert _rel(od.c_grid, ex.c_grid) < 1e-8
    t_off = np.array([0.037, 1.55, 2.999])
    assert _rel(od.gain(t_off), ex.gain(t_off)) < 1e-8 and _rel(od.feedforward(t_off), ex.feedforward(t_off)) < 1e-8
    x0 = rng.normal(size=6)
    assert abs(od.cost(x0) - ex.cost(x0)) < 1e-8 * abs(ex.cost(x0))


def test_callable_reference():
    A, B = A3[:2, :2], B3[:2]
    Q, R = Q3[:2, :2], R3
    kw = dict(S_f=SF3[:2, :2], z_f=ZF3[:2], t_f=2.0, grid_step=0.1)
    # a constant callable follows the Radau branch and must reproduce the closed form for constant z_r
    const = finite_horizon_lq(A, B, Q, R, z_r=lambda t: ZR3[:2], **kw)
    closed = finite_horizon_lq(A, B, Q, R, z_r=ZR3[:2], **kw)
    assert const.method == "exact" and const.success
    assert _rel(const.s_grid, closed.s_grid) < 1e-9 and _rel(const.c_grid, closed.c_grid) < 1e-9
    # a time-varying reference: exact S + Radau s against Radau on the full augmented equation
    z_r = lambda t: np.array([0.3 * np.sin(t), 0.1 * t])  # noqa: E731
    ex = finite_horizon_lq(A, B, Q, R, z_r=z_r, **kw)
    od = finite_horizon_lq(A, B, Q, R, z_r=z_r, method="ode", **kw)
    assert _rel(ex.s_grid, od.s_grid) < 1e-8 and _rel(ex.c_grid, od.c_grid) < 1e-8
    x0 = X03[:2]
    assert abs(ex.cost(x0) - od.cost(x0)) < 1e-8 * abs(od.cost(x0))
    assert _rel(ex.simulate_linear(x0).x, od.simulate_linear(x0).x) < 1e-8


@pytest.mark.parametrize("method", ["auto", "ode"])
def test_no_stabilizing_solution_needed(method):
    # an uncontrollable unstable mode: the algebraic Riccati equation has no stabilizing solution,
    # but the finite-horizon problem is well posed (the flow map never uses S∞)
    A = np.diag([0.5, -1.0])
    B = np.array([[0.0], [1.0]])
    with pytest.raises((np.linalg.LinAlgError, ValueError)):
        scipy.linalg.solve_continuous_are(A, B, np.eye(2), [[1.0]])
    lq = finite_horizon_lq(A, B, np.eye(2), [[1.0]], S_f=np.eye(2), z_f=[1.0, 0.0], t_f=2.0, method=method)
    assert lq.method == ("exact" if method == "auto" else "ode") and lq.success
    # the uncontrolled mode decouples: dS11/dτ = 2·0.5·S11 + 1, S11(0) = 1 → S11 = 2e^{τ} − 1;
    # s1 obeys ds1/dτ = 0.5 s1, s1(0) = 1 → s1 = e^{τ/2}
    tol = 1e-12 if method == "auto" else 1e-8
    assert abs(lq.S(0.0)[0, 0] - (2 * np.exp(2.0) - 1)) < tol * np.exp(2.0)
    assert abs(lq.s(0.0)[0] - np.exp(1.0)) < tol * np.exp(1.0)


# ---------------------------------------------------------------- bad input
GOOD = dict(A=A3, B=B3, Q=Q3, R=R3, S_f=SF3, z_f=ZF3, t_f=4.0)


@pytest.mark.parametrize(
    "change, error, match",
    [
        (dict(t_f=0.0), ParameterError, r"`t_f` must be greater than `t0` \(horizon > 0\); got t_f = 0, t0 = 0"),
        (dict(t_f=1.0, t0=2.0), ParameterError, r"`t_f` must be greater than `t0`"),
        (dict(t_f=np.inf), ParameterError, r"`t_f` must be a finite number \(s\); got inf"),
        (dict(z_r=np.ones(4)), ShapeError, r"`z_r` must have shape \(3,\); got shape \(4,\)"),
        (dict(z_r=lambda t: np.ones(2)), ShapeError, r"`z_r\(t\)` must return shape \(3,\); got shape \(2,\) at t = 0"),
        (dict(z_r=lambda t: 1 / 0), ParameterError, r"`z_r` must be callable as z_r\(t\)"),
        (dict(S_f=-np.eye(3)), ParameterError, r"`S_f` must be positive semidefinite; its smallest eigenvalue is -1"),
        (dict(S_f=np.triu(np.ones((3, 3)))), ParameterError, r"`S_f` must be symmetric"),
        (dict(Q=np.diag([1.0, -2.0, 1.0])), ParameterError, r"`Q` must be positive semidefinite"),
        (dict(R=[[0.0]]), ParameterError, r"`R` must be positive definite; its smallest eigenvalue is 0"),
        (dict(R=np.eye(2)), ShapeError, r"`R` must be \(1, 1\); got shape \(2, 2\)"),
        (dict(Q=np.eye(2)), ShapeError, r"`Q` must be \(3, 3\); got shape \(2, 2\)"),
        (dict(B=np.ones((2, 1))), ShapeError, r"`B` must have shape \(3, 1\); got shape \(2, 1\)"),
        (dict(A=np.ones((3, 2))), ShapeError, r"`A` must be square; got shape \(3, 2\)"),
        (dict(A=np.full((3, 3), np.nan)), ParameterError, r"`A` must be finite"),
        (dict(z_f=np.zeros(2)), ShapeError, r"`z_f` must have shape \(3,\); got shape \(2,\)"),
        (dict(method="rk4"), ParameterError, r"`method` must be one of 'auto', 'exact', 'ode'; got 'rk4'"),
        (dict(grid_step=0.0), ParameterError, r"`grid_step` must be a positive finite number \(s\); got 0"),
    ],
)
def test_bad_input_raises(change, error, match):
    kw = {**GOOD, **change}
    A, B, Q, R = kw.pop("A"), kw.pop("B"), kw.pop("Q"), kw.pop("R")
    with pytest.raises(error, match=match):
        finite_horizon_lq(A, B, Q, R, **kw)


def test_every_argument_is_documented():
    import inspect

    doc = finite_horizon_lq.__doc__
    for name in inspect.signature(finite_horizon_lq).parameters:
        assert f"\n    {name} :" in doc, name


def test_evaluation_outside_horizon_raises():
    lq = finite_horizon_lq(A3, B3, Q3, R3, S_f=SF3, z_f=ZF3, t_f=4.0, t0=1.0)
    assert isinstance(lq, FiniteHorizonLQ)
    with pytest.raises(ParameterError, match=r"`t` must lie in the horizon \[t0, t_f\] = \[1, 4\] s"):
        lq.gain(0.5)
    with pytest.raises(ParameterError, match=r"`t` must lie in the horizon"):
        lq.S([2.0, 4.5])
    with pytest.raises(ShapeError, match=r"`x0` must have shape \(3,\)"):
        lq.cost(np.zeros(2))


# ---------------------------------------------------------------------------------------------
# polynomial-reference tracking (exact, augmented) against the callable-reference solution
def test_polynomial_tracking_matches_callable_reference():
    from tether_ocp.finite_horizon import polynomial_tracking_lq

    A = np.array([[0.0, 1.0], [-1.0, -0.1]])
    B = np.array([[0.0], [1.0]])
    Q, R = np.diag([10.0, 1.0]), np.array([[0.5]])
    S_f, z_f, t_f = np.diag([100.0, 10.0]), np.array([1.0, 0.0]), 5.0
    coeffs = np.stack([0 * z_f, 0 * z_f, 3 * z_f, -2 * z_f])  # smoothstep from 0 to z_f
    z_r = lambda t: z_f * (3 * (t / t_f) ** 2 - 2 * (t / t_f) ** 3)  # noqa: E731
    poly = polynomial_tracking_lq(A, B, Q, R, S_f=S_f, z_f=z_f, t_f=t_f, z_r_coeffs=coeffs, grid_step=0.05)
    ref = finite_horizon_lq(A, B, Q, R, S_f=S_f, z_f=z_f, t_f=t_f, z_r=z_r, grid_step=0.05)
    x0 = np.array([0.2, -0.1])
    assert poly.cost(x0) == pytest.approx(ref.cost(x0), rel=1e-6)
    for t in (0.0, 1.3, 4.9):
        i = int(np.argmin(np.abs(poly.t - t)))
        assert np.allclose(poly.K_grid[i], ref.gain(poly.t[i]), rtol=1e-8, atol=1e-10)
        assert np.allclose(poly.k_grid[i], ref.feedforward(poly.t[i]), rtol=1e-6, atol=1e-9)


def test_polynomial_tracking_bad_coefficients():
    from tether_ocp.finite_horizon import polynomial_tracking_lq

    with pytest.raises(ShapeError, match="z_r_coeffs"):
        polynomial_tracking_lq(np.eye(2), np.ones((2, 1)), np.eye(2), np.eye(1), S_f=np.eye(2), z_f=np.zeros(2), t_f=1.0,
                               z_r_coeffs=np.zeros((3, 3)))


def test_simulate_linear_returns_a_trajectory():
    from tether_ocp.trajectory import Trajectory

    for method in ("exact", "ode"):
        lq = finite_horizon_lq(A3, B3, Q3, R3, S_f=SF3, z_f=ZF3, z_r=ZR3, t_f=4.0, method=method)
        traj = lq.simulate_linear(X03, [0.0, 1.0, 4.0])
        assert isinstance(traj, Trajectory) and traj.success
        assert traj.state_names == ("x_0", "x_1", "x_2") and traj.input_names == ("u_0",) and traj.state_units == ()
        np.testing.assert_array_equal(traj.t, [0.0, 1.0, 4.0])
        np.testing.assert_array_equal(traj.x[0], X03)
        # u is the optimal law u = −K(t)x + k(t) at the samples
        u = [-lq.gain(t) @ x + lq.feedforward(t) for t, x in zip(traj.t, traj.x)]
        assert _rel(traj.u, np.array(u)) < 1e-12
    assert lq.simulate_linear(X03).t.shape == lq.t.shape  # default: the grid


def test_polynomial_tracking_validates_like_finite_horizon_lq():
    from tether_ocp.finite_horizon import polynomial_tracking_lq

    kw = dict(S_f=np.eye(2), z_f=np.zeros(2), t_f=1.0)
    A, B, Q, R = np.eye(2), np.ones((2, 1)), np.eye(2), np.eye(1)
    with pytest.raises(ParameterError, match=r"`z_r_coeffs` must be finite"):
        polynomial_tracking_lq(A, B, Q, R, **kw, z_r_coeffs=np.full((2, 2), np.nan))
    with pytest.raises(ParameterError, match=r"`Q` must be finite"):
        polynomial_tracking_lq(A, B, np.full((2, 2), np.nan), R, **kw, z_r_coeffs=np.zeros((2, 2)))
    with pytest.raises(ParameterError, match=r"`t_f` must be greater than `t0`"):
        polynomial_tracking_lq(A, B, Q, R, **{**kw, "t_f": 0.0}, z_r_coeffs=np.zeros((2, 2)))
    with pytest.raises(ShapeError, match=r"`x0` must have shape \(2,\)"):
        polynomial_tracking_lq(A, B, Q, R, **kw, z_r_coeffs=np.zeros((2, 2))).cost(np.zeros(3))


# ---------------------------------------------------------------- issue 13: no silent NaN
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_an_unreachable_unstable_mode_overflows_into_a_failure_not_nan_gains():
    A, B = np.diag([1.0, -1.0]), np.array([[0.0], [1.0]])
    lq = finite_horizon_lq(A, B, np.eye(2), [[1.0]], S_f=np.eye(2), z_f=np.zeros(2), t_f=400.0)
    assert not np.all(np.isfinite(lq.K_grid))  # the overflow is real: e^(2 * 400)
    assert lq.success is False
    assert "overflowed" in lq.message and "S" in lq.message and "not finite at t = " in lq.message
    assert "unstable mode the input cannot reach" in lq.message and "eigenvalue(s) 1 1/s" in lq.message
    from tether_ocp.finite_horizon import polynomial_tracking_lq
    poly = polynomial_tracking_lq(A, B, np.eye(2), [[1.0]], S_f=np.eye(2), z_f=np.zeros(2), t_f=400.0, z_r_coeffs=np.zeros((2, 2)))
    assert poly.success is False and "overflowed" in poly.message


def test_the_same_unreachable_mode_over_a_short_horizon_is_finite_and_succeeds():
    lq = finite_horizon_lq(np.diag([1.0, -1.0]), [[0.0], [1.0]], np.eye(2), [[1.0]], S_f=np.eye(2), z_f=np.zeros(2), t_f=10.0)
    assert lq.success and np.all(np.isfinite(lq.S_grid)) and np.all(np.isfinite(lq.K_grid))


# ---------------------------------------------------------------- issue 14: Davison–Maki, with the stiff fallback
@pytest.mark.parametrize("a, step, kind", [(-1.0, 0.25, "Davison–Maki"), (-800.0, 1.0, "scattering")])
def test_exact_method_picks_davison_maki_or_the_stiff_fallback_and_both_match_the_closed_form(a, step, kind):
    # the scalar closed form of test_scalar_riccati_closed_form; a = -800 1/s on 1 s steps has rho*delta = 800,
    # which would need 67 Davison–Maki substeps per step (> 8): the scattering form with doubling takes over
    b, q, r, t_f, s_f = 0.8, 2.0, 0.5, 6.0, 10.0
    g = b * b / r
    beta = np.sqrt(a * a + g * q)
    Sp, Sm = (a + beta) / g, (a - beta) / g
    C = (s_f - Sp) / (s_f - Sm)
    t = np.array([0.0, 0.3, 2.5, 5.9, 5.999, 6.0])
    e = C * np.exp(-2 * beta * (t_f - t))
    lq = finite_horizon_lq([[a]], [[b]], [[q]], [[r]], S_f=[[s_f]], z_f=[0.0], t_f=t_f, grid_step=step)
    assert kind in lq.message and lq.success
    assert _rel(lq.S(t)[:, 0, 0], (Sp - Sm * e) / (1 - e)) < 1e-12  # roundoff (observed <= 1e-14)
