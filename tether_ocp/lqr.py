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

from ._checks import _symmetry_error, as_matrix, check_square, check_symmetric_pd, check_symmetric_psd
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
_dsyevd = _lapack.dsyevd
_dtrsen = _lapack.dtrsen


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
    The PBH tests run on the ``k`` modes with ``Re λ ≥ -1e-12·‖A‖₁`` only, with their left and
    right eigenvectors from one LAPACK ``dgeev`` of ``A`` (cost: ``O(n³)`` plus ``O(n k (m + n))``):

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
    ``scipy.linalg.solve_continuous_are``, repeated until it settles): ``S = U₂₁ U₁₁⁻¹``, from the
    real Schur form (LAPACK ``dgees``, then ``dtrsen`` moves the stable eigenvalues first). While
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
    A_, B_ = p.A, p.B
    n = A_.shape[0]
    dd = sol.dd if sol is not None else np.multiply.outer(d, d)
    w = 1.0 / dd
    weights = _norm_weights(w)
    q_sq = ((p.Q * p.Q).reshape(1, n * n) @ weights).tolist()[0]
    q_norms = (math.sqrt(q_sq[0]), math.sqrt(q_sq[1]))
    K, res, rel, rel_b = _gain_residual(p, S, weights, q_norms)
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
                K_new, res_new, rel_new, rel_b_new = _gain_residual(p, S_new, weights, q_norms)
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


_max = np.maximum.reduce


def _not_stabilizing_message(p: _Prepared, sol: _SchurSolution) -> str:
    S = sol.S
    K = _gain(p, S)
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
    """Shapes, finiteness and definiteness; return float arrays (symmetric parts of Q and R) and
    (eigenvalues of Q ascending, L⁻¹ for R = L Lᵀ) when they were computed on the way, else None.

    The common case (float64 arrays of the right shapes, definite with a margin) takes
    :func:`_validate_fast`; anything else, and every failure, runs the rules below in order."""
    fast = _validate_fast(A, B, Q, R, N)
    if fast is not None:
        return fast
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
        _check_joint_weight(Q_, R_, N_)
    return A_, B_, Q_, R_, N_, None


def _check_joint_weight(Q: np.ndarray, R: np.ndarray, N: np.ndarray) -> None:
    n, m = N.shape
    J = np.empty((n + m, n + m))
    J[:n, :n] = Q
    J[:n, n:] = N
    J[n:, :n] = N.T
    J[n:, n:] = R
    try:
        check_symmetric_psd("[[Q, N], [N^T, R]]", J)
    except ParameterError as exc:
        raise ParameterError(f"{exc} The cross weight `N` is too large for `Q` and `R`: "
                             "the cost xᵀQx + uᵀRu + 2xᵀNu must be nonnegative.") from None


_F64 = np.dtype(np.float64)


def _validate_fast(A, B, Q, R, N):
    """:func:`_validate` for float64 ndarrays of the right shapes, with fewer numpy calls; None as
    soon as any rule might fail (or an input is of another kind), and :func:`_validate` then runs
    every rule in order, so the accepted inputs, the errors and their messages are the same.

    The same rules, evaluated the same way where a decision can be close: the symmetry error is
    ``_symmetry_error`` itself (skipped when the matrix equals its transpose exactly); the
    definiteness tests (LAPACK dsyevd for Q, a bound from the Cholesky factor for R) accept only
    with a factor-2 margin on the tolerance (a different LAPACK's rounding, ~n·ε relative, is far
    below it), leaving the borderline cases to numpy's eigvalsh in ``_checks``."""
    for a in (A, B, Q, R):
        if type(a) is not np.ndarray or a.dtype != _F64 or a.ndim != 2:
            return None
    n, m = B.shape
    if n == 0 or m == 0 or A.shape != (n, n) or Q.shape != (n, n) or R.shape != (m, m):
        return None
    if N is not None and (type(N) is not np.ndarray or N.dtype != _F64 or N.shape != (n, m)):
        return None
    # NaN or inf anywhere makes a sum of squares non-finite (one that overflows only falls back)
    total = _vdot(A, A) + _vdot(B, B) + _vdot(Q, Q) + _vdot(R, R)
    if N is not None:
        total += _vdot(N, N)
    if not math.isfinite(total):
        return None
    Q_ = _symmetric_part(Q)
    R_ = _symmetric_part(R)
    if Q_ is None or R_ is None:
        return None
    lam_q, _, info = _dsyevd(Q_, compute_v=0, lower=0)
    if info != 0 or lam_q[0] < -0.5e-10 * _eig_scale(lam_q):  # check_symmetric_psd: < -1e-10·scale
        return None
    # check_symmetric_pd raises when λmin(R) ≤ 1e-12·λmax(R). With R = L Lᵀ, λmax ≤ ‖L‖²_F and
    # λmin ≥ 1/‖L⁻¹‖²_F, so ‖L‖²_F ‖L⁻¹‖²_F < 5e11 proves λmin > 2e-12·λmax (L⁻¹ is needed anyway).
    L, info = _dpotrf(R_, lower=1, clean=1)
    if info != 0:
        return None
    Li, info = _dtrtrs(L, _eye(m), lower=1)
    if info != 0 or not _vdot(L, L) * _vdot(Li, Li) < 5e11:
        return None
    if N is not None:
        _check_joint_weight(Q_, R_, N)
    return A, B, Q_, R_, N, (lam_q, Li)


