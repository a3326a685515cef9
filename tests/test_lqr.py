"""Tests of tether_ocp.lqr: closed forms, Riccati residuals, agreement with scipy, the sign
convention, one bad input per validation rule, and Bryson's rule."""

from __future__ import annotations

import dataclasses
import inspect
import math

import numpy as np
import pytest
import scipy.linalg as sla

from tether_ocp.errors import ControlDesignError, ParameterError, ShapeError
from tether_ocp.lqr import LQRResult, bryson, lqr, riccati_residual

# Residual target of the module (relative, see riccati_residual); a backward-stable CARE solver
# reaches a few ε on these well-conditioned problems, so 1e-12 leaves three orders of margin.
RESIDUAL_TOL = 1e-12


def random_system(n: int, m: int, seed: int, cross: bool = False):
    """A seeded random (A, B, Q, R, N): A = randn/√n has about half its eigenvalues in Re > 0;
    B is dense (so (A, B) is controllable with probability 1); Q, R are random SPD; N (optional)
    is Q^{1/2} W R^{1/2} with ‖W‖₂ = 0.5 so that [[Q, N], [Nᵀ, R]] ⪰ 0."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) / math.sqrt(n)
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((n, n))
    Q = C @ C.T / n + 0.1 * np.eye(n)
    D = rng.standard_normal((m, m))
    R = D @ D.T / m + 0.5 * np.eye(m)
    N = None
    if cross:
        W = rng.standard_normal((n, m))
        W *= 0.5 / np.linalg.norm(W, 2)
        N = sla.sqrtm(Q).real @ W @ sla.sqrtm(R).real
    return A, B, Q, R, N


# ------------------------------------------------------------------------------------------------
# closed forms
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("a, b, q, r", [(1.0, 1.0, 1.0, 1.0), (-2.0, 0.5, 3.0, 0.1), (3.0, -2.0, 0.5, 4.0),
                                        (0.0, 1.0, 1.0, 1.0), (-1.0, 1.0, 0.0, 1.0), (1e-3, 1e2, 1e-4, 1e3)])
def test_scalar_closed_form(a, b, q, r):
    # Scalar CARE: 2as - (b²/r)s² + q = 0, a quadratic in s with roots
    #   s = r(a ± √(a² + b²q/r)) / b².
    # Closed loop: a - bK = a - b²s/r = ∓√(a² + b²q/r), so the stabilizing root takes "+":
    #   S = r(a + √(a² + b²q/r)) / b²,  K = bS/r,  E = -√(a² + b²q/r).
    # Check: q = 0, a < 0 gives S = r(a + |a|)/b² = 0 (a stable plant needs no control).
    root = math.sqrt(a * a + b * b * q / r)
    S_exact = r * (a + root) / b**2
    res = lqr(a, b, q, r)  # scalars are accepted as 1 x 1 matrices
    # 1e-12 relative: the scalar formula itself loses ~|a|/root digits to cancellation at most.
    assert res.S[0, 0] == pytest.approx(S_exact, rel=1e-12, abs=1e-14)
    assert res.K[0, 0] == pytest.approx(b * S_exact / r, rel=1e-12, abs=1e-14)
    assert res.E[0] == pytest.approx(-root, rel=1e-12)


def test_double_integrator_closed_form():
    # A = [[0, 1], [0, 0]], B = [[0], [1]], Q = I, R = 1. With S = [[s1, s2], [s2, s3]] the CARE
    # entries read  (1,1): 1 - s2² = 0;  (1,2): s1 - s2 s3 = 0;  (2,2): 2 s2 + 1 - s3² = 0,
    # so s2 = 1 (S ⪰ 0), s3 = √3, s1 = √3 and K = BᵀS = [1, √3]; E = (-√3 ± i)/2.
    K, S, E = lqr([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), [[1.0]])
    r3 = math.sqrt(3.0)
    np.testing.assert_allclose(S, [[r3, 1.0], [1.0, r3]], rtol=1e-13)
    np.testing.assert_allclose(K, [[1.0, r3]], rtol=1e-13)
    np.testing.assert_allclose(np.sort_complex(E), [(-r3 - 1j) / 2, (-r3 + 1j) / 2], rtol=1e-13)


def test_result_unpacks_and_is_frozen():
    res = lqr([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), [[1.0]])
    assert isinstance(res, LQRResult)
    K, S, E = res
    assert K is res.K and S is res.S and E is res.E
    assert K.shape == (1, 2) and S.shape == (2, 2) and E.shape == (2,)
    assert res.method in ("schur", "schur+newton")
    assert res.riccati_residual <= RESIDUAL_TOL
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.K = K  # type: ignore[misc]


# ------------------------------------------------------------------------------------------------
# residuals and agreement with scipy
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("cross", [False, True], ids=["N=None", "N"])
@pytest.mark.parametrize("n", [2, 3, 5, 8, 12, 20, 30])
def test_agrees_with_scipy_on_random_systems(n, cross):
    m = max(1, n // 4)
    A, B, Q, R, N = random_system(n, m, seed=100 + n, cross=cross)
    assert np.any(np.linalg.eigvals(A).real > 0.0)  # the test is about unstable plants too
    res = lqr(A, B, Q, R, N)
    X = sla.solve_continuous_are(A, B, Q, R, s=N)

    # the plug-back check, with the residual recomputed independently of the result field
    assert res.riccati_residual <= RESIDUAL_TOL
    assert riccati_residual(A, B, Q, R, res.S, N) <= RESIDUAL_TOL
    # forward agreement: both solvers are backward stable, the forward error is bounded by
    # cond(CARE)·residual; 1e-9 relative is loose for these moderately conditioned problems.
    np.testing.assert_allclose(res.S, X, rtol=0, atol=1e-9 * np.abs(X).max())
    Nz = np.zeros((n, m)) if N is None else N
    np.testing.assert_allclose(res.K, np.linalg.solve(R, B.T @ X + Nz.T), rtol=0,
                               atol=1e-9 * max(1.0, np.abs(res.K).max()))
    # S is symmetric PSD, E is the spectrum of A - BK and lies in the open left half plane
    np.testing.assert_array_equal(res.S, res.S.T)
    assert np.linalg.eigvalsh(res.S).min() >= -1e-12 * np.abs(res.S).max()
    np.testing.assert_allclose(np.sort_complex(res.E), np.sort_complex(np.linalg.eigvals(A - B @ res.K)),
                               rtol=1e-10, atol=1e-12)
    assert res.E.real.max() < 0.0


def tether_like(n: int, m: int, seed: int):
    """Lightly damped oscillators (ζ ≤ 0.05, ω from 1e-3 to 1 rad/s), two of them unstable, plus
    an unstable real mode, in mixed coordinates; Bryson-like Q over four decades (as bench/lqr.py)."""
    rng = np.random.default_rng(seed)
    blocks = []
    for i in range(n // 2 - 1):
        w = float(np.exp(rng.uniform(np.log(1e-3), 0.0)))
        sigma = -rng.uniform(1e-3, 5e-2) * w if i >= 2 else rng.uniform(0.01, 0.1) * w
        blocks.append(np.array([[sigma, w], [-w, sigma]]))
    blocks.append(np.diag([5e-3, -0.5]))
    U1, _ = np.linalg.qr(rng.standard_normal((n, n)))
    T = U1 @ np.diag(np.exp(rng.uniform(-1.0, 1.0, n)))
    A = T @ sla.block_diag(*blocks) @ np.linalg.inv(T)
    B = rng.standard_normal((n, m)) / math.sqrt(n)
    Q = np.diag(10.0 ** rng.uniform(-2.0, 2.0, n))
    return A, B, Q, np.eye(m)


@pytest.mark.parametrize("n", [12, 24])
def test_lightly_damped_system_is_refined(n):
    # slow, lightly damped modes put Hamiltonian eigenvalues near the imaginary axis: the Schur
    # solution alone has a residual of ~1e-11 here, and Newton–Kleinman must bring it under 1e-12
    A, B, Q, R = tether_like(n, 3, seed=n)
    res = lqr(A, B, Q, R)
    X = sla.solve_continuous_are(A, B, Q, R)
    assert res.method == "schur+newton" and 1 <= res.newton_steps <= 2
    assert res.riccati_residual <= RESIDUAL_TOL
    assert riccati_residual(A, B, Q, R, res.S) <= riccati_residual(A, B, Q, R, X)
    # forward agreement limited by scipy's own residual (~1e-11) times the conditioning
    np.testing.assert_allclose(res.S, X, rtol=0, atol=1e-6 * np.abs(X).max())
    assert res.E.real.max() < 0.0


def test_ill_conditioned_single_input_plant():
    # 24 states, 12 of them unstable, one input: ‖S‖ ≈ 1e9, cond(U11) ≈ 1e9. The cheap refinement
    # stalls and full Newton steps take over; scipy alone stays near 2e-7 here. Tolerances are
    # 10-100x above the values seen, since such residuals move with the BLAS's summation order.
    A, B, Q, R, _ = random_system(24, 1, seed=4)
    res = lqr(A, B, Q, R)
    X = sla.solve_continuous_are(A, B, Q, R)
    assert res.newton_steps >= 2
    assert res.riccati_residual <= 1e-10
    assert res.riccati_residual <= 1e-2 * riccati_residual(A, B, Q, R, X)
    assert res.E.real.max() < 0.0


def nearly_uncontrollable(k: int, eps: float):
    """k unstable modes 1, 1.1, ... that one input reaches through entries eps (mode 0 through 1):
    the PBH angles are ~eps (> 1e-8, so the pair is stabilizable), but ‖S‖ grows like eps^-(2k-2)."""
    lam = np.concatenate([1.0 + 0.1 * np.arange(k), [-1.0, -2.0]])
    B = np.ones((k + 2, 1))
    B[1:k] = eps
    return np.diag(lam), B, np.eye(k + 2), np.eye(1)


def test_fallback_to_qz_when_schur_does_not_stabilize():
    # ‖S‖ ≈ 1e18: the Hamiltonian's U11 is singular to working precision and its S does not
    # stabilize; scipy's QZ solution (residual ~4e-6) does, and Newton–Kleinman refines it.
    A, B, Q, R = nearly_uncontrollable(3, 1e-6)
    res = lqr(A, B, Q, R)
    assert res.method == "qz+newton"
    assert res.E.real.max() < 0.0
    assert res.riccati_residual <= 1e-10  # ~1e-13 seen; residuals of such problems move with rounding


def test_numerically_ill_posed_problem_raises():
    # ‖S‖ far beyond 1/ε: no solver finds a stabilizing S (scipy raises LinAlgError); lqr says why
    A, B, Q, R = nearly_uncontrollable(6, 1e-5)
    with pytest.raises(ControlDesignError, match=r"numerically ill-posed: neither .* stabilizes A - BK .*λ = 1\.1\+0j"):
        lqr(A, B, Q, R)


def test_zero_state_weight_on_stable_plant():
    # Q = 0 and A Hurwitz: doing nothing is optimal, S = 0, K = 0, E = eig(A)
    A = np.array([[-1.0, 2.0], [0.0, -3.0]])
    K, S, E = lqr(A, [[0.0], [1.0]], np.zeros((2, 2)), [[1.0]])
    np.testing.assert_allclose(S, 0.0, atol=1e-15)
    np.testing.assert_allclose(K, 0.0, atol=1e-15)
    np.testing.assert_allclose(np.sort(E.real), [-3.0, -1.0], rtol=1e-14)


def test_state_scaling_invariance():
    # Kilometres beside radians: x = D x̃ maps (A, B, Q) to (D⁻¹AD, D⁻¹B, DQD) and S to DSD.
    # Balancing must keep the residual at the ε level even for a 1e8 spread of units.
    A, B, Q, R, _ = random_system(8, 2, seed=7)
    D = np.diag(10.0 ** np.array([4, -4, 3, 0, -2, 2, -3, 1]))
    Di = np.linalg.inv(D)
    ref = lqr(A, B, Q, R)
    res = lqr(Di @ A @ D, Di @ B, D @ Q @ D, R)
    assert res.riccati_residual <= RESIDUAL_TOL
    np.testing.assert_allclose(Di @ res.S @ Di, ref.S, rtol=1e-9, atol=1e-9 * np.abs(ref.S).max())
    np.testing.assert_allclose(res.K @ Di, ref.K, rtol=1e-9, atol=1e-9 * np.abs(ref.K).max())


def test_riccati_residual_definition():
    # exact S of the double integrator: every entry of the residual is a cancellation of O(1) terms
    A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    r3 = math.sqrt(3.0)
    S = np.array([[r3, 1.0], [1.0, r3]])
    assert riccati_residual(A, B, np.eye(2), [[1.0]], S) <= 4 * np.finfo(float).eps
    # a perturbation dS changes the residual matrix by (A - BK)ᵀdS + dS(A - BK) to first order
    dS = 1e-6 * np.eye(2)
    Res = A.T @ (S + dS) + (S + dS) @ A - (S + dS) @ B @ B.T @ (S + dS) + np.eye(2)
    terms = (np.linalg.norm(np.eye(2)) + 2 * np.linalg.norm(A.T @ (S + dS))
             + np.linalg.norm((S + dS) @ B @ B.T @ (S + dS)))
    assert riccati_residual(A, B, np.eye(2), [[1.0]], S + dS) == pytest.approx(np.linalg.norm(Res) / terms,
                                                                              rel=1e-12)
    # trivial problem: Q = 0 and S = 0 give 0, not 0/0
    assert riccati_residual(-np.eye(2), B, np.zeros((2, 2)), [[1.0]], np.zeros((2, 2))) == 0.0


# ------------------------------------------------------------------------------------------------
# sign convention and optimality
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("cross", [False, True], ids=["N=None", "N"])
def test_feedback_sign_and_cost(cross):
    n, m = 6, 2
    A, B, Q, R, N = random_system(n, m, seed=11, cross=cross)
    Nz = np.zeros((n, m)) if N is None else N
    K, S, E = lqr(A, B, Q, R, N)

    def cost_matrix(F):
        # u = -F x: J(x0) = x0ᵀ P x0 with (A - BF)ᵀP + P(A - BF) + Q - N F - FᵀNᵀ + FᵀRF = 0
        Acl = A - B @ F
        assert np.linalg.eigvals(Acl).real.max() < 0.0
        return sla.solve_continuous_lyapunov(Acl.T, -(Q - Nz @ F - F.T @ Nz.T + F.T @ R @ F))

    assert np.linalg.eigvals(A - B @ K).real.max() < 0.0  # u = -Kx stabilizes ...
    assert np.linalg.eigvals(A + B @ K).real.max() > 0.0  # ... and u = +Kx does not, for this plant
    P = cost_matrix(K)
    # Lyapunov cost of the closed loop equals S (both ~1e-15 accurate; 1e-10 for the Lyapunov solve)
    np.testing.assert_allclose(P, S, rtol=0, atol=1e-10 * np.abs(S).max())
    x0 = np.random.default_rng(3).standard_normal(n)
    J = x0 @ P @ x0
    for seed in range(5):  # any small perturbation of the gain costs more (second order in ε)
        dK = 1e-3 * np.random.default_rng(seed).standard_normal((m, n))
        assert x0 @ cost_matrix(K + dK) @ x0 > J


# ------------------------------------------------------------------------------------------------
# bad inputs: one test per validation rule
# ------------------------------------------------------------------------------------------------
A2, B2, Q2, R1 = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), np.eye(2), np.eye(1)


@pytest.mark.parametrize("args, match", [
    ((np.ones((2, 3)), B2, Q2, R1), r"`A` must be square; got shape \(2, 3\)"),
    ((np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((0, 0)), R1), r"`A` must have at least one state"),
    ((A2, np.ones((3, 1)), Q2, R1), r"`B` must have shape \(2, 1\); got shape \(3, 1\)"),
    ((A2, np.ones(2), Q2, R1), r"`B` must be 2-D; got shape \(2,\)"),
    ((A2, np.ones((2, 0)), Q2, R1), r"`B` must have at least one column"),
    ((A2, B2, np.eye(3), R1), r"`Q` must have shape \(2, 2\); got shape \(3, 3\)"),
    ((A2, B2, Q2, np.eye(2)), r"`R` must have shape \(1, 1\); got shape \(2, 2\)"),
    ((A2, B2, Q2, R1, np.ones((1, 2))), r"`N` must have shape \(2, 1\); got shape \(1, 2\)"),
], ids=["A-square", "A-empty", "B-rows", "B-1d", "B-no-inputs", "Q-shape", "R-shape", "N-shape"])
def test_bad_shapes(args, match):
    with pytest.raises(ShapeError, match=match):
        lqr(*args)


@pytest.mark.parametrize("which", ["A", "B", "Q", "R", "N"])
def test_not_finite(which):
    args = dict(A=A2.copy(), B=B2.copy(), Q=Q2.copy(), R=R1.copy(), N=np.zeros((2, 1)))
    args[which][0, 0] = np.inf if which == "R" else np.nan
    with pytest.raises(ParameterError, match=rf"`{which}` must be finite; got NaN or inf at index \[0, 0\]"):
        lqr(**args)


def test_not_real():
    with pytest.raises(ParameterError, match=r"`A` must be a real 2-D array"):
        lqr(A2 + 1j, B2, Q2, R1)


def test_Q_not_symmetric():
    with pytest.raises(ParameterError, match=r"`Q` must be symmetric"):
        lqr(A2, B2, [[1.0, 0.5], [0.0, 1.0]], R1)


def test_Q_not_psd():
    with pytest.raises(ParameterError, match=r"`Q` must be positive semidefinite; its smallest eigenvalue is -1"):
        lqr(A2, B2, [[1.0, 0.0], [0.0, -1.0]], R1)


def test_R_not_symmetric():
    with pytest.raises(ParameterError, match=r"`R` must be symmetric"):
        lqr(A2, np.eye(2), Q2, [[1.0, 0.5], [0.0, 1.0]])


def test_R_not_pd():
    with pytest.raises(ParameterError, match=r"`R` must be positive definite; its smallest eigenvalue is 0"):
        lqr(A2, np.eye(2), Q2, [[1.0, 0.0], [0.0, 0.0]])


def test_joint_weight_not_psd():
    # Q = I, R = 1, N = [2, 0]ᵀ: the cost x₁² + u² + 4x₁u is negative at u = -x₁
    with pytest.raises(ParameterError, match=r"`\[\[Q, N\], \[N\^T, R\]\]` must be positive semidefinite.*`N`"):
        lqr(A2, B2, Q2, R1, [[2.0], [0.0]])


def test_not_stabilizable_real_mode():
    # state 0 is unstable (λ = 1) and B reaches only state 1
    with pytest.raises(ControlDesignError,
                       match=r"\(A, B\) must be stabilizable; mode λ = 1\+0j .*uncontrollable.*dominated by state 0 "):
        lqr(np.diag([1.0, -1.0]), [[0.0], [1.0]], np.eye(2), [[1.0]])


def test_not_stabilizable_names_mode_in_mixed_coordinates():
    # an unstable oscillator (0.1 ± 2i) hidden by a change of coordinates; B reaches the stable
    # part only. The error must give the eigenvalue and the state dominating its eigenvector.
    Am = np.zeros((4, 4))
    Am[:2, :2] = [[0.1, 2.0], [-2.0, 0.1]]
    Am[2:, 2:] = [[-1.0, 1.0], [0.0, -3.0]]
    Bm = np.array([[0.0], [0.0], [1.0], [1.0]])
    T = np.eye(4)
    T[3, 0] = 5.0  # x = T z: mode z₀ shows up mostly in state 3
    Ti = np.linalg.inv(T)
    v = np.linalg.eig(T @ Am @ Ti)[1]
    dominant = int(np.argmax(np.abs(v[:, np.argmax(np.linalg.eigvals(T @ Am @ Ti).real)])))
    assert dominant == 3
    with pytest.raises(ControlDesignError, match=r"mode λ = 0\.1\+2j .*dominated by state 3 "):
        lqr(T @ Am @ Ti, T @ Bm, np.eye(4), [[1.0]])


def test_not_stabilizable_on_imaginary_axis():
    # an undamped oscillator (±i) that B cannot reach: Re λ = 0 counts as "not stable"
    A = np.zeros((3, 3))
    A[:2, :2] = [[0.0, 1.0], [-1.0, 0.0]]
    A[2, 2] = -1.0
    with pytest.raises(ControlDesignError, match=r"stabilizable; mode λ = 0\+1j"):
        lqr(A, [[0.0], [0.0], [1.0]], np.eye(3), [[1.0]])


@pytest.mark.parametrize("B, ok", [([[1.0], [0.0]], False), ([[1.0], [1.0]], False), (np.eye(2), True)],
                         ids=["one-input", "one-input-mixed", "two-inputs"])
def test_repeated_eigenvalue_needs_as_many_inputs(B, ok):
    # A = I: λ = 1 has a two-dimensional eigenspace, so rank [A - I, B] = rank B must be 2
    if ok:
        assert lqr(np.eye(2), B, np.eye(2), np.eye(np.shape(B)[1])).riccati_residual <= RESIDUAL_TOL
    else:
        with pytest.raises(ControlDesignError, match=r"stabilizable; mode λ = 1\+0j"):
            lqr(np.eye(2), B, np.eye(2), [[1.0]])


@pytest.mark.parametrize("m, ok", [(1, False), (2, True)])
def test_repeated_complex_eigenvalue(m, ok):
    # two identical unstable oscillators (0.1 ± i, each twice): one input cannot steer both
    osc = np.array([[0.1, 1.0], [-1.0, 0.1]])
    A = sla.block_diag(osc, osc)
    B = np.random.default_rng(5).standard_normal((4, m))
    if ok:
        assert lqr(A, B, np.eye(4), np.eye(m)).riccati_residual <= RESIDUAL_TOL
    else:
        with pytest.raises(ControlDesignError, match=r"stabilizable; mode λ = 0\.1\+1j"):
            lqr(A, B, np.eye(4), np.eye(m))


def test_defective_eigenvalue():
    # double integrator: λ = 0 is defective (one eigenvector, e₀); pushing on the velocity
    # controls it, pushing on the position does not
    assert lqr(A2, [[0.0], [1.0]], Q2, R1).riccati_residual <= RESIDUAL_TOL
    with pytest.raises(ControlDesignError, match=r"stabilizable; mode λ = 0\+0j .*state 0 "):
        lqr(A2, [[1.0], [0.0]], Q2, R1)


def test_uncontrollable_stable_mode_is_accepted():
    res = lqr(np.diag([-1.0, 1.0]), [[0.0], [1.0]], np.eye(2), [[1.0]])
    assert np.any(np.isclose(res.E, -1.0))  # the stable mode stays where it is
    assert res.riccati_residual <= RESIDUAL_TOL


def test_not_detectable():
    # state 0 is unstable and carries no weight: the optimal cost would ignore it
    with pytest.raises(ControlDesignError,
                       match=r"\(Q\^\{1/2\}, A\) must be detectable; mode λ = 1\+0j "
                             r".*unobservable.*dominated by state 0 "):
        lqr(np.diag([1.0, -1.0]), np.eye(2), np.diag([0.0, 1.0]), np.eye(2))


def test_unobservable_stable_mode_is_accepted():
    res = lqr(np.diag([-1.0, 1.0]), np.eye(2), np.diag([0.0, 1.0]), np.eye(2))
    assert res.riccati_residual <= RESIDUAL_TOL
    assert abs(res.S[0, 0]) < 1e-15  # the unweighted, stable, decoupled state costs nothing


def test_poorly_scaled_weights_still_detectable():
    # Bryson weights in metres and radians: weights 1e-10 and 1e2 are both "positive"
    Q, R = bryson([1e5, 0.1], [1.0])
    res = lqr(np.diag([1e-3, 2e-3]), [[1.0], [1.0]], Q, R)
    assert res.riccati_residual <= RESIDUAL_TOL


def test_not_detectable_with_cross_term():
    # scalar a = b = q = r = 1, N = 1: cost (x + u)², A - BR⁻¹Nᵀ = 0, Q - NR⁻¹Nᵀ = 0:
    # u = -x costs nothing and leaves the marginal mode λ = 0 unobservable
    with pytest.raises(ControlDesignError,
                       match=r"\(\(Q - N R⁻¹ Nᵀ\)\^\{1/2\}, A - B R⁻¹ Nᵀ\) must be detectable"):
        lqr(1.0, 1.0, 1.0, 1.0, 1.0)


def test_unstable_mode_among_many_stable_ones():
    # 20 states, one unstable mode (λ = 0.5) in mixed coordinates, the other 19 stable: the PBH
    # tests look at that mode alone, and the errors still name it and the state dominating it
    n = 20
    rng = np.random.default_rng(8)
    T = np.eye(n) + 0.1 * rng.standard_normal((n, n))
    T[7, 0] = 5.0  # x = T z: mode z₀ shows up mostly in state 7
    A = T @ np.diag(np.r_[0.5, -np.linspace(0.5, 3.0, n - 1)]) @ np.linalg.inv(T)
    Bm = rng.standard_normal((n, 2))
    assert lqr(A, T @ Bm, np.eye(n), np.eye(2)).riccati_residual <= RESIDUAL_TOL
    Bm[0] = 0.0  # the inputs no longer reach z₀
    with pytest.raises(ControlDesignError, match=r"\(A, B\) must be stabilizable; mode λ = 0\.5\+0j .*state 7 "):
        lqr(A, T @ Bm, np.eye(n), np.eye(2))
    Bm[0] = 1.0
    v = T[:, 0]  # the mode's eigenvector: a weight blind to it alone leaves it unobservable
    with pytest.raises(ControlDesignError, match=r"must be detectable; mode λ = 0\.5\+0j .*state 7 "):
        lqr(A, T @ Bm, np.eye(n) - np.outer(v, v) / (v @ v), np.eye(2))


def test_any_array_layout_gives_the_same_design():
    # float64 arrays take a shorter validation path than lists or other layouts; same result
    A, B, Q, R, N = random_system(6, 2, seed=21, cross=True)
    for cross in (None, N):
        ref = lqr(A, B, Q, R, cross)
        alt = lqr(A.tolist(), np.asfortranarray(B), Q.T, R.tolist(), None if cross is None else cross.tolist())
        np.testing.assert_allclose(alt.S, ref.S, rtol=1e-12, atol=1e-12 * np.abs(ref.S).max())
        np.testing.assert_allclose(alt.K, ref.K, rtol=1e-12, atol=1e-12 * np.abs(ref.K).max())
        assert alt.method == ref.method


def test_weights_at_the_validation_tolerances():
    # the rules are: symmetric within 1e-10 (relative), Q ⪰ -1e-10·max|λ|, R ≻ 1e-12·λmax
    A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    Q = np.eye(2)
    Q[0, 1] = 1e-12  # nearly symmetric: its symmetric part is used
    np.testing.assert_allclose(lqr(A, B, Q, R1).S, lqr(A, B, 0.5 * (Q + Q.T), R1).S, rtol=1e-14)
    stable = -np.diag([1.0, 2.0])
    assert lqr(stable, np.eye(2), np.diag([1.0, -0.7e-10]), np.eye(2)).riccati_residual <= RESIDUAL_TOL
    with pytest.raises(ParameterError, match=r"`Q` must be positive semidefinite; its smallest eigenvalue is -2e-10"):
        lqr(stable, np.eye(2), np.diag([1.0, -2e-10]), np.eye(2))
    assert lqr(A, np.eye(2), Q2, np.diag([1.0, 1.5e-12])).riccati_residual <= RESIDUAL_TOL
    with pytest.raises(ParameterError, match=r"`R` must be positive definite; its smallest eigenvalue is 5e-13"):
        lqr(A, np.eye(2), Q2, np.diag([1.0, 0.5e-12]))


# ------------------------------------------------------------------------------------------------
# Bryson's rule
# ------------------------------------------------------------------------------------------------
def test_bryson_values():
    Q, R = bryson([0.5, np.inf, 2.0], [0.1, 4.0])
    np.testing.assert_array_equal(Q, np.diag([4.0, 0.0, 0.25]))
    np.testing.assert_allclose(R, np.diag([100.0, 1.0 / 16.0]), rtol=1e-15)
    Qs, Rs = bryson(2.0, 0.5)  # scalars give 1 x 1 weights
    assert Qs.shape == (1, 1) and Qs[0, 0] == 0.25 and Rs[0, 0] == 4.0


@pytest.mark.parametrize("max_state, max_control, match", [
    ([1.0, 0.0], [1.0], r"`max_state` entries must be positive \(inf = unweighted\); got 0 at index 1"),
    ([1.0, -2.0], [1.0], r"`max_state` entries must be positive .*got -2 at index 1"),
    ([np.nan], [1.0], r"`max_state` entries must be positive .*got nan at index 0"),
    ([1.0], [np.inf], r"`max_control` entries must be positive and finite; got inf at index 0"),
    ([1.0], [1.0, -1.0], r"`max_control` entries must be positive and finite; got -1 at index 1"),
    ([1e-200], [1.0], r"`max_state` entries must be large enough for 1/max_state² to be finite"),
    ([1.0], [1e200], r"`max_control` entries must be small enough"),
    ([], [1.0], r"`max_state` must be a non-empty 1-D array; got shape \(0,\)"),
    ([1.0], [[1.0]], r"`max_control` must be a non-empty 1-D array; got shape \(1, 1\)"),
    (["a"], [1.0], r"`max_state` must be a real 1-D array"),
], ids=["zero", "negative", "nan", "inf-control", "negative-control", "overflow", "underflow",
        "empty", "2d", "text"])
def test_bryson_validation(max_state, max_control, match):
    with pytest.raises(ParameterError, match=match):
        bryson(max_state, max_control)


# ------------------------------------------------------------------------------------------------
# documentation
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("func", [lqr, riccati_residual, bryson])
def test_every_argument_is_documented(func):
    doc = inspect.getdoc(func)
    assert doc and "Parameters\n----------" in doc and "Returns\n-------" in doc
    for name in inspect.signature(func).parameters:
        assert f"\n{name} : " in doc, f"{func.__name__}: argument `{name}` is not documented"


@pytest.mark.parametrize("bad", ["1", b"1", [True, False], np.array(["1.0"])])
def test_bryson_refuses_strings_and_booleans(bad):
    with pytest.raises(ParameterError, match="`max_state` must be a real 1-D array"):
        bryson(bad, [1.0])
