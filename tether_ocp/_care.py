"""The CARE kernel of :func:`tether_ocp.lqr.lqr`: a validated problem in, the refined stabilizing
solution ``(S, K, E, residual, Newton steps, method)`` out.

One entry point, :func:`solve_care`, one code path: the ordered real Schur form of the
(symplectically balanced) Hamiltonian matrix (LAPACK ``dgees`` + ``dtrsen``), Newton–Kleinman
refinement (cheap steps reusing that Schur form, then full steps), and scipy's QZ solution
(``scipy.linalg.solve_continuous_are``) as the fallback for ill-conditioned problems; the
algorithm and its tolerances are described in :func:`tether_ocp.lqr.lqr`. :func:`residual` is the
one implementation of the relative CARE residual (also behind :func:`tether_ocp.lqr.riccati_residual`).
Inputs are validated by :mod:`tether_ocp.lqr` (see :class:`Problem`); nothing here checks arguments.

Why hand-written (issue 14): against the simple alternative, scipy's ``solve_continuous_are`` followed by
the same validation, refinement, gain and eigenvalues (this module's own QZ fallback path), ``lqr`` is
2.1-5.9x faster at equal residual (``bench/lqr.py``, 15 scenarios, one BLAS thread, loaded 2-core machine;
medians 12 states 2.9 vs 7.7 ms, 66 states 45 vs 101 ms, 126 states 185 vs 519 ms; residuals <= 2.5e-13
both, scipy's CARE alone up to 3.7e-10). The
margin is the unordered Schur form with ``dtrsen`` (no Python callback) and the Newton step that reuses it.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from scipy.linalg import lapack as _lapack
from scipy.linalg import solve_continuous_are as _solve_continuous_are

from .errors import ControlDesignError

__all__: list[str] = []  # private kernel; entry point: solve_care (and the shared `residual`)

_EPS = float(np.finfo(float).eps)
_TINY = float(np.finfo(float).tiny)
# Newton–Kleinman refinement runs while the relative residual is above max(_RESIDUAL_TARGET, 10·n·ε)
# (the rounding floor of evaluating the residual of an n x n CARE): up to _MAX_NEWTON cheap steps
# (reusing the Hamiltonian's Schur form), stopping when one gains less than 10x; if that happens
# above _RESIDUAL_ACCEPT, full Newton steps follow while each gains 2x (at most _MAX_NEWTON_HARD).
_RESIDUAL_TARGET = 1e-13
_RESIDUAL_ACCEPT = 1e-12
# Above this final residual (or if the Schur route does not stabilize), scipy's QZ solution is tried too.
_FALLBACK_ABOVE = 1e-8
_MAX_NEWTON = 2  # cheap steps
_MAX_NEWTON_HARD = 6  # all steps, for ill-conditioned problems where full steps keep gaining 2x

_dgees = _lapack.dgees
_dtrsyl = _lapack.dtrsyl
_dgebal = _lapack.dgebal
_dgeev = _lapack.dgeev
_dgesv = _lapack.dgesv
_dtrsen = _lapack.dtrsen
_vdot = np.vdot
_max = np.maximum.reduce


class Problem(NamedTuple):
    """A validated problem: float arrays, Li = L⁻¹ for R = L Lᵀ, Bl = B L⁻ᵀ, Nl = N L⁻ᵀ and the pair the
    Hamiltonian uses, At = A - B R⁻¹ Nᵀ and Qt = Q - N R⁻¹ Nᵀ (At = A, Qt = Q without N)."""

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    N: np.ndarray | None
    Li: np.ndarray
    Bl: np.ndarray
    Nl: np.ndarray | None
    At: np.ndarray
    Qt: np.ndarray
    weakest: tuple[complex, float] | None  # least controllable mode with Re λ ≥ 0: (λ, PBH angle)


def solve_care(p: Problem) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, int, str]:
    """The stabilizing CARE solution of the validated problem `p`: ``(S, K, E, residual, steps, method)``.

    ``method`` is ``"schur"`` or ``"qz"`` (without the ``"+newton"`` suffix), ``steps`` the number
    of accepted Newton–Kleinman steps and ``residual`` the relative residual of
    :func:`tether_ocp.lqr.riccati_residual`. Raises ControlDesignError when neither route stabilizes.
    """
    # -- Hamiltonian Schur solve, refined -------------------------------------------------------
    best, failure = None, None
    try:
        sol = _hamiltonian_schur(p.At, p.Bl @ p.Bl.T, p.Qt)
    except ControlDesignError as exc:
        sol, failure = None, str(exc)
    if sol is not None:
        best = _refined_stabilizing(p, sol.S, sol.d, sol)  # (S, K, E, residual, steps) or None
        if best is None:
            failure = _not_stabilizing_message(p, sol)
        else:
            best += ("schur",)

    # -- fallback for ill-conditioned problems: scipy's QZ on the extended pencil, refined -------
    if best is None or best[3] > _FALLBACK_ABOVE:
        try:
            X = _solve_continuous_are(p.A, p.B, p.Q, p.R, s=p.N)
        except (np.linalg.LinAlgError, ValueError):
            X = None
        if X is not None and np.all(np.isfinite(X)):
            alt = _refined_stabilizing(p, 0.5 * (X + X.T), np.ones(p.A.shape[0]) if sol is None else sol.d, None)
            if alt is not None and (best is None or alt[3] < best[3]):
                best = alt + ("qz",)
    if best is None:
        raise ControlDesignError(failure)
    return best


def _refined_stabilizing(p: Problem, S: np.ndarray, d: np.ndarray, sol: _SchurSolution | None):
    """Refine S by Newton–Kleinman steps (see :func:`tether_ocp.lqr.lqr`); return (S, K, E, residual, steps) for the
    refined or else the initial S, whichever is stabilizing first, or None if neither is."""
    A_, B_ = p.A, p.B
    n = A_.shape[0]
    dd = sol.dd if sol is not None else np.multiply.outer(d, d)
    w = 1.0 / dd
    weights = _norm_weights(w)
    q_sq = ((p.Q * p.Q).reshape(1, n * n) @ weights).tolist()[0]
    q_norms = (math.sqrt(q_sq[0]), math.sqrt(q_sq[1]))
    K, res, (rel, rel_b) = _gain_residual(p, S, weights, q_norms)
    initial = (S, K, rel)
    steps, n_cheap, cheap_ok = 0, 0, sol is not None
    target = max(_RESIDUAL_TARGET, 10.0 * n * _EPS)  # evaluating Res(S) alone costs ~n·ε
    err = max(rel, rel_b)
    if not err <= target:
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging trial step is simply rejected
            for _ in range(_MAX_NEWTON_HARD):
                if err <= target:
                    break
                # cheap steps reuse the Hamiltonian's Schur form (U11, T11); full steps compute the
                # Schur form of A - BK afresh, once the cheap ones are used up, fail or stall above 1e-12
                cheap = cheap_ok and n_cheap < _MAX_NEWTON
                S_new = (_newton_step_reusing_schur(sol, S, res, w) if cheap
                         else _newton_kleinman_step(A_ - B_ @ K, S, res, d, dd, w))
                n_cheap += cheap
                if S_new is None:
                    if not cheap:
                        break
                    cheap_ok = False
                    continue
                K_new, res_new, (rel_new, rel_b_new) = _gain_residual(p, S_new, weights, q_norms)
                err_new = max(rel_new, rel_b_new)
                if not math.isfinite(err_new):
                    err_new = math.inf
                err_old = err
                if err_new < err:
                    S, K, res, rel, rel_b, err = S_new, K_new, res_new, rel_new, rel_b_new, err_new
                    steps += 1
                if cheap and not err_new < 0.1 * err_old:  # stalled: rounding floor, or U11 ill-conditioned
                    if err_new <= _RESIDUAL_ACCEPT:
                        break
                    cheap_ok = False
                elif not cheap and not err_new < 0.5 * err_old:  # full Newton stalled: rounding floor
                    break
    # the closed loop must be stable; a refinement from a poor start can leave the stabilizing branch
    E = _closed_loop_eigenvalues(A_, B_, K)
    if E is not None:
        return S, K, E, rel, steps
    if steps:
        E = _closed_loop_eigenvalues(A_, B_, initial[1])
        if E is not None:
            return initial[0], initial[1], E, initial[2], 0
    return None


def _closed_loop_eigenvalues(A: np.ndarray, B: np.ndarray, K: np.ndarray) -> np.ndarray | None:
    """Eigenvalues of A - BK (complex, LAPACK dgeev), or None unless all are finite with negative
    real part."""
    if not math.isfinite(_vdot(K, K)) and not np.isfinite(K).all():  # a finite sum may overflow
        return None
    wr, wi, _, _, info = _dgeev(A - B @ K, compute_vl=0, compute_vr=0, overwrite_a=1)
    if info != 0 or not _max(wr) < 0.0:
        return None
    return wr + 1j * wi


def _not_stabilizing_message(p: Problem, sol: _SchurSolution) -> str:
    """The ControlDesignError message when the refined Schur solution does not stabilize A - BK."""
    S = sol.S
    K, _, (rel,) = _gain_residual(p, S, np.ones((S.size, 1)))
    with np.errstate(all="ignore"):
        e_max = float(np.linalg.eigvals(p.A - p.B @ K).real.max()) if np.all(np.isfinite(K)) else math.inf
        cond = float(np.linalg.cond(sol.U11))
    weak = ""
    if p.weakest is not None:
        weak = (f" The least controllable mode with Re λ ≥ 0, λ = {_fmt(p.weakest[0])}, has its left "
                f"eigenvector within {p.weakest[1]:.2g} rad of being orthogonal to range(`B`).")
    return (f"the CARE is numerically ill-posed: neither the Hamiltonian Schur solution nor scipy's QZ "
            f"solution, refined, stabilizes A - BK (Schur: max Re E = {e_max:+.3g}, relative residual "
            f"{rel:.2g}, ‖S‖ ≈ {float(np.abs(S).max()):.2g}; the stable subspace basis U11 of the balanced "
            f"Hamiltonian has condition number {cond:.2g}, against 1/ε = 4.5e15).{weak} Hint: actuate the "
            "weak modes better, rescale states and inputs (e.g. with bryson), or reduce the model.")


# ------------------------------------------------------------------------------------------------
# numerics
# ------------------------------------------------------------------------------------------------
class _SchurSolution(NamedTuple):
    """Output of :func:`_hamiltonian_schur`. In the balanced state x̃ = diag(d) x the
    closed loop is Ã - G̃S̃ = U₁₁ T₁₁ U₁₁⁻¹, which the cheap Newton step reuses (with U₁₁⁻ᵀ)."""

    S: np.ndarray
    d: np.ndarray
    dd: np.ndarray  # dᵢdⱼ
    T11: np.ndarray
    U11: np.ndarray
    U11_inv_t: np.ndarray


def _hamiltonian_schur(A: np.ndarray, G: np.ndarray, Q: np.ndarray) -> _SchurSolution:
    """Stabilizing solution of AᵀS + SA - SGS + Q = 0 from the ordered Schur form of H.

    The problem is solved in the balanced state x̃ = diag(d) x (``d`` powers of two), where it reads
    (diag(d) A diag(d)⁻¹, diag(d) G diag(d), diag(d)⁻¹ Q diag(d)⁻¹); then S = diag(d) S̃ diag(d).
    The Schur form comes unordered from LAPACK dgees; dtrsen then moves the eigenvalues with
    Re < 0 to the front (what dgees does with a selection callback, without calling Python 4n times).
    """
    n = A.shape[0]
    H = np.empty((2 * n, 2 * n))
    H[:n, :n] = A
    np.negative(G, out=H[:n, n:])
    np.negative(Q, out=H[n:, :n])
    np.negative(A.T, out=H[n:, n:])
    d = _symplectic_balance(H, n)
    T, _, wr, wi, Z, _, info = _dgees(_select_none, H, compute_v=1, sort_t=0, lwork=_gees_lwork(2 * n),
                                      overwrite_a=1)
    select = wr < 0.0
    n_stable = int(np.count_nonzero(select))
    if info != 0 or n_stable != n:
        near = int(np.argmin(np.abs(wr)))
        raise ControlDesignError(
            f"the Hamiltonian matrix has {n_stable} eigenvalues with negative real "
            f"part instead of {n} (closest to the imaginary axis: {_fmt(complex(wr[near], wi[near]))}); the "
            "problem is numerically on the boundary of stabilizability or detectability.")
    T, Z, _, _, _, _, _, info = _dtrsen(select, T, Z, job="N", overwrite_t=1, overwrite_q=1)
    if info != 0:
        raise ControlDesignError(
            "the stable eigenvalues of the Hamiltonian matrix could not be reordered (LAPACK dtrsen "
            f"info={info}: eigenvalues too close to swap); the problem is numerically on the boundary "
            "of stabilizability or detectability.")
    U11 = Z[:n, :n]
    rhs = np.empty((n, 2 * n))
    rhs[:, :n] = Z[n:, :n].T  # U21ᵀ
    rhs[:, n:] = _eye(n)
    _, _, X, info = _dgesv(U11.T, rhs, overwrite_b=1)  # [U11⁻ᵀ U21ᵀ, U11⁻ᵀ] = [S̃ᵀ, U11⁻ᵀ]
    if info != 0:
        raise ControlDesignError("the stable invariant subspace of the Hamiltonian is not a graph "
                                 "(U11 is singular); the problem is numerically ill-posed.")
    St = X[:, :n]
    S = St + St.T
    dd = np.multiply.outer(d, d)
    S *= dd
    S *= 0.5
    return _SchurSolution(S, d, dd, T[:n, :n], U11, X[:, n:])


def _symplectic_balance(H: np.ndarray, n: int, max_rounds: int = 8) -> np.ndarray:
    """Balance the Hamiltonian in place by diag(d, 1/d) H diag(1/d, d), d a power of two per state.

    One LAPACK dgebal pass on |H| + |J| (diagonal removed) gives a general scaling diag(t₁, t₂);
    the closest symplectic one is d = 2^round(log₂(t₂/t₁)/2) (Benner 1997, as in
    scipy.linalg.solve_continuous_are). That recovers about half of a bad state scaling per pass,
    so the pass is repeated until d = 1 (≤ max_rounds, 1 pass for a well-scaled problem). The
    rounds scale |H| (exactly, by powers of two); H itself is scaled once at the end.
    """
    Mh = np.abs(H)
    Mh.flat[:: 2 * n + 1] = 0.0  # the diagonal, which a diagonal similarity leaves unchanged
    J = _abs_j(n)
    total = None
    for _ in range(max_rounds):
        t = _dgebal(Mh + J, scale=1, permute=0, overwrite_a=1)[3]  # powers of two
        s = np.rint(0.5 * np.log2(t[n:] / t[:n]))
        if not np.count_nonzero(s):
            break
        e = np.concatenate((s, -s))
        f = np.exp2(e)
        Mh *= f[:, None]
        Mh /= f
        total = e if total is None else total + e
    if total is None:
        return np.ones(n)
    f = np.exp2(total)
    H *= f[:, None]
    H /= f
    return f[:n]


@lru_cache(maxsize=64)
def _abs_j(n: int) -> np.ndarray:
    """|J| for J = [[0, I], [-I, 0]] (read-only)."""
    J = np.zeros((2 * n, 2 * n))
    J[:n, n:] = J[n:, :n] = np.eye(n)
    J.flags.writeable = False
    return J


@lru_cache(maxsize=64)
def _eye(n: int) -> np.ndarray:
    """The n x n identity (read-only, cached)."""
    E = np.eye(n)
    E.flags.writeable = False
    return E


@lru_cache(maxsize=64)
def _gees_lwork(n: int) -> int:
    """Optimal LAPACK dgees workspace for an n x n matrix (the wrapper's default 3n is slow)."""
    work = _dgees(_select_none, np.zeros((max(n, 1), max(n, 1))), compute_v=1, sort_t=0, lwork=-1)[5]
    return max(int(work[0]), 3 * n, 1)


def _select_none(re: float, im: float) -> bool:
    return False


def _norm_weights(w: np.ndarray) -> np.ndarray:
    """(n², 2): columns 1 and w², so that (X∘X).ravel() @ weights = (‖X‖_F², ‖X∘w‖_F²)."""
    weights = np.empty((2, w.size))
    weights[0] = 1.0
    np.multiply(w.ravel(), w.ravel(), out=weights[1])
    return weights.T


def residual(A: np.ndarray, Q: np.ndarray, S: np.ndarray, X: np.ndarray, Y: np.ndarray, weights: np.ndarray,
             q_norms: tuple[float, ...] | None = None, symmetrize: bool = False) -> tuple[np.ndarray, list[float]]:
    """The CARE residual ``Res = AᵀS + SA - X Y + Q`` (``X Y = (SB + N) K``) and its relative sizes.

    One relative size per column ``w`` of ``weights`` (n², c), ``‖Res∘w‖_F / max(‖Q∘w‖_F +
    2‖(AᵀS)∘w‖_F + ‖(XY)∘w‖_F, tiny)``: a column of ones gives the residual of
    :func:`tether_ocp.lqr.riccati_residual`, one of ``1/(dᵢdⱼ)²`` the same size in the balanced
    coordinates ``x̃ = diag(d) x`` (every term transforms by the congruence ``X → D⁻¹XD⁻¹``).
    ``q_norms`` are the weighted ``‖Q‖_F`` when the caller has them. The squared norms come from
    one product of the squared terms with ``weights``. With `symmetrize`, ``Res`` is replaced by its
    symmetric part (for a general ``X Y``; ``M Mᵀ`` is exactly symmetric already).
    """
    n = S.shape[0]
    terms = np.empty((3, n, n))  # Res, AᵀS, XY
    res, AtS, quad = terms[0], terms[1], terms[2]
    np.matmul(A.T, S, out=AtS)
    np.matmul(X, Y, out=quad)
    np.add(AtS, AtS.T, out=res)
    res -= quad
    res += Q
    if symmetrize:
        res += res.T
        res *= 0.5
    sq = terms * terms
    r, a, m = (sq.reshape(3, n * n) @ weights).tolist()
    if q_norms is None:
        q_norms = [math.sqrt(v) for v in ((Q * Q).reshape(1, n * n) @ weights).tolist()[0]]
    rels = [math.sqrt(r[j]) / max(q_norms[j] + 2.0 * math.sqrt(a[j]) + math.sqrt(m[j]), _TINY)
            for j in range(len(r))]
    return res, rels


def _gain_residual(p: Problem, S: np.ndarray, weights: np.ndarray, q_norms: tuple[float, ...] | None = None
                   ) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """K = R⁻¹(BᵀS + Nᵀ), the residual matrix and its relative sizes (as :func:`residual`): with
    M = (SB + N)L⁻ᵀ, K = L⁻ᵀMᵀ and (SB + N)K = MMᵀ (exactly symmetric, as is Res then)."""
    M = S @ p.Bl
    if p.Nl is not None:
        M += p.Nl
    res, rels = residual(p.A, p.Q, S, M, M.T, weights, q_norms)
    return p.Li.T @ M.T, res, rels


def _newton_step_reusing_schur(sol: _SchurSolution, S: np.ndarray, res: np.ndarray,
                               w: np.ndarray) -> np.ndarray | None:
    """S + Δ with (Ã - G̃S̃₀)ᵀΔ̃ + Δ̃(Ã - G̃S̃₀) = -Res̃ in the balanced coordinates, using the
    Hamiltonian's Schur data: with V = U₁₁, Y = VᵀΔ̃V solves T₁₁ᵀY + YT₁₁ = -VᵀRes̃V (O(n³) with a
    small constant: one dtrsyl and products with V⁻ᵀ, no new Schur form). Exact Newton for the
    first step from S̃₀, a quasi-Newton step (Jacobian at S̃₀) after it; None when the solve fails.
    ``w = 1/(dᵢdⱼ)``."""
    V = sol.U11
    C = V.T @ (res * w) @ V
    Y, scale, info = _dtrsyl(sol.T11, sol.T11, C, trana="T", tranb="N", isgn=1)  # Y = -(VᵀΔ̃V)·scale
    if info < 0 or not scale > 0.0:
        return None
    Vit = sol.U11_inv_t
    D = Vit @ Y @ Vit.T  # -V⁻ᵀ (VᵀΔ̃V) V⁻¹ · scale = -Δ̃·scale
    D += D.T
    D *= -0.5 / scale
    D /= w
    D += S
    return D


def _newton_kleinman_step(Ac: np.ndarray, S: np.ndarray, res: np.ndarray, d: np.ndarray,
                          dd: np.ndarray, w: np.ndarray) -> np.ndarray | None:
    """S + Δ with Acᵀ Δ + Δ Ac = -res, solved (Bartels–Stewart) in the balanced coordinates
    x̃ = diag(d) x (``dd = dᵢdⱼ``, ``w = 1/dd``); None when the solve fails."""
    n = Ac.shape[0]
    Acb = Ac * (d[:, None] / d[None, :])
    T, _, _, _, U, _, info = _dgees(_select_none, Acb, compute_v=1, sort_t=0, lwork=_gees_lwork(n),
                                    overwrite_a=1)
    if info != 0:
        return None
    C = U.T @ (res * w) @ U
    Y, scale, info = _dtrsyl(T, T, -C, trana="T", tranb="N", isgn=1)
    if info < 0 or not scale > 0.0:
        return None
    D = U @ (Y / scale) @ U.T
    return S + 0.5 * (D + D.T) * dd



def _fmt(lam: complex) -> str:
    return f"{lam.real:.6g}{lam.imag:+.6g}j"