def _symmetric_part(a: np.ndarray) -> np.ndarray | None:
    """``a`` itself if exactly symmetric, else ``0.5 (a + aᵀ)`` (as ``_checks``) if its relative
    asymmetry passes the 1e-10 rule of ``_checks``, else None."""
    if not np.count_nonzero(a != a.T):
        return a
    if _symmetry_error(a) > 1e-10:
        return None
    return 0.5 * (a + a.T)


def _eig_scale(lam: np.ndarray) -> float:
    """``_checks``' scale of ascending eigenvalues: the largest |λ|, or 1 if all are 0."""
    big = max(-float(lam[0]), float(lam[-1]))
    return big if big > 0 else 1.0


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
    A_, B_, Q_, R_, N_, known = _validate(A, B, Q, R, N)
    if known is None:
        q_lam = None
        L = _cholesky(R_)
        # L⁻¹ once, then only matrix products: OpenBLAS threads its own dtrtrs/dgetrs even for 3 x 3
        # systems (trans='T'), which on a loaded machine can cost milliseconds per call
        Li = _dtrtrs(L, _eye(L.shape[0]), lower=1)[0]
    else:
        q_lam, Li = known
    Bl = B_ @ Li.T  # B L⁻ᵀ
    if N_ is None:
        Nl, At, Qt = None, A_, Q_
    else:
        Nl = N_ @ Li.T  # N L⁻ᵀ
        At = A_ - Bl @ Nl.T  # A - B R⁻¹ Nᵀ
        Qt = Q_ - Nl @ Nl.T  # Q - N R⁻¹ Nᵀ ⪰ 0 by the joint check
        Qt = 0.5 * (Qt + Qt.T)
        q_lam = None
    weakest = _check_pbh(At, B_, Qt, cross=N_ is not None, q_lam=q_lam)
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


