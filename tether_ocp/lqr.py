"""Infinite-horizon continuous-time LQR: ``A, B, Q, R`` (and a cross weight ``N``) in; the gain
``K``, the stabilizing Riccati solution ``S`` and the closed-loop eigenvalues ``E`` out.

The problem is python-control's: minimize ``J = ∫ (xᵀQx + uᵀRu + 2xᵀNu) dt`` subject to
``ẋ = Ax + Bu``; the optimal law is ``u = -K x`` with ``K = R⁻¹(BᵀS + Nᵀ)``, where ``S`` is the
stabilizing solution of the continuous algebraic Riccati equation (CARE)

    AᵀS + SA - (SB + N) R⁻¹ (BᵀS + Nᵀ) + Q = 0,

and ``E`` are the eigenvalues of ``A - BK``. There is no ½ in front of ``J`` (python-control's and
scipy's convention): the optimal cost from ``x0`` is ``x0ᵀ S x0``; a ½ would halve ``J`` and leave
``K`` and ``S`` unchanged. As in python-control, ``lqr(sys, Q, R[, N])`` takes ``A`` and ``B`` from a
:class:`~tether_ocp.linearization.LinearSystem` (or a ``control.StateSpace``). :func:`lqr` validates every argument first (shapes,
finiteness, definiteness, stabilizability, detectability; a failed rule raises with the argument,
the rule, the value and, for a mode, its eigenvalue), then solves the CARE by the ordered real Schur
form of the (symplectically balanced) Hamiltonian matrix and refines the result by Newton–Kleinman
steps (usually one) while the relative residual is above ``max(1e-13, 10·n·ε)``.
:func:`bryson` turns physical bounds into diagonal weights; :func:`riccati_residual` measures
any candidate ``S``.

The CARE kernel lives in :mod:`tether_ocp._care`, the PBH tests in :mod:`tether_ocp._pbh`; this
module holds the public API and the argument validation (the rules of :mod:`tether_ocp.validation`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterator, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import lapack as _lapack

from ._care import Problem, _eye, residual, solve_care
from ._pbh import check_pbh
from .errors import ParameterError, ShapeError
from .validation import as_matrix, check_square, check_symmetric_pd, check_symmetric_psd, symmetry_error

__all__ = ["LQRResult", "lqr", "riccati_residual", "bryson"]

_dpotrf = _lapack.dpotrf
_dtrtrs = _lapack.dtrtrs
_dsyevd = _lapack.dsyevd
_vdot = np.vdot
_F64 = np.dtype(np.float64)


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
def lqr(A: ArrayLike | Any, B: ArrayLike | None = None, Q: ArrayLike | None = None, R: ArrayLike | None = None,
        N: ArrayLike | None = None) -> LQRResult:
    """Infinite-horizon continuous-time linear-quadratic regulator.

    Minimizes ``∫₀^∞ (xᵀQx + uᵀRu + 2xᵀNu) dt`` (no ½) subject to ``ẋ = Ax + Bu``; the optimal
    law is ``u = -K x``. Called as ``lqr(A, B, Q, R[, N])`` or, with a system, ``lqr(lin, Q, R[, N])``.

    Parameters
    ----------
    A : array_like, shape (n, n), or LinearSystem
        State matrix (1/s); or a system with attributes ``A`` and ``B`` (a
        :class:`~tether_ocp.linearization.LinearSystem`, whose deviation coordinates the law then
        uses: ``u = u_eq - K (x - x_eq)``, or a ``control.StateSpace``), and the weights follow it.
    B : array_like, shape (n, m)
        Input matrix (SI units: state unit per second per input unit; ``m ≥ 1``); with a system
        as `A`, the second argument is `Q`.
    Q : array_like, shape (n, n)
        State weight, symmetric positive semidefinite (SI units: cost rate per state unit squared).
    R : array_like, shape (m, m)
        Input weight, symmetric positive definite (SI units: cost rate per input unit squared).
    N : array_like, shape (n, m), optional
        Cross weight (SI units: cost rate per state unit per input unit); then the joint weight
        ``[[Q, N], [Nᵀ, R]]`` must be positive semidefinite.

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
    A, B, Q, R, N = _arguments(A, B, Q, R, N)
    S, K, E, rel, steps, method = solve_care(_prepare(A, B, Q, R, N))  # _prepare: all validation, incl. PBH
    return LQRResult(K=K, S=S, E=E, riccati_residual=float(rel),
                     method=f"{method}+newton" if steps else method, newton_steps=steps)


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
        State matrix (1/s).
    B : array_like, shape (n, m)
        Input matrix (SI units).
    Q : array_like, shape (n, n)
        State weight (SI units).
    R : array_like, shape (m, m)
        Input weight (SI units); must be nonsingular (it is not checked for definiteness here).
    S : array_like, shape (n, n)
        Candidate solution (SI units: cost per state unit squared; its symmetric part is used).
    N : array_like, shape (n, m), optional
        Cross weight (SI units); zero when omitted.

    Returns
    -------
    float
        The relative residual ``ρ``.
    """
    A_ = check_square("A", _matrix("A", A))
    n = A_.shape[0]
    B_ = _matrix("B", B, (n, None))
    m = B_.shape[1]
    Q_ = _matrix("Q", Q, (n, n))
    R_ = _matrix("R", R, (m, m))
    S_ = _matrix("S", S, (n, n))
    N_ = None if N is None else _matrix("N", N, (n, m))
    S_ = 0.5 * (S_ + S_.T)
    SBN = S_ @ B_ if N_ is None else S_ @ B_ + N_
    try:
        K = np.linalg.solve(R_, SBN.T)
    except np.linalg.LinAlgError as exc:
        raise ParameterError("`R` must be nonsingular; got a singular matrix.") from exc
    return residual(A_, Q_, S_, SBN, K, np.ones((n * n, 1)), symmetrize=True)[1][0]


def bryson(max_state: ArrayLike, max_control: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Bryson's rule: diagonal LQR weights from the largest acceptable state and input values.

    ``Q = diag(1 / max_state²)`` and ``R = diag(1 / max_control²)``, so that each term of the cost
    is 1 when its variable reaches its bound. Give each bound in the unit of its variable (SI units
    and radians inside tether_ocp: metres, m/s, rad, rad/s, N, N·m).

    Parameters
    ----------
    max_state : array_like, shape (n,)
        Positive bound per state (unit of that state, e.g. m, m/s, rad); ``inf`` means "do not
        weight" (a zero diagonal entry of ``Q``).
    max_control : array_like, shape (m,)
        Positive finite bound per input (unit of that input, e.g. N, N·m; ``R`` must be positive
        definite, so no ``inf``).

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
# validation: one path, the rules of tether_ocp.validation
# ------------------------------------------------------------------------------------------------
def _arguments(A, B, Q, R, N) -> tuple:
    """(A, B, Q, R, N) of ``lqr(A, B, Q, R[, N])`` or of ``lqr(sys, Q, R[, N])`` (weights by position or keyword)."""
    if hasattr(A, "A") and hasattr(A, "B") and not isinstance(A, np.ndarray):
        if B is None:  # lqr(sys, Q=..., R=...)
            weights = (Q, R, N)
        elif Q is None:  # lqr(sys, Q, R=...)
            weights = (B, R, N)
        elif R is not None and N is not None:
            raise ParameterError("`lqr(sys, Q, R, N)` takes three weights after the system; got four.")
        else:  # lqr(sys, Q, R[, N])
            weights = (B, Q, R if R is not None else N)
        A, B, (Q, R, N) = np.asarray(A.A), np.asarray(A.B), weights
    for name, value in (("B", B), ("Q", Q), ("R", R)):
        if value is None:
            raise ParameterError(f"`{name}` is required: call lqr(A, B, Q, R[, N]) or lqr(lin, Q, R[, N]); got None.")
    return A, B, Q, R, N


def _prepare(A, B, Q, R, N) -> Problem:
    """Every validation rule of :func:`lqr`, in order, then the PBH tests; raises on the first failure."""
    A_ = check_square("A", _matrix("A", A))
    n = A_.shape[0]
    if n == 0:
        raise ShapeError("`A` must have at least one state; got shape (0, 0).")
    B_ = _matrix("B", B, (n, None))
    m = B_.shape[1]
    if m == 0:
        raise ShapeError(f"`B` must have at least one column (input); got shape {B_.shape}.")
    Q_ = _matrix("Q", Q, (n, n))
    R_ = _matrix("R", R, (m, m))
    N_ = None if N is None else _matrix("N", N, (n, m))
    Q_, q_lam = _state_weight(Q_)
    R_, Li = _input_weight(R_)
    if N_ is not None:
        _check_joint_weight(Q_, R_, N_)
    Bl = B_ @ Li.T  # B L⁻ᵀ
    if N_ is None:
        Nl, At, Qt = None, A_, Q_
    else:
        Nl = N_ @ Li.T  # N L⁻ᵀ
        At = A_ - Bl @ Nl.T  # A - B R⁻¹ Nᵀ
        Qt = Q_ - Nl @ Nl.T  # Q - N R⁻¹ Nᵀ ⪰ 0 by the joint check
        Qt = 0.5 * (Qt + Qt.T)
        q_lam = None
    weakest = check_pbh(At, B_, Qt, cross=N_ is not None, q_lam=q_lam)
    return Problem(A_, B_, Q_, R_, N_, Li, Bl, Nl, At, Qt, weakest)


def _matrix(name: str, a: ArrayLike, shape: tuple[int | None, int | None] | None = None) -> np.ndarray:
    """``as_matrix(name, a, shape, complex_ok=False)``; a float64 2-D ndarray of the right shape
    whose entries are finite (a finite sum of squares proves it) is returned as is, without the copy."""
    if type(a) is np.ndarray and a.dtype == _F64 and a.ndim == 2 and math.isfinite(_vdot(a, a)):
        if shape is None or ((shape[0] is None or shape[0] == a.shape[0]) and (shape[1] is None or shape[1] == a.shape[1])):
            return a
    return as_matrix(name, a, shape, complex_ok=False)


def _state_weight(Q: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """``check_symmetric_psd("Q", Q)`` and, when at hand, the ascending eigenvalues of its result.

    The eigenvalues come from LAPACK dsyevd (which the PBH test needs anyway); they settle a pass
    only with a factor-2 margin on the 1e-10 tolerance (another LAPACK's rounding, ~n·ε relative, is
    far below it). Anything closer, and every failure, is decided by ``check_symmetric_psd``."""
    err = symmetry_error(Q) if np.count_nonzero(Q != Q.T) else 0.0
    if err <= 1e-10:
        s = Q if err == 0.0 else 0.5 * (Q + Q.T)
        lam, _, info = _dsyevd(s, compute_v=0, lower=0)
        big = max(-float(lam[0]), float(lam[-1]))
        if info == 0 and not lam[0] < -0.5e-10 * (big if big > 0 else 1.0):
            return s, lam
    return check_symmetric_psd("Q", Q), None


def _input_weight(R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``check_symmetric_pd("R", R)`` and ``L⁻¹`` for its Cholesky factor ``R = L Lᵀ``.

    ``check_symmetric_pd`` raises when λmin(R) ≤ 1e-12·λmax(R). As λmax ≤ ‖L‖²_F and
    λmin ≥ 1/‖L⁻¹‖²_F, ``‖L‖²_F ‖L⁻¹‖²_F < 5e11`` proves λmin > 2e-12·λmax, a pass; anything else,
    and every failure, is decided by ``check_symmetric_pd``. L⁻¹ is formed once: OpenBLAS threads
    its own dtrtrs/dgetrs even for 3 x 3 systems, which on a loaded machine can cost milliseconds."""
    m = R.shape[0]
    err = symmetry_error(R) if np.count_nonzero(R != R.T) else 0.0
    if err <= 1e-10:
        s = R if err == 0.0 else 0.5 * (R + R.T)
        L, info = _dpotrf(s, lower=1, clean=1)
        if info == 0:
            Li, info = _dtrtrs(L, _eye(m), lower=1)
            if info == 0 and _vdot(L, L) * _vdot(Li, Li) < 5e11:
                return s, Li
    s = check_symmetric_pd("R", R)
    L, info = _dpotrf(s, lower=1, clean=1)
    if info != 0:
        raise ParameterError(f"`R` must be positive definite; its Cholesky factorization failed at "
                             f"column {info - 1}.")
    return s, _dtrtrs(L, _eye(m), lower=1)[0]


def _check_joint_weight(Q: np.ndarray, R: np.ndarray, N: np.ndarray) -> None:
    """Raise unless the joint weight ``[[Q, N], [Nᵀ, R]]`` is symmetric positive semidefinite."""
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


def _bounds_vector(name: str, a: ArrayLike, allow_inf: bool) -> np.ndarray:
    """A non-empty 1-D float array of positive bounds (``inf`` allowed when ``allow_inf``)."""
    if np.iscomplexobj(a):
        raise ParameterError(f"`{name}` must be a real 1-D array; got a complex array.")
    if isinstance(a, (str, bytes)) or np.asarray(a).dtype.kind in "bUSO":  # "1" and True are not bounds
        raise ParameterError(f"`{name}` must be a real 1-D array; got {a!r}.")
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
