"""Argument validation shared by the control layers: numpy in, numpy out, clear errors.

Each check raises :class:`~tether_ocp.errors.ParameterError` (or :class:`ShapeError`) naming the
argument in backticks, the rule and the offending value, before any work is done.
"""

from __future__ import annotations

import numpy as np

from .errors import ParameterError, ShapeError

__all__ = ["as_matrix", "check_square", "check_symmetric_psd", "check_symmetric_pd", "check_finite"]


def check_finite(name: str, a: np.ndarray) -> np.ndarray:
    """Raise if `a` holds NaN or inf."""
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"`{name}` must be finite; got NaN or inf at index {np.argwhere(~np.isfinite(a))[0].tolist()}.")
    return a


def as_matrix(name: str, a, shape: tuple[int | None, int | None] | None = None) -> np.ndarray:
    """Convert `a` to a finite 2-D float array, optionally of a given shape (None = any)."""
    if np.iscomplexobj(a) and np.any(np.imag(a) != 0):
        raise ParameterError(f"`{name}` must be real; got a complex array with nonzero imaginary parts.")
    try:
        m = np.array(np.real(a) if np.iscomplexobj(a) else a, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"`{name}` must be a real 2-D array; got {type(a).__name__}.") from exc
    if m.ndim == 0:
        m = m.reshape(1, 1)
    if m.ndim != 2:
        raise ShapeError(f"`{name}` must be 2-D; got shape {m.shape}.")
    if shape is not None:
        want = tuple(m.shape[i] if s is None else s for i, s in enumerate(shape))
        if m.shape != want:
            raise ShapeError(f"`{name}` must have shape {want}; got shape {m.shape}.")
    return check_finite(name, m)


def check_square(name: str, a: np.ndarray, n: int | None = None) -> np.ndarray:
    """Raise unless `a` is square (and n x n when `n` is given)."""
    if a.shape[0] != a.shape[1] or (n is not None and a.shape[0] != n):
        want = f"({n}, {n})" if n is not None else "square"
        raise ShapeError(f"`{name}` must be {want}; got shape {a.shape}.")
    return a


def _symmetry_error(a: np.ndarray) -> float:
    big = float(np.max(np.abs(a))) if a.size else 0.0
    return float(np.max(np.abs(a - a.T)) / big) if big > 0 else 0.0


def check_symmetric_psd(name: str, a: np.ndarray, tol: float = 1e-10) -> np.ndarray:
    """Raise unless `a` is symmetric positive semidefinite (relative tolerance `tol`); return its symmetric part."""
    s, lam = _sym_eig(name, a, tol)
    if lam.size and lam.min() < -tol * _scale(lam):
        raise ParameterError(f"`{name}` must be positive semidefinite; its smallest eigenvalue is {lam.min():.6g}.")
    return s


def _scale(lam: np.ndarray) -> float:
    # relative to the matrix's own size (so a uniformly tiny weight such as 1e-13 I is still definite)
    big = float(np.max(np.abs(lam))) if lam.size else 0.0
    return big if big > 0 else 1.0


def _sym_eig(name: str, a: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    check_square(name, a)
    if _symmetry_error(a) > tol:
        raise ParameterError(f"`{name}` must be symmetric; max |a - a^T| relative = {_symmetry_error(a):.3g}.")
    s = 0.5 * (a + a.T)
    return s, (np.linalg.eigvalsh(s) if s.size else np.zeros(0))


def check_symmetric_pd(name: str, a: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """Raise unless `a` is symmetric positive definite (smallest eigenvalue > `tol` x the largest); return its symmetric part."""
    s, lam = _sym_eig(name, a, 1e-10)
    if lam.min() <= tol * _scale(lam):
        raise ParameterError(f"`{name}` must be positive definite; its smallest eigenvalue is {lam.min():.6g}.")
    return s