def _check_pbh(A: np.ndarray, B: np.ndarray, Q: np.ndarray, cross: bool,
               q_lam: np.ndarray | None = None) -> tuple[complex, float] | None:
    """Raise ControlDesignError unless (A, B) is stabilizable and (Q^{1/2}, A) detectable; return
    the least controllable tested mode (λ, angle of its left eigenvector to range(B)ᗮ), or None.

    Only the k modes with Re λ ≥ -tol are tested, from one LAPACK dgeev of A (eigenvalues, left
    and right eigenvectors; O(n³)). Isolated eigenvalues use their eigenvectors, projected at once
    in real arithmetic (O(n k m) for B, O(n k r) for Q of rank r); a cluster of numerically equal
    eigenvalues uses the null spaces of A - λI from an SVD (its geometric multiplicity). A state
    weight of full rank (``q_lam``: its eigenvalues, when the caller has them) observes every mode
    (each angle is 1), and then the right eigenvectors are computed only for an error message.
    """
    n = A.shape[0]
    norm_a = float(_dlange("1", A))  # ‖A‖₁
    tol_re = _RE_TOL * norm_a
    if q_lam is None:
        q_lam, _, info = _dsyevd(Q, compute_v=0, lower=0)
        if info != 0:
            raise ControlDesignError(f"the eigenvalues of the state weight could not be computed (info={info}).")
    q_tol = n * _EPS * max(float(q_lam[-1]), 0.0)  # eigenvalues of Q up to this count as zero
    q_full = float(q_lam[0]) > 2.0 * q_tol  # (with a margin: U_q's own eigenvalues decide otherwise)
    wr, wi, vl, vr, info = _dgeev(A, compute_vl=1, compute_vr=0 if q_full else 1, lwork=_geev_lwork(n, 1))
    if info != 0:
        raise ControlDesignError(f"the eigenvalues of `A` could not be computed (LAPACK dgeev info={info}).")
    wr, wi = wr.tolist(), wi.tolist()
    idx = [j for j, x in enumerate(wr) if x >= -tol_re]  # a conjugate pair is tested (or not) as a whole
    k = len(idx)
    if k == 0:
        return None
    lam = [complex(wr[j], wi[j]) for j in idx]

    # -- numerically repeated eigenvalues form clusters ------------------------------------------
    cluster_tol = 1e-6 * max(norm_a, _TINY)  # a defective eigenvalue splits by ~ε^(1/p)‖A‖
    near = _near_pairs(lam, cluster_tol)  # i -> [j ≠ i with |λi - λj| ≤ tol]
    # one column per isolated mode (the Re part of a pair, whose Im part is the next column)
    first = [i for i in range(k) if i not in near and lam[i].imag >= 0.0]
    pair = [lam[i].imag > 0.0 for i in first]
    clusters = _clusters(A, lam, near, norm_a) if near else []
    cols = [idx[i] for i in first]  # columns of vl, vr (a pair's second one follows)
    # few tested modes of many: project only their columns (a pair's two columns stay adjacent)
    sub = 4 * k < n

    def right_vector(j: int) -> np.ndarray:  # the right eigenvector of isolated mode first[j]
        V = _dgeev(A, compute_vl=1, compute_vr=1, lwork=_geev_lwork(n, 1))[3] if q_full else vr  # same order
        c = cols[j]
        return V[:, c] + (1j * V[:, c + 1] if pair[j] else 0.0)

    # -- stabilizability: left eigenvectors against range(B) -----------------------------------
    U_b = _orth(B)
    bad, weakest = None, None
    if first:
        angle = _pair_cosines(U_b, vl[:, idx] if sub else vl, first if sub else cols, pair)
        i = min(range(len(first)), key=angle.__getitem__)
        weakest = (lam[first[i]], angle[i])
        bad = next((j for j, a in enumerate(angle) if a <= _PBH_TOL), None)
    if bad is not None:
        lam_bad, y, angle = lam[first[bad]], right_vector(bad), angle[bad]
    else:
        for lam_c, Y, W in clusters:
            angle = _min_cosine(U_b, W)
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
            f"eigenvector is dominated by state {_dominant(y)}. "
            "Hint: actuate that mode or remove it from the model.")

    # -- detectability: right eigenvectors against null(Q) -------------------------------------
    if q_full:
        return weakest
    lam_q, U_q, info = _dsyevd(Q, compute_v=1, lower=0)
    if info != 0:
        raise ControlDesignError(f"the eigenvectors of the state weight could not be computed (info={info}).")
    # orthonormal basis of range(Q): eigenvalues above n·ε·λmax (ascending, so a trailing block)
    U_plus = U_q[:, int(np.searchsorted(lam_q, n * _EPS * max(float(lam_q[-1]), 0.0), side="right")):]
    if first:
        angle = _pair_cosines(U_plus, vr[:, idx] if sub else vr, first if sub else cols, pair)
        bad = next((j for j, a in enumerate(angle) if a <= _PBH_TOL), None)
    if bad is not None:
        lam_bad, y, angle = lam[first[bad]], right_vector(bad), angle[bad]
    else:
        for lam_c, Y, W in clusters:
            angle = _min_cosine(U_plus, Y)
            if angle <= _PBH_TOL:
                lam_bad, y, bad = lam_c, Y[:, 0], True
                break
    if bad is not None:
        qname = "((Q - N R⁻¹ Nᵀ)^{1/2}, A - B R⁻¹ Nᵀ)" if cross else "(Q^{1/2}, A)"
        rank = "[A - B R⁻¹ Nᵀ - λI; (Q - N R⁻¹ Nᵀ)^{1/2}]" if cross else "[A - λI; Q^{1/2}]"
        i = int(np.argmax(np.abs(y)))
        hint = (f"give state {i} more weight in `Q` or less in `N`" if cross
                else f"give state {i} a positive weight in `Q`")
        raise ControlDesignError(
            f"{qname} must be detectable; mode λ = {_fmt(lam_bad)} (Re λ ≥ 0 up to 1e-12·‖A‖₁) is "
            f"unobservable from the state weight: rank {rank} < {n}, its eigenvector being within "
            f"{angle:.2g} rad of the null space of the weight. The eigenvector is dominated by state "
            f"{_dominant(y)}. Hint: {hint}.")
    return weakest


