"""Infinite-horizon continuous-time LQR: ``A, B, Q, R`` (and a cross weight ``N``) in; the gain
``K``, the stabilizing Riccati solution ``S`` and the closed-loop eigenvalues ``E`` out.

The problem is python-control's: minimize ``J = ∫ (xᵀQx + uᵀRu + 2xᵀNu) dt`` subject to
``ẋ = Ax + Bu``; the optimal law is ``u = -K x`` with ``K = R⁻¹(BᵀS + Nᵀ)``, where ``S`` is the
stabilizing solution of the continuous algebraic Riccati equation (CARE)

    AᵀS + SA - (SB + N) R⁻¹ (BᵀS + Nᵀ) + Q = 0,

and ``E`` are the eigenvalues of ``A - BK``. :func:`lqr` validates every argument first (shapes,
finiteness, definiteness, stabilizability, detectability; a failed rule raises with the argument,
the rule, the value and, for a mode, its eigenvalue), then solves the CARE by the ordered real Schur
form of the (symplectically balanced) Hamiltonian matrix and refines the result by Newton–Kleinman
steps (usually one) while the relative residual is above ``max(1e-13, 10·n·ε)``.
:func:`bryson` turns physical bounds into diagonal weights; :func:`riccati_residual` measures
any candidate ``S``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Iterator, Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import lapack as _lapack
from scipy.linalg import solve_continuous_are as _solve_continuous_are

from ._checks import as_matrix, check_square, check_symmetric_pd, check_symmetric_psd
from .errors import ControlDesignError, ParameterError, ShapeError

__all__ = ["LQRResult", "lqr", "riccati_residual", "bryson"]

_EPS = float(np.finfo(float).eps)
_TINY = float(np.finfo(float).tiny)
# A mode is tested by PBH when Re λ ≥ -_RE_TOL·‖A‖₁ (≈ 4500 ε: the imaginary axis within rounding).
_RE_TOL = 1e-12
# A mode counts as uncontrollable (unobservable) when its left (right) eigenspace is within this
# angle (in radians, ≈ √ε) of the orthogonal complement of range(B) (of the null space of Q).
_PBH_TOL = 1e-8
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
_dlange = _lapack.dlange
_dgesdd = _lapack.dgesdd
_dgesv = _lapack.dgesv
_dpotrf = _lapack.dpotrf
_dtrtrs = _lapack.dtrtrs


@dataclass(frozen=True)
class LQRResult:
    """An infinite-horizon LQR design; unpacks as ``K, S, E = lqr(A, B, Q, R)``.

    Attributes
    ----------
    K : ndarray, shape (m, n)
        State-feedback gain of the law ``u = -K x``.
    S : ndarray, shape (n, n)
        Stabilizing solution of the CARE (symmetric positive semidefinite); the optimal cost from
        ``x0`` is ``x0ᵀ S x0``.
    E : ndarray, shape (n,), complex
        Eigenvalues of ``A - B K`` (all with negative real part), as computed by LAPACK ``dgeev``.
    riccati_residual : float
        Relative CARE residual of ``S`` as defined in :func:`riccati_residual`.
    method : {"schur", "schur+newton", "qz", "qz+newton"}
        ``"schur"``: ordered Schur form of the balanced Hamiltonian; ``"qz"``: the fallback for
        ill-conditioned problems, ``scipy.linalg.solve_continuous_are`` (ordered QZ of the extended
        pencil); ``"+newton"``: followed by ``newton_steps`` Newton–Kleinman refinement steps.
    newton_steps : int
        Number of accepted Newton–Kleinman steps (usually 0 or 1; at most 6).
    """

    K: NDArray[np.float64]
    S: NDArray[np.float64]
    E: NDArray[np.complex128]
    riccati_residual: float
    method: Literal["schur", "schur+newton", "qz", "qz+newton"]
    newton_steps: int

    def __iter__(self) -> Iterator[np.ndarray]:
        """Yield ``K``, ``S``, ``E`` (python-control's return order)."""
        yield self.K
        yield self.S
        yield self.E


# ------------------------------------------------------------------------------------------------
# public functions
# ------------------------------------------------------------------------------------------------
def lqr(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, N: ArrayLike | None = None) -> LQRResult:
    """Infinite-horizon continuous-time linear-quadratic regulator.

    Minimizes ``∫₀^∞ (xᵀQx + uᵀRu + 2xᵀNu) dt`` subject to ``ẋ = Ax + Bu``; the optimal law is
    ``u = -K x``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n, m)
        Input matrix (``m ≥ 1``).
    Q : array_like, shape (n, n)
        State weight, symmetric positive semidefinite.
    R : array_like, shape (m, m)
        Input weight, symmetric positive definite.
    N : array_like, shape (n, m), optional
        Cross weight; then the joint weight ``[[Q, N], [Nᵀ, R]]`` must be positive semidefinite.

    Returns
    -------
    LQRResult
        ``K`` (m, n), ``S`` (n, n), ``E`` (n,) plus ``riccati_residual``, ``method`` and
        ``newton_steps``; ``K, S, E = lqr(...)`` unpacks it.

    Raises
    ------
    ShapeError
        An argument has the wrong shape (the message names it and both shapes).
    ParameterError
        An argument is not finite, ``Q`` (or the joint weight) is not symmetric positive
        semidefinite, or ``R`` is not symmetric positive definite.
    ControlDesignError
        ``(A, B)`` is not stabilizable, ``(Q^{1/2}, A)`` is not detectable (with ``N``: the pair
        ``((Q - N R⁻¹ Nᵀ)^{1/2}, A - B R⁻¹ Nᵀ)``), with the message naming the offending mode (its
        eigenvalue and the index of the state that dominates its eigenvector); or the problem is
        numerically ill-posed: no stabilizing solution is found in double precision (the message
        gives the residual, the conditioning and the least controllable unstable mode).

    Notes
    -----
    The PBH tests run on the ``k`` modes with ``Re λ ≥ -1e-12·‖A‖₁`` only, in the ordered Schur
    basis of ``A`` (cost: one ``n x n`` Schur form plus ``O(n k²)``):

    * a mode is *uncontrollable* when its left eigenspace is within ``1e-8`` rad of ``range(B)ᗮ``
      (an orthonormal basis of ``range(B)`` is used, so input units do not matter);
    * a mode is *unobservable* when its right eigenspace is within ``1e-8`` rad of the null space
      of ``Q`` (eigenvalues of ``Q`` below ``n·ε·‖Q‖₂`` count as zero), so that
      ``Q = diag(1e-10, 1e2)`` (metres beside radians) still counts every state as weighted.

    Numerically repeated eigenvalues (within ``1e-6·‖A‖₁``) are tested on their whole eigenspace,
    so ``A = I`` with one input is reported as not stabilizable.

    The CARE is solved through the ``n``-dimensional stable invariant subspace ``[U₁₁; U₂₁]`` of
    the Hamiltonian ``[[A, -BR⁻¹Bᵀ], [-Q, -Aᵀ]]`` (with ``N``: ``A - BR⁻¹Nᵀ`` and ``Q - NR⁻¹Nᵀ``),
    after a diagonal symplectic balancing by powers of two (Benner's, as in
    ``scipy.linalg.solve_continuous_are``, repeated until it settles): ``S = U₂₁ U₁₁⁻¹``. While
    the relative residual (in the original and in the balanced coordinates) exceeds
    ``max(1e-13, 10·n·ε)``, Newton–Kleinman steps ``S ← S + Δ`` with
    ``(A - BK)ᵀΔ + Δ(A - BK) = -Res(S)`` refine it. The first (at most two) steps reuse the
    Hamiltonian's Schur form (``A - BK = U₁₁ T₁₁ U₁₁⁻¹`` in the balanced coordinates), about a
    quarter of the cost of a fresh Schur form; one step suffices on well-conditioned problems. A
    step that gains less than a factor 10 ends the refinement (the rounding floor) unless the
    residual is still above ``1e-12``: then (an ill-conditioned ``U₁₁``) full steps with a fresh
    Schur form of ``A - BK`` follow while each gains a factor 2, at most six steps in all. A step
    that does not lower the residual is discarded.

    The result must stabilize ``A - BK``; a refinement that leaves the stabilizing branch is undone.
    If the Schur route fails to stabilize or ends above ``1e-8`` (a nearly uncontrollable plant,
    ``‖S‖`` near ``1/ε``), ``scipy.linalg.solve_continuous_are`` (ordered QZ of the extended pencil,
    more robust there) is tried as well, refined by full Newton steps, and the better stabilizing
    result is returned (``method = "qz..."``). If neither stabilizes, ``ControlDesignError`` says so
    and names the least controllable unstable mode. ``riccati_residual`` reports the outcome.

    Examples
    --------
    >>> K, S, E = lqr([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), [[1.0]])
    >>> np.round(K, 6)
    array([[1.      , 1.732051]])
    """
    p = _prepare(A, B, Q, R, N)  # all validation, including the PBH tests

    # -- Hamiltonian Schur solve, refined -------------------------------------------------------
    best, failure = None, None
    try:
        sol = _care_hamiltonian_schur(p.At, p.Bl @ p.Bl.T, p.Qt)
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
    S, K, E, rel, steps, method = best
    return LQRResult(K=K, S=S, E=E, riccati_residual=float(rel),
                     method=f"{method}+newton" if steps else method, newton_steps=steps)


def _refined_stabilizing(p: _Prepared, S: np.ndarray, d: np.ndarray, sol: _SchurSolution | None):
    """Refine S by Newton–Kleinman steps (see :func:`lqr`); return (S, K, E, residual, steps) for the
    refined or else the initial S, whichever is stabilizing first, or None if neither is."""
    A_, B_, Q_, N_, Li, Bl, Nl = p.A, p.B, p.Q, p.N, p.Li, p.Bl, p.Nl
    w = 1.0 / (d[:, None] * d[None, :])
    K = _gain(Li, Bl, S, Nl)
    res, rel, rel_b = _residual(A_, B_, Q_, S, N_, K, w)
    initial = (S, K, rel)
    steps, n_cheap, cheap_ok = 0, 0, sol is not None
    target = max(_RESIDUAL_TARGET, 10.0 * A_.shape[0] * _EPS)  # evaluating Res(S) alone costs ~n·ε
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging trial step is simply rejected
        for _ in range(_MAX_NEWTON_HARD):
            err = max(rel, rel_b)
            if err <= target:
                break
            # cheap steps reuse the Hamiltonian's Schur form (U11, T11); full steps compute the
            # Schur form of A - BK afresh, once the cheap ones are used up, fail or stall above 1e-12
            cheap = cheap_ok and n_cheap < _MAX_NEWTON
            S_new = (_newton_step_reusing_schur(sol, S, res) if cheap
                     else _newton_kleinman_step(A_ - B_ @ K, S, res, d))
            n_cheap += cheap
            if S_new is None:
                if not cheap:
                    break
                cheap_ok = False
                continue
            K_new = _gain(Li, Bl, S_new, Nl)
            res_new, rel_new, rel_b_new = _residual(A_, B_, Q_, S_new, N_, K_new, w)
            err_new = max(rel_new, rel_b_new)
            if not math.isfinite(err_new):
                err_new = math.inf
            if err_new < err:
                S, K, res, rel, rel_b = S_new, K_new, res_new, rel_new, rel_b_new
                steps += 1
            if cheap and not err_new < 0.1 * err:  # stalled: rounding floor, or U11 ill-conditioned
                if err_new <= _RESIDUAL_ACCEPT:
                    break
                cheap_ok = False
            elif not cheap and not err_new < 0.5 * err:  # full Newton stalled: rounding floor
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
    """Eigenvalues of A - BK (complex), or None unless all are finite with negative real part."""
    if not np.all(np.isfinite(K)):
        return None
    E = np.linalg.eigvals(A - B @ K).astype(complex, copy=False)
    return E if float(E.real.max()) < 0.0 else None


def _not_stabilizing_message(p: _Prepared, sol: _SchurSolution) -> str:
    S = sol.S
    K = _gain(p.Li, p.Bl, S, p.Nl)
    rel = _residual(p.A, p.B, p.Q, S, p.N, K)[1]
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


def riccati_residual(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, S: ArrayLike,
                     N: ArrayLike | None = None) -> float:
    """Relative residual of a candidate solution ``S`` of the CARE.

    With ``K = R⁻¹(BᵀS + Nᵀ)`` and ``Res = AᵀS + SA - (SB + N) K + Q`` (``N = 0`` when omitted),

        ρ = ‖Res‖_F / max(‖Q‖_F + ‖AᵀS‖_F + ‖SA‖_F + ‖(SB + N) K‖_F, tiny),

    i.e. the residual relative to the sum of the sizes of the four terms that cancel in it
    (``tiny`` is the smallest normal double, so ``ρ = 0`` for the trivial ``Q = 0, S = 0``).
    A backward-stable solver reaches ``ρ`` of order ``n·ε`` on well-conditioned problems.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    Q : array_like, shape (n, n)
    R : array_like, shape (m, m)
        Must be nonsingular (it is not checked for definiteness here).
    S : array_like, shape (n, n)
        Candidate solution (its symmetric part is used).
    N : array_like, shape (n, m), optional

    Returns
    -------
    float
        The relative residual ``ρ``.
    """
    A_ = check_square("A", _real_matrix("A", A))
    n = A_.shape[0]
    B_ = _real_matrix("B", B, (n, None))
    m = B_.shape[1]
    Q_ = _real_matrix("Q", Q, (n, n))
    R_ = _real_matrix("R", R, (m, m))
    S_ = _real_matrix("S", S, (n, n))
    N_ = None if N is None else _real_matrix("N", N, (n, m))
    S_ = 0.5 * (S_ + S_.T)
    SBN = S_ @ B_ if N_ is None else S_ @ B_ + N_
    try:
        K = np.linalg.solve(R_, SBN.T)
    except np.linalg.LinAlgError as exc:
        raise ParameterError("`R` must be nonsingular; got a singular matrix.") from exc
    return _residual(A_, B_, Q_, S_, N_, K)[1]


def bryson(max_state: ArrayLike, max_control: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Bryson's rule: diagonal LQR weights from the largest acceptable state and input values.

    ``Q = diag(1 / max_state²)`` and ``R = diag(1 / max_control²)``, so that each term of the cost
    is 1 when its variable reaches its bound. Give each bound in the unit of its variable (SI units
    and radians inside tether_ocp: metres, m/s, rad, rad/s, N, N·m).

    Parameters
    ----------
    max_state : array_like, shape (n,)
        Positive bound per state; ``inf`` means "do not weight" (a zero diagonal entry of ``Q``).
    max_control : array_like, shape (m,)
        Positive finite bound per input (``R`` must be positive definite, so no ``inf``).

    Returns
    -------
    Q : ndarray, shape (n, n)
    R : ndarray, shape (m, m)

    Raises
    ------
    ParameterError
        A bound is not positive, is NaN, is ``inf`` in ``max_control``, or is so small (large)
        that its weight overflows (underflows, for ``max_control``); either array is empty or
        not 1-D.

    Examples
    --------
    >>> Q, R = bryson([0.1, np.inf], [2.0])
    >>> np.diag(Q), np.diag(R)
    (array([100.,   0.]), array([0.25]))
    """
    xs = _bounds_vector("max_state", max_state, allow_inf=True)
    us = _bounds_vector("max_control", max_control, allow_inf=False)
    with np.errstate(over="ignore", divide="ignore"):
        q = 1.0 / xs**2
        r = 1.0 / us**2
    for name, w, x in (("max_state", q, xs), ("max_control", r, us)):
        bad = np.flatnonzero(~np.isfinite(w))
        if bad.size:
            i = int(bad[0])
            raise ParameterError(f"`{name}` entries must be large enough for 1/{name}² to be finite; "
                                 f"got {x[i]:.6g} at index {i}.")
    bad = np.flatnonzero(r == 0.0)
    if bad.size:
        i = int(bad[0])
        raise ParameterError(f"`max_control` entries must be small enough for 1/max_control² to be "
                             f"positive (`R` must be positive definite); got {us[i]:.6g} at index {i}.")
    return np.diag(q), np.diag(r)


# ------------------------------------------------------------------------------------------------
# validation
# ------------------------------------------------------------------------------------------------
def _validate(A, B, Q, R, N):
    """Shapes, finiteness and definiteness; return float arrays (symmetric parts of Q and R)."""
    A_ = _real_matrix("A", A)
    check_square("A", A_)
    n = A_.shape[0]
    if n == 0:
        raise ShapeError("`A` must have at least one state; got shape (0, 0).")
    B_ = _real_matrix("B", B, (n, None))
    m = B_.shape[1]
    if m == 0:
        raise ShapeError(f"`B` must have at least one column (input); got shape {B_.shape}.")
    Q_ = _real_matrix("Q", Q, (n, n))
    R_ = _real_matrix("R", R, (m, m))
    N_ = None if N is None else _real_matrix("N", N, (n, m))
    Q_ = check_symmetric_psd("Q", Q_)
    R_ = check_symmetric_pd("R", R_)
    if N_ is not None:
        J = np.empty((n + m, n + m))
        J[:n, :n] = Q_
        J[:n, n:] = N_
        J[n:, :n] = N_.T
        J[n:, n:] = R_
        try:
            check_symmetric_psd("[[Q, N], [N^T, R]]", J)
        except ParameterError as exc:
            raise ParameterError(f"{exc} The cross weight `N` is too large for `Q` and `R`: "
                                 "the cost xᵀQx + uᵀRu + 2xᵀNu must be nonnegative.") from None
    return A_, B_, Q_, R_, N_


class _Prepared(NamedTuple):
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


def _prepare(A, B, Q, R, N) -> _Prepared:
    """Every validation rule of :func:`lqr`, in order, then the PBH tests; raises on the first failure."""
    A_, B_, Q_, R_, N_ = _validate(A, B, Q, R, N)
    L = _cholesky(R_)
    # L⁻¹ once, then only matrix products: OpenBLAS threads its own dtrtrs/dgetrs even for 3 x 3
    # systems (trans='T'), which on a loaded machine can cost milliseconds per call
    Li = _dtrtrs(L, np.eye(L.shape[0]), lower=1)[0]
    Bl = B_ @ Li.T  # B L⁻ᵀ
    if N_ is None:
        Nl, At, Qt = None, A_, Q_
    else:
        Nl = N_ @ Li.T  # N L⁻ᵀ
        At = A_ - Bl @ Nl.T  # A - B R⁻¹ Nᵀ
        Qt = Q_ - Nl @ Nl.T  # Q - N R⁻¹ Nᵀ ⪰ 0 by the joint check
        Qt = 0.5 * (Qt + Qt.T)
    weakest = _check_pbh(At, B_, Qt, cross=N_ is not None)
    return _Prepared(A_, B_, Q_, R_, N_, Li, Bl, Nl, At, Qt, weakest)


def _real_matrix(name: str, a: ArrayLike, shape: tuple[int | None, int | None] | None = None) -> np.ndarray:
    """:func:`as_matrix`, but a complex array is an error (numpy would only warn and drop Im)."""
    if np.iscomplexobj(a):
        raise ParameterError(f"`{name}` must be a real 2-D array; got a complex array.")
    return as_matrix(name, a, shape)


def _cholesky(R: np.ndarray) -> np.ndarray:
    """Lower Cholesky factor of a (validated) positive definite R."""
    L, info = _dpotrf(R, lower=1, clean=1)
    if info != 0:
        raise ParameterError(f"`R` must be positive definite; its Cholesky factorization failed at "
                             f"column {info - 1}.")
    return L


def _bounds_vector(name: str, a: ArrayLike, allow_inf: bool) -> np.ndarray:
    """A non-empty 1-D float array of positive bounds (``inf`` allowed when ``allow_inf``)."""
    if np.iscomplexobj(a):
        raise ParameterError(f"`{name}` must be a real 1-D array; got a complex array.")
    try:
        v = np.array(a, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"`{name}` must be a real 1-D array; got {type(a).__name__}.") from exc
    if v.ndim == 0:
        v = v.reshape(1)
    if v.ndim != 1 or v.size == 0:
        raise ShapeError(f"`{name}` must be a non-empty 1-D array; got shape {v.shape}.")
    bad = np.flatnonzero(np.isnan(v) | ~(v > 0.0) | (np.isinf(v) & (not allow_inf)))
    if bad.size:
        i = int(bad[0])
        rule = "positive (inf = unweighted)" if allow_inf else "positive and finite"
        raise ParameterError(f"`{name}` entries must be {rule}; got {v[i]:.6g} at index {i}.")
    return v


@lru_cache(maxsize=64)
def _gees_lwork(n: int) -> int:
    """Optimal LAPACK dgees workspace for an n x n matrix (the wrapper's default 3n is slow)."""
    work = _dgees(_select_none, np.zeros((max(n, 1), max(n, 1))), compute_v=1, sort_t=0, lwork=-1)[5]
    return max(int(work[0]), 3 * n, 1)


def _select_none(re: float, im: float) -> bool:
    return False


def _check_pbh(A: np.ndarray, B: np.ndarray, Q: np.ndarray, cross: bool) -> tuple[complex, float] | None:
    """Raise ControlDesignError unless (A, B) is stabilizable and (Q^{1/2}, A) detectable; return
    the least controllable tested mode (λ, angle of its left eigenvector to range(B)ᗮ), or None.

    Only the k modes with Re λ ≥ -tol are tested, in the Schur basis A = Z T Zᵀ ordered so that
    they come first: T = [[T11, T12], [0, T22]]. Right eigenvectors of A for λ(T11) are Z1 y with
    T11 y = λ y; left ones are (Z1ᵀ - X Z2ᵀ)ᵀ w with wᴴ T11 = λ wᴴ, where T11 X - X T22 = -T12.
    Isolated eigenvalues use the eigenvectors of T11 (LAPACK dgeev, O(k³) for all, tested at once
    in real arithmetic); a cluster of numerically equal eigenvalues uses the null spaces of
    T11 - λI from an SVD (its geometric multiplicity). Cost: one Schur form, O(n³), plus O(nk²).
    """
    n = A.shape[0]
    norm_a = float(_dlange("1", A))  # ‖A‖₁
    tol_re = _RE_TOL * norm_a
    T, k, wr, wi, Z, _, info = _dgees(lambda re, im: re >= -tol_re, A, compute_v=1, sort_t=1,
                                      lwork=_gees_lwork(n))
    if info not in (0, n + 2):  # n + 2: rounding moved a reordered eigenvalue across -tol; harmless
        raise ControlDesignError(f"the Schur form of `A` could not be computed (LAPACK dgees info={info}).")
    if k == 0:
        return None
    T11, Z1 = T[:k, :k], Z[:, :k]
    if k < n:
        X, scale, info = _dtrsyl(T11, T[k:, k:], -T[:k, k:], isgn=-1)
        if info < 0:
            raise ControlDesignError(f"the Sylvester solve for the unstable modes failed (info={info}).")
        left_rows = Z1.T - (X / scale) @ Z[:, k:].T  # (k, n): left_rows @ A = T11 @ left_rows
    else:
        left_rows = Z1.T

    # -- eigenvectors of T11; numerically repeated eigenvalues form clusters -------------------
    wr1, wi1, vl, vr, info = _dgeev(T11, compute_vl=1, compute_vr=1)
    if info != 0:
        raise ControlDesignError(f"the eigenvectors of the unstable modes could not be computed (info={info}).")
    lam = wr1 + 1j * wi1
    cluster_tol = 1e-6 * max(norm_a, _TINY)  # a defective eigenvalue splits by ~ε^(1/p)‖A‖
    near = np.abs(lam[:, None] - lam[None, :]) <= cluster_tol
    isolated = near.sum(axis=1) == 1
    first = np.flatnonzero(isolated & (wi1 >= 0.0))  # one column per isolated mode (Re part of a pair)
    pair = wi1[first] > 0.0  # its imaginary part is the next column of vr, vl
    clusters = [] if isolated.all() else _clusters(T11, lam, near, isolated, wi1, norm_a)

    # -- stabilizability: left eigenvectors against range(B) -----------------------------------
    U_b = _orth(B)
    bad, weakest = None, None
    if first.size:
        angle = _pair_cosines(U_b, left_rows.T @ vl, first, pair)
        j = np.flatnonzero(angle <= _PBH_TOL)
        if j.size:
            bad = (j[0], float(angle[j[0]]))
        i = int(np.argmin(angle))
        weakest = (complex(lam[first[i]]), float(angle[i]))
    if bad is not None:
        c = first[bad[0]]
        lam_bad, y, angle = complex(lam[c]), vr[:, c] + (1j * vr[:, c + 1] if pair[bad[0]] else 0.0), bad[1]
    else:
        for lam_c, Y, W in clusters:
            angle = _min_cosine(U_b, _orth(left_rows.T @ W))
            if weakest is None or angle < weakest[1]:
                weakest = (lam_c, angle)
            if angle <= _PBH_TOL:
                lam_bad, y, bad = lam_c, Y[:, 0], True
                break
    if bad is not None:
        raise ControlDesignError(
            f"{'(A - B R⁻¹ Nᵀ, B)' if cross else '(A, B)'} must be stabilizable; mode λ = {_fmt(lam_bad)} "
            f"(Re λ ≥ 0 up to 1e-12·‖A‖₁) is uncontrollable: rank [A - λI, B] < {n}, its left "
            f"eigenvector being within {angle:.2g} rad of orthogonal to range(`B`). The mode's "
            f"eigenvector is dominated by state {_dominant(Z1 @ y)}. "
            "Hint: actuate that mode or remove it from the model.")

    # -- detectability: right eigenvectors against null(Q) -------------------------------------
    lam_q, U_q = np.linalg.eigh(Q)
    U_plus = U_q[:, lam_q > n * _EPS * max(float(lam_q[-1]), 0.0)]  # orthonormal basis of range(Q)
    if first.size:
        angle = _pair_cosines(U_plus, Z1 @ vr, first, pair)
        j = np.flatnonzero(angle <= _PBH_TOL)
        if j.size:
            bad = (j[0], float(angle[j[0]]))
    if bad is not None:
        c = first[bad[0]]
        lam_bad, y, angle = complex(lam[c]), vr[:, c] + (1j * vr[:, c + 1] if pair[bad[0]] else 0.0), bad[1]
    else:
        for lam_c, Y, W in clusters:
            angle = _min_cosine(U_plus, _orth(Z1 @ Y))
            if angle <= _PBH_TOL:
                lam_bad, y, bad = lam_c, Y[:, 0], True
                break
    if bad is not None:
        qname = "((Q - N R⁻¹ Nᵀ)^{1/2}, A - B R⁻¹ Nᵀ)" if cross else "(Q^{1/2}, A)"
        rank = "[A - B R⁻¹ Nᵀ - λI; (Q - N R⁻¹ Nᵀ)^{1/2}]" if cross else "[A - λI; Q^{1/2}]"
        v = Z1 @ y
        i = int(np.argmax(np.abs(v)))
        hint = (f"give state {i} more weight in `Q` or less in `N`" if cross
                else f"give state {i} a positive weight in `Q`")
        raise ControlDesignError(
            f"{qname} must be detectable; mode λ = {_fmt(lam_bad)} (Re λ ≥ 0 up to 1e-12·‖A‖₁) is "
            f"unobservable from the state weight: rank {rank} < {n}, its eigenvector being within "
            f"{angle:.2g} rad of the null space of the weight. The eigenvector is dominated by state "
            f"{_dominant(v)}. Hint: {hint}.")
    return weakest


def _clusters(T, lam, near, isolated, wi, norm_a) -> list[tuple[complex, np.ndarray, np.ndarray]]:
    """(λ, right (k, g), left (k, g)) eigenspaces of T for each cluster of numerically equal
    eigenvalues (one per conjugate pair), from the SVD of T - λI; g is the geometric multiplicity."""
    k = T.shape[0]
    out = []
    done = isolated | (wi < 0.0)
    null_tol = 10.0 * k * _EPS * max(norm_a, _TINY)
    cluster_tol = 1e-6 * max(norm_a, _TINY)
    for j in np.flatnonzero(~done):
        if done[j]:
            continue
        u, sv, vh = np.linalg.svd(T - lam[j] * np.eye(k))
        g = max(1, int(np.count_nonzero(sv <= null_tol)))
        out.append((complex(lam[j]), vh[k - g:].conj().T, u[:, k - g:]))
        done |= near[j] | (np.abs(lam - np.conj(lam[j])) <= cluster_tol)
    return out


def _pair_cosines(U: np.ndarray, V: np.ndarray, first: np.ndarray, pair: np.ndarray) -> np.ndarray:
    """‖Uᵀ v‖ / ‖v‖ for the modes v = V[:, c] (+ i V[:, c+1] where ``pair``), c in ``first``; U is
    real orthonormal (possibly without columns), so the sine of the angle between v and range(U)ᗮ."""
    nv = np.einsum("ij,ij->j", V, V)
    P = U.T @ V
    nu = np.einsum("ij,ij->j", P, P)
    c2 = first[pair] + 1
    num = nu[first]
    den = nv[first]
    num[pair] += nu[c2]
    den[pair] += nv[c2]
    return np.sqrt(num / np.maximum(den, _TINY))


def _orth(M: np.ndarray) -> np.ndarray:
    """Orthonormal basis of range(M) (rank by the usual max(shape)·ε·σ₁ rule)."""
    if np.isrealobj(M):
        u, s, _, info = _dgesdd(M, compute_uv=1, full_matrices=0)
        if info != 0:
            raise ControlDesignError(f"an SVD in the PBH test failed (LAPACK dgesdd info={info}).")
    else:
        u, s, _ = np.linalg.svd(M, full_matrices=False)
    return u[:, s > max(M.shape) * _EPS * (s[0] if s.size else 0.0)]


def _min_cosine(U: np.ndarray, V: np.ndarray) -> float:
    """Smallest ‖Uᴴ v‖ over unit v in range(V) (U, V orthonormal): the sine of the angle between
    range(V) and range(U)ᗮ; 0 when dim range(V) > dim range(U)."""
    if V.shape[1] > U.shape[1] or U.shape[1] == 0 or V.shape[1] == 0:
        return 0.0
    return float(np.linalg.svd(U.conj().T @ V, compute_uv=False).min())


def _fmt(lam: complex) -> str:
    return f"{lam.real:.6g}{lam.imag:+.6g}j"


def _dominant(v: np.ndarray) -> str:
    a = np.abs(v)
    i = int(np.argmax(a))
    return f"{i} (|v[{i}]| = {a[i] / max(float(np.linalg.norm(a)), _TINY):.3f} for ‖v‖ = 1)"


# ------------------------------------------------------------------------------------------------
# numerics
# ------------------------------------------------------------------------------------------------
class _SchurSolution(NamedTuple):
    """Output of :func:`_care_hamiltonian_schur`. In the balanced state x̃ = diag(d) x the
    closed loop is Ã - G̃S̃ = U₁₁ T₁₁ U₁₁⁻¹, which the cheap Newton step reuses."""

    S: np.ndarray
    d: np.ndarray
    T11: np.ndarray
    U11: np.ndarray


def _care_hamiltonian_schur(A: np.ndarray, G: np.ndarray, Q: np.ndarray) -> _SchurSolution:
    """Stabilizing solution of AᵀS + SA - SGS + Q = 0 from the ordered Schur form of H.

    The problem is solved in the balanced state x̃ = diag(d) x (``d`` powers of two), where it reads
    (diag(d) A diag(d)⁻¹, diag(d) G diag(d), diag(d)⁻¹ Q diag(d)⁻¹); then S = diag(d) S̃ diag(d).
    """
    n = A.shape[0]
    H = np.empty((2 * n, 2 * n))
    H[:n, :n] = A
    H[:n, n:] = -G
    H[n:, :n] = -Q
    H[n:, n:] = -A.T
    d = _symplectic_balance(H, n)
    T, sdim, wr, wi, Z, _, info = _dgees(_select_lhp, H, compute_v=1, sort_t=1, lwork=_gees_lwork(2 * n),
                                         overwrite_a=1)
    if info not in (0, 2 * n + 2) or sdim != n:
        near = int(np.argmin(np.abs(wr)))
        raise ControlDesignError(
            f"the Hamiltonian matrix has {int(np.count_nonzero(wr < 0))} eigenvalues with negative real "
            f"part instead of {n} (closest to the imaginary axis: {_fmt(complex(wr[near], wi[near]))}); the "
            "problem is numerically on the boundary of stabilizability or detectability.")
    U11, U21 = Z[:n, :n], Z[n:, :n]
    _, _, X, info = _dgesv(U11.T, U21.T)  # X = U11⁻ᵀ U21ᵀ = S̃ᵀ (U11 itself is kept intact)
    if info != 0:
        raise ControlDesignError("the stable invariant subspace of the Hamiltonian is not a graph "
                                 "(U11 is singular); the problem is numerically ill-posed.")
    S = 0.5 * (X + X.T)
    S *= d[:, None] * d[None, :]
    return _SchurSolution(S, d, T[:n, :n], U11)


def _symplectic_balance(H: np.ndarray, n: int, max_rounds: int = 8) -> np.ndarray:
    """Balance the Hamiltonian in place by diag(d, 1/d) H diag(1/d, d), d a power of two per state.

    One LAPACK dgebal pass on |H| + |J| (diagonal removed) gives a general scaling diag(t₁, t₂);
    the closest symplectic one is d = 2^round(log₂(t₂/t₁)/2) (Benner 1997, as in
    scipy.linalg.solve_continuous_are). That recovers about half of a bad state scaling per pass,
    so the pass is repeated until d = 1 (≤ max_rounds, 1 pass for a well-scaled problem).
    """
    idx = np.arange(n)
    total = np.zeros(n)
    for _ in range(max_rounds):
        M = np.abs(H)
        M[idx, n + idx] += 1.0
        M[n + idx, idx] += 1.0
        np.fill_diagonal(M, 0.0)
        lg = np.log2(_dgebal(M, scale=1, permute=0)[3])
        s = np.round(0.5 * (lg[n:] - lg[:n]))
        if not np.any(s):
            break
        d = np.exp2(s)
        dd = np.concatenate([d, 1.0 / d])
        H *= dd[:, None] / dd[None, :]
        total += s
    return np.exp2(total)


def _select_lhp(re: float, im: float) -> bool:
    return re < 0.0


def _gain(Li: np.ndarray, Bl: np.ndarray, S: np.ndarray, Nl: np.ndarray | None) -> np.ndarray:
    """K = R⁻¹(BᵀS + Nᵀ) = L⁻ᵀ(BlᵀS + Nlᵀ), R = L Lᵀ, Li = L⁻¹, Bl = B L⁻ᵀ, Nl = N L⁻ᵀ."""
    M = Bl.T @ S if Nl is None else Bl.T @ S + Nl.T
    return Li.T @ M


def _residual(A, B, Q, S, N, K, w: np.ndarray | None = None) -> tuple[np.ndarray, float, float]:
    """CARE residual matrix, its relative size (definition in :func:`riccati_residual`) and the
    same relative size in the balanced coordinates x̃ = diag(d) x (``w = 1/(dᵢdⱼ)``; every term
    transforms by the congruence X → D⁻¹XD⁻¹, so only elementwise weights are needed)."""
    AtS = A.T @ S
    SBN = S @ B if N is None else S @ B + N
    quad = SBN @ K
    res = AtS + AtS.T - quad + Q
    res = 0.5 * (res + res.T)
    nrm = _fro
    rel = float(nrm(res) / max(nrm(Q) + 2.0 * nrm(AtS) + nrm(quad), _TINY))
    if w is None:
        return res, rel, rel
    rel_b = float(nrm(res * w) / max(nrm(Q * w) + 2.0 * nrm(AtS * w) + nrm(quad * w), _TINY))
    return res, rel, rel_b


def _fro(X: np.ndarray) -> float:
    """Frobenius norm of a real array (what np.linalg.norm computes, without its overhead)."""
    x = X.ravel()
    return math.sqrt(float(np.dot(x, x)))


def _newton_step_reusing_schur(sol: _SchurSolution, S: np.ndarray, res: np.ndarray) -> np.ndarray | None:
    """S + Δ with (Ã - G̃S̃₀)ᵀΔ̃ + Δ̃(Ã - G̃S̃₀) = -Res̃ in the balanced coordinates, using the
    Hamiltonian's Schur data: with V = U₁₁, Y = VᵀΔ̃V solves T₁₁ᵀY + YT₁₁ = -VᵀRes̃V (O(n³) with a
    small constant: one dtrsyl and one LU solve, no new Schur form). Exact Newton for the first
    step from S̃₀, a quasi-Newton step (Jacobian at S̃₀) after it; None when the solve fails."""
    d = sol.d
    dd = d[:, None] * d[None, :]
    resb = res / dd
    C = sol.U11.T @ resb @ sol.U11
    Y, scale, info = _dtrsyl(sol.T11, sol.T11, -C, trana="T", tranb="N", isgn=1)
    if info < 0 or not scale > 0.0:
        return None
    # V⁻ᵀ explicitly, then products only (OpenBLAS threads dgetrs even at n = 12)
    _, _, Vit, info = _dgesv(sol.U11.T, np.eye(d.size))
    if info != 0:
        return None
    D = Vit @ (Y / scale) @ Vit.T  # V⁻ᵀ Y V⁻¹
    return S + 0.5 * (D + D.T) * dd


def _newton_kleinman_step(Ac: np.ndarray, S: np.ndarray, res: np.ndarray, d: np.ndarray) -> np.ndarray | None:
    """S + Δ with Acᵀ Δ + Δ Ac = -res, solved (Bartels–Stewart) in the balanced coordinates
    x̃ = diag(d) x; None when the solve fails."""
    n = Ac.shape[0]
    dd = d[:, None] * d[None, :]
    Acb = Ac * (d[:, None] / d[None, :])
    T, _, _, _, U, _, info = _dgees(_select_none, Acb, compute_v=1, sort_t=0, lwork=_gees_lwork(n))
    if info != 0:
        return None
    C = U.T @ (res / dd) @ U
    Y, scale, info = _dtrsyl(T, T, -C, trana="T", tranb="N", isgn=1)
    if info < 0 or not scale > 0.0:
        return None
    D = U @ (Y / scale) @ U.T
    return S + 0.5 * (D + D.T) * dd
