"""The PBH tests of :func:`tether_ocp.lqr.lqr`: ``A, B`` and a state weight ``Q`` in; the least
controllable unstable mode out, or a ControlDesignError naming the first uncontrollable or
unobservable mode (its eigenvalue and the state dominating its eigenvector).

One entry point, :func:`check_pbh`: (A, B) must be stabilizable and (Q^{1/2}, A) detectable. Only
the modes with Re λ ≥ -1e-12·‖A‖₁ are tested, from one LAPACK ``dgeev``; the rules are described
in :func:`tether_ocp.lqr.lqr` (Notes). Inputs are validated by :mod:`tether_ocp.lqr`.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from scipy.linalg import lapack as _lapack

from ._care import _EPS, _TINY, _fmt
from .errors import ControlDesignError

__all__: list[str] = []  # private kernel; entry point: check_pbh

# A mode is tested by PBH when Re λ ≥ -_RE_TOL·‖A‖₁ (≈ 4500 ε: the imaginary axis within rounding).
_RE_TOL = 1e-12
# A mode counts as uncontrollable (unobservable) when its left (right) eigenspace is within this
# angle (in radians, ≈ √ε) of the orthogonal complement of range(B) (of the null space of Q).
_PBH_TOL = 1e-8

_dgeev = _lapack.dgeev
_dlange = _lapack.dlange
_dgesdd = _lapack.dgesdd
_dsyevd = _lapack.dsyevd
_einsum = np.einsum


class _Modes(NamedTuple):
    """The modes of A the PBH tests examine (those with Re λ ≥ -1e-12·‖A‖₁), from one LAPACK dgeev."""

    A: np.ndarray
    lam: list[complex]  # the tested eigenvalues
    idx: list[int]  # their columns in vl, vr
    first: list[int]  # isolated modes, one per conjugate pair (indices into lam)
    pair: list[bool]  # first[j] is the Re part of a pair (its Im part is the next column)
    cols: list[int]  # columns of vl, vr of the isolated modes
    clusters: list[tuple[complex, np.ndarray, np.ndarray]]  # numerically repeated eigenvalues (see _clusters)
    vl: np.ndarray
    vr: np.ndarray | None  # None when the state weight has full rank (q_full)
    q_full: bool
    sub: bool  # few tested modes of many: project only their columns


def check_pbh(A: np.ndarray, B: np.ndarray, Q: np.ndarray, cross: bool,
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
    modes = _tested_modes(A, Q, q_lam)
    if modes is None:
        return None
    weakest = _check_stabilizable(modes, B, cross)
    if not modes.q_full:
        _check_detectable(modes, Q, cross)
    return weakest


def _tested_modes(A: np.ndarray, Q: np.ndarray, q_lam: np.ndarray | None) -> _Modes | None:
    """The :class:`_Modes` of A with Re λ ≥ -1e-12·‖A‖₁, or None if there are none."""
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
    cluster_tol = 1e-6 * max(norm_a, _TINY)  # a defective eigenvalue splits by ~ε^(1/p)‖A‖
    near = _near_pairs(lam, cluster_tol)  # i -> [j ≠ i with |λi - λj| ≤ tol]
    first = [i for i in range(k) if i not in near and lam[i].imag >= 0.0]
    return _Modes(A, lam, idx, first, [lam[i].imag > 0.0 for i in first], [idx[i] for i in first],
                  _clusters(A, lam, near, norm_a) if near else [], vl, None if q_full else vr, q_full, 4 * k < n)


def _isolated_cosines(m: _Modes, U: np.ndarray, V: np.ndarray) -> list[float]:
    """:func:`_pair_cosines` of the isolated modes' eigenvectors (columns of V = vl or vr) against U."""
    return _pair_cosines(U, V[:, m.idx] if m.sub else V, m.first if m.sub else m.cols, m.pair)


def _right_vector(m: _Modes, j: int) -> np.ndarray:
    """The right eigenvector of isolated mode ``first[j]`` (computed now if dgeev skipped them)."""
    V = m.vr if m.vr is not None else _dgeev(m.A, compute_vl=1, compute_vr=1, lwork=_geev_lwork(m.A.shape[0], 1))[3]
    c = m.cols[j]
    return V[:, c] + (1j * V[:, c + 1] if m.pair[j] else 0.0)


def _first_defect(m: _Modes, U: np.ndarray, left: bool):
    """The first tested mode whose left (`left`) or right eigenspace is within _PBH_TOL rad of
    range(U)ᗮ, as (λ, right eigenvector, angle), or None; and the weakest mode seen, (λ, angle)."""
    weakest = None
    if m.first:
        angle = _isolated_cosines(m, U, m.vl if left else m.vr)
        i = min(range(len(m.first)), key=angle.__getitem__)
        weakest = (m.lam[m.first[i]], angle[i])
        bad = next((j for j, a in enumerate(angle) if a <= _PBH_TOL), None)
        if bad is not None:
            return (m.lam[m.first[bad]], _right_vector(m, bad), angle[bad]), weakest
    for lam_c, Y, W in m.clusters:
        angle = _min_cosine(U, W if left else Y)
        if weakest is None or angle < weakest[1]:
            weakest = (lam_c, angle)
        if angle <= _PBH_TOL:
            return (lam_c, Y[:, 0], angle), weakest
    return None, weakest


def _check_stabilizable(m: _Modes, B: np.ndarray, cross: bool) -> tuple[complex, float] | None:
    """Left eigenvectors against range(B): raise on an uncontrollable mode, else return the weakest."""
    bad, weakest = _first_defect(m, _orth(B), left=True)
    if bad is not None:
        n, (lam_bad, y, angle) = m.A.shape[0], bad
        raise ControlDesignError(
            f"{'(A - B R⁻¹ Nᵀ, B)' if cross else '(A, B)'} must be stabilizable; mode λ = {_fmt(lam_bad)} "
            f"(Re λ ≥ 0 up to 1e-12·‖A‖₁) is uncontrollable: rank [A - λI, B] < {n}, its left "
            f"eigenvector being within {angle:.2g} rad of orthogonal to range(`B`). The mode's "
            f"eigenvector is dominated by state {_dominant(y)}. "
            "Hint: actuate that mode or remove it from the model.")
    return weakest


def _check_detectable(m: _Modes, Q: np.ndarray, cross: bool) -> None:
    """Right eigenvectors against the null space of Q: raise on an unobservable mode."""
    n = m.A.shape[0]
    lam_q, U_q, info = _dsyevd(Q, compute_v=1, lower=0)
    if info != 0:
        raise ControlDesignError(f"the eigenvectors of the state weight could not be computed (info={info}).")
    # orthonormal basis of range(Q): eigenvalues above n·ε·λmax (ascending, so a trailing block)
    U_plus = U_q[:, int(np.searchsorted(lam_q, n * _EPS * max(float(lam_q[-1]), 0.0), side="right")):]
    bad = _first_defect(m, U_plus, left=False)[0]
    if bad is not None:
        lam_bad, y, angle = bad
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



@lru_cache(maxsize=64)
def _geev_lwork(n: int, vectors: int) -> int:
    """Optimal LAPACK dgeev workspace (with both or no eigenvector sets), as for dgees."""
    work, info = _lapack.dgeev_lwork(max(n, 1), compute_vl=vectors, compute_vr=vectors)
    return max(int(work), 4 * n, 1) if info == 0 else max(4 * n, 1)