def _near_pairs(lam: list[complex], tol: float) -> dict[int, list[int]]:
    """For each eigenvalue with another one within ``tol``, the indices of those (a sweep in the
    order of Re λ, so O(k log k) unless many are close)."""
    near: dict[int, list[int]] = {}
    k = len(lam)
    if k < 2:
        return near
    re = [z.real for z in lam]
    order = sorted(range(k), key=re.__getitem__)
    for a in range(k - 1):
        i = order[a]
        for b in range(a + 1, k):
            j = order[b]
            if re[j] - re[i] > tol:
                break
            if abs(lam[j] - lam[i]) <= tol:
                near.setdefault(i, []).append(j)
                near.setdefault(j, []).append(i)
    return near


def _clusters(A, lam, near, norm_a) -> list[tuple[complex, np.ndarray, np.ndarray]]:
    """(λ, right (n, g), left (n, g)) orthonormal eigenspaces of A for each cluster of numerically
    equal tested eigenvalues ``lam`` (``near``: the non-isolated ones and their neighbours; one
    cluster per conjugate pair), from the SVD of A - λI; g is the geometric multiplicity."""
    n = A.shape[0]
    out = []
    null_tol = 10.0 * n * _EPS * max(norm_a, _TINY)
    cluster_tol = 1e-6 * max(norm_a, _TINY)
    done = {i for i in near if lam[i].imag < 0.0}
    for j in sorted(near):
        if j in done:
            continue
        M = A - (lam[j] if lam[j].imag != 0.0 else lam[j].real) * np.eye(n)
        u, sv, vh = np.linalg.svd(M)
        g = max(1, int(np.count_nonzero(sv <= null_tol)))
        out.append((lam[j], vh[n - g:].conj().T, u[:, n - g:]))
        done.add(j)
        done.update(near[j])
        done.update(i for i in near if abs(lam[i] - lam[j].conjugate()) <= cluster_tol)
    return out


def _pair_cosines(U: np.ndarray, V: np.ndarray, first: list[int], pair: list[bool]) -> list[float]:
    """‖Uᵀ v‖ for the modes v = V[:, c] (+ i V[:, c+1] where ``pair``), c in ``first``, of unit
    norm ‖v‖ = 1 (LAPACK dgeev normalizes every eigenvector so); U is real orthonormal (possibly
    without columns), so the sine of the angle between v and range(U)ᗮ."""
    P = U.T @ V
    nu = _einsum("ij,ij->j", P, P).tolist()
    return [math.sqrt(nu[c] + nu[c + 1] if two else nu[c]) for c, two in zip(first, pair)]


_einsum = np.einsum


def _orth(M: np.ndarray) -> np.ndarray:
    """Orthonormal basis of range(M) for a real M (rank by the usual max(shape)·ε·σ₁ rule)."""
    u, s, _, info = _dgesdd(M, compute_uv=1, full_matrices=0)
    if info != 0:
        raise ControlDesignError(f"an SVD in the PBH test failed (LAPACK dgesdd info={info}).")
    # singular values descending: the rank is a leading block
    return u[:, :int(np.count_nonzero(s > max(M.shape) * _EPS * (s[0] if s.size else 0.0)))]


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
    closed loop is Ã - G̃S̃ = U₁₁ T₁₁ U₁₁⁻¹, which the cheap Newton step reuses (with U₁₁⁻ᵀ)."""

    S: np.ndarray
    d: np.ndarray
    dd: np.ndarray  # dᵢdⱼ
    T11: np.ndarray
    U11: np.ndarray
    U11_inv_t: np.ndarray


def _care_hamiltonian_schur(A: np.ndarray, G: np.ndarray, Q: np.ndarray) -> _SchurSolution:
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
def _geev_lwork(n: int, vectors: int) -> int:
    """Optimal LAPACK dgeev workspace (with both or no eigenvector sets), as for dgees."""
    work, info = _lapack.dgeev_lwork(max(n, 1), compute_vl=vectors, compute_vr=vectors)
    return max(int(work), 4 * n, 1) if info == 0 else max(4 * n, 1)


def _gain(p: _Prepared, S: np.ndarray) -> np.ndarray:
    """K = R⁻¹(BᵀS + Nᵀ) = L⁻ᵀ(S Bl + Nl)ᵀ, R = L Lᵀ, Li = L⁻¹, Bl = B L⁻ᵀ, Nl = N L⁻ᵀ."""
    M = S @ p.Bl
    if p.Nl is not None:
        M += p.Nl
    return p.Li.T @ M.T


def _residual(A, B, Q, S, N, K, w: np.ndarray | None = None) -> tuple[np.ndarray, float, float]:
    """CARE residual matrix, its relative size (definition in :func:`riccati_residual`) and the
    same relative size in the balanced coordinates x̃ = diag(d) x (``w = 1/(dᵢdⱼ)``; every term
    transforms by the congruence X → D⁻¹XD⁻¹, so only elementwise weights are needed).
    :func:`_gain_residual` is the same for :func:`lqr`'s refinement, in fewer operations."""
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


def _norm_weights(w: np.ndarray) -> np.ndarray:
    """(n², 2): columns 1 and w², so that (X∘X).ravel() @ weights = (‖X‖_F², ‖X∘w‖_F²)."""
    weights = np.empty((2, w.size))
    weights[0] = 1.0
    np.multiply(w.ravel(), w.ravel(), out=weights[1])
    return weights.T


def _gain_residual(p: _Prepared, S: np.ndarray, weights: np.ndarray,
                   q_norms: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, float, float]:
    """K, the residual matrix and its relative sizes (as :func:`_residual`) in few array operations:
    with M = (SB + N)L⁻ᵀ, K = L⁻ᵀMᵀ and (SB + N)K = MMᵀ (exactly symmetric, as is Res then);
    the six norms come from one product of the squared terms with ``weights``."""
    n = S.shape[0]
    M = S @ p.Bl
    if p.Nl is not None:
        M += p.Nl
    K = p.Li.T @ M.T
    terms = np.empty((3, n, n))  # Res, AᵀS, (SB + N)K
    AtS, quad, res = terms[1], terms[2], terms[0]
    np.matmul(p.A.T, S, out=AtS)
    np.matmul(M, M.T, out=quad)
    np.add(AtS, AtS.T, out=res)
    res -= quad
    res += p.Q
    terms = terms * terms
    (r, r_b), (a, a_b), (m, m_b) = (terms.reshape(3, n * n) @ weights).tolist()
    rel = math.sqrt(r) / max(q_norms[0] + 2.0 * math.sqrt(a) + math.sqrt(m), _TINY)
    rel_b = math.sqrt(r_b) / max(q_norms[1] + 2.0 * math.sqrt(a_b) + math.sqrt(m_b), _TINY)
    return K, res, rel, rel_b


def _fro(X: np.ndarray) -> float:
    """Frobenius norm of a real array (what np.linalg.norm computes, without its overhead)."""
    return math.sqrt(_vdot(X, X))


_vdot = np.vdot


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
