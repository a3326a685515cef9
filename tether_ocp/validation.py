"""Every argument rule of tether_ocp, in one dialect: values in, validated numpy values (or an error) out.

Each check raises :class:`~tether_ocp.errors.ParameterError` (or its subclass :class:`ShapeError`)
naming the argument in backticks, the rule and the offending value, before any work is done, e.g.
"`Q` must be symmetric positive semidefinite; its smallest eigenvalue is -1." Booleans are never
numbers here (``True`` is not 1 kg), strings never arrays, and NaN never a value. Every module of
the package validates its arguments with these functions; none writes its own dialect.

This module imports numpy only (no CasADi), so parameter and result types can use it.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from typing import Any

import numpy as np

from .errors import ParameterError, ShapeError

__all__ = [
    "as_float",
    "as_int",
    "as_bool",
    "as_vector",
    "as_matrix",
    "check_finite",
    "check_square",
    "check_symmetric_psd",
    "check_symmetric_pd",
    "symmetry_error",
    "check_choice",
    "check_bounds",
    "readonly",
    "as_state_space",
]


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def as_float(name: str, v: Any, *, positive: bool = False, nonnegative: bool = False, allow_inf: bool = False,
             unit: str = "") -> float:
    """A real scalar (not a bool, not a string), finite unless `allow_inf`; optionally > 0 or >= 0.

    Parameters
    ----------
    name : str
        The argument's name, quoted in the message (dimensionless).
    v : float
        The value (any unit; checked as a plain number).
    positive, nonnegative : bool
        Require > 0, or >= 0.
    allow_inf : bool
        Accept ±inf.
    unit : str
        The unit quoted in the message (e.g. ``"s"``).

    Returns
    -------
    float
    """
    rule = "a positive" if positive else "a non-negative" if nonnegative else "a"
    what = f"{rule} {'real' if allow_inf else 'finite'} number" + (f" ({unit})" if unit else "")
    if isinstance(v, np.ndarray) and v.ndim == 0:
        v = v[()]
    if not _is_number(v):
        raise ParameterError(f"`{name}` must be {what}; got {v!r} of type {type(v).__name__}.")
    x = float(v)
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise ParameterError(f"`{name}` must be {what}; got {x!r}.")
    if (positive and not x > 0) or (nonnegative and not x >= 0):
        raise ParameterError(f"`{name}` must be {what}; got {x!r}.")
    return x


def as_int(name: str, v: Any, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """An integer (Python or numpy, not a bool), within [`minimum`, `maximum`] when given.

    Parameters
    ----------
    name : str
        The argument's name, quoted in the message (dimensionless).
    v : int
        The value.
    minimum, maximum : int, optional
        Inclusive bounds.

    Returns
    -------
    int
    """
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (numbers.Integral, np.integer)):
        raise ParameterError(f"`{name}` must be an integer{_range(minimum, maximum)}; got {v!r} of type {type(v).__name__}.")
    i = int(v)
    if (minimum is not None and i < minimum) or (maximum is not None and i > maximum):
        raise ParameterError(f"`{name}` must be an integer{_range(minimum, maximum)}; got {i!r}.")
    return i


def _range(lo: int | None, hi: int | None) -> str:
    if lo is not None and hi is not None:
        return f" in {lo}..{hi}"
    if lo is not None:
        return f" >= {lo}"
    if hi is not None:
        return f" <= {hi}"
    return ""


def as_bool(name: str, v: Any) -> bool:
    """A bool (Python or numpy); 0, 1 and strings are refused.

    Parameters
    ----------
    name : str
        The argument's name, quoted in the message (dimensionless).
    v : bool

    Returns
    -------
    bool
    """
    if not isinstance(v, (bool, np.bool_)):
        raise ParameterError(f"`{name}` must be a bool (True or False); got {v!r} of type {type(v).__name__}.")
    return bool(v)


def check_choice(name: str, value: Any, allowed: Iterable[str]) -> str:
    """One of the `allowed` strings (the options' lowercase ``Literal`` values).

    Parameters
    ----------
    name : str
        The argument's name, quoted in the message (dimensionless).
    value : str
    allowed : iterable of str

    Returns
    -------
    str
    """
    allowed = tuple(allowed)
    if not isinstance(value, str) or value not in allowed:
        raise ParameterError(f"`{name}` must be one of {', '.join(repr(a) for a in allowed)}; got {value!r}.")
    return value


def _as_real_array(name: str, a: Any, what: str, complex_ok: bool) -> np.ndarray:
    if isinstance(a, (str, bytes)) or a is None:
        raise ParameterError(f"`{name}` must be {what}; got {a!r}.")
    if np.iscomplexobj(a):
        if not complex_ok:
            raise ParameterError(f"`{name}` must be {what}; got a complex array.")
        if np.any(np.imag(a) != 0):
            raise ParameterError(f"`{name}` must be real; got a complex array with nonzero imaginary parts.")
        a = np.real(a)
    try:
        arr = np.array(a, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"`{name}` must be {what}; got {type(a).__name__}.") from exc
    if np.asarray(a).dtype == bool:
        raise ParameterError(f"`{name}` must be {what}; got a boolean array.")
    return arr


def check_finite(name: str, a: np.ndarray, *, allow_inf: bool = False) -> np.ndarray:
    """Raise if `a` holds NaN (or, unless `allow_inf`, ±inf); return `a`.

    Parameters
    ----------
    name : str
        The argument's name, quoted in the message (dimensionless).
    a : ndarray
        The values (any unit).
    allow_inf : bool
        Accept ±inf (bounds), refusing only NaN.

    Returns
    -------
    ndarray
    """
    bad = np.isnan(a) if allow_inf else ~np.isfinite(a)
    if np.any(bad):
        idx = np.argwhere(bad)[0].tolist()
        if allow_inf:
            raise ParameterError(f"`{name}` must not hold NaN (use ±inf for no bound); got NaN at index {idx}.")
        raise ParameterError(f"`{name}` must be finite; got NaN or inf at index {idx}.")
    return a


def as_vector(name: str, v: Any, n: int | None = None, *, allow_inf: bool = False, broadcast: bool = False,
              complex_ok: bool = True) -> np.ndarray:
    """A 1-D float array of length `n` (any length if None); a scalar is broadcast when `broadcast`.

    Parameters
    ----------
    name : str
        The argument's name, quoted in the message (dimensionless).
    v : array_like
        The values (any unit).
    n : int, optional
        Required length.
    allow_inf : bool
        Accept ±inf (bounds).
    broadcast : bool
        A scalar becomes a vector of length `n`.
    complex_ok : bool
        Accept complex input with zero imaginary parts.

    Returns
    -------
    ndarray, shape (n,)
    """
    want = f"shape ({n},)" if n is not None else "1-D"
    a = _as_real_array(name, v, f"a real array of {want}", complex_ok)
    if a.ndim == 0 and broadcast and n is not None:
        a = np.full(n, float(a))
    if a.ndim != 1 or (n is not None and a.shape != (n,)):
        raise ShapeError(f"`{name}` must have {want}; got shape {a.shape}.")
    return check_finite(name, a, allow_inf=allow_inf)


def as_matrix(name: str, a: Any, shape: tuple[int | None, int | None] | None = None, *, complex_ok: bool = True) -> np.ndarray:
    """A finite 2-D float array, optionally of a given shape (None = any size along that axis).

    A scalar becomes a 1 x 1 matrix.

    Parameters
    ----------
    name : str
        The argument's name, quoted in the message (dimensionless).
    a : array_like
        The values (any unit).
    shape : (int or None, int or None), optional
        Required shape.
    complex_ok : bool
        False refuses complex input even with zero imaginary parts (where numpy would only warn
        and drop them).

    Returns
    -------
    ndarray
    """
    m = _as_real_array(name, a, "a real 2-D array", complex_ok)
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
    """Raise unless `a` is square (and n x n when `n` is given); return `a`.

    Parameters
    ----------
    name : str
        The argument's name, quoted in the message (dimensionless).
    a : ndarray
        A 2-D array (any unit).
    n : int, optional
        Required size.

    Returns
    -------
    ndarray
    """
    if a.shape[0] != a.shape[1] or (n is not None and a.shape[0] != n):
        want = f"({n}, {n})" if n is not None else "square"
        raise ShapeError(f"`{name}` must be {want}; got shape {a.shape}.")
    return a


def symmetry_error(a: np.ndarray) -> float:
    """max |a - aᵀ| relative to max |a| (0 for a zero matrix).

    Parameters
    ----------
    a : ndarray
        A square array (any unit).

    Returns
    -------
    float
    """
    big = float(np.max(np.abs(a))) if a.size else 0.0
    return float(np.max(np.abs(a - a.T)) / big) if big > 0 else 0.0


def _scale(lam: np.ndarray) -> float:
    # relative to the matrix's own size (so a uniformly tiny weight such as 1e-13 I is still definite)
    big = float(np.max(np.abs(lam))) if lam.size else 0.0
    return big if big > 0 else 1.0


def _sym_eig(name: str, a: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    check_square(name, a)
    if symmetry_error(a) > tol:
        raise ParameterError(f"`{name}` must be symmetric; max |a - a^T| relative = {symmetry_error(a):.3g}.")
    s = 0.5 * (a + a.T)
    return s, (np.linalg.eigvalsh(s) if s.size else np.zeros(0))


def check_symmetric_psd(name: str, a: np.ndarray, tol: float = 1e-10) -> np.ndarray:
    """Raise unless `a` is symmetric positive semidefinite; return its symmetric part.

    Parameters
    ----------
    name : str
        The argument's name, quoted in the message (dimensionless).
    a : ndarray
        A square array (any unit).
    tol : float
        Relative tolerance of the symmetry and of the smallest eigenvalue (dimensionless).

    Returns
    -------
    ndarray
    """
    s, lam = _sym_eig(name, a, tol)
    if lam.size and lam.min() < -tol * _scale(lam):
        raise ParameterError(f"`{name}` must be positive semidefinite; its smallest eigenvalue is {lam.min():.6g}.")
    return s


def check_symmetric_pd(name: str, a: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """Raise unless `a` is symmetric positive definite (smallest eigenvalue > `tol` x the largest); return its symmetric part.

    Parameters
    ----------
    name : str
        The argument's name, quoted in the message (dimensionless).
    a : ndarray
        A square array (any unit).
    tol : float
        Relative definiteness margin (dimensionless).

    Returns
    -------
    ndarray
    """
    s, lam = _sym_eig(name, a, 1e-10)
    if lam.min() <= tol * _scale(lam):
        raise ParameterError(f"`{name}` must be positive definite; its smallest eigenvalue is {lam.min():.6g}.")
    return s


def check_bounds(lo_name: str, lo: Any, hi_name: str, hi: Any, n: int, *, inside: tuple[str, np.ndarray] | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Bounds ``lo <= hi`` of length `n` (None = unbounded, ±inf allowed, NaN refused, scalars broadcast).

    Parameters
    ----------
    lo_name, hi_name : str
        The two arguments' names (dimensionless).
    lo, hi : array_like or None
        The bounds (the unit of the bounded quantity).
    n : int
        Their length.
    inside : (str, ndarray), optional
        A named value that must lie within the bounds too (e.g. the operating point).

    Returns
    -------
    (ndarray, ndarray)
    """
    lo = np.full(n, -np.inf) if lo is None else as_vector(lo_name, lo, n, allow_inf=True, broadcast=True)
    hi = np.full(n, np.inf) if hi is None else as_vector(hi_name, hi, n, allow_inf=True, broadcast=True)
    if np.any(lo == np.inf) or np.any(hi == -np.inf):
        raise ParameterError(f"`{lo_name}` may not be +inf and `{hi_name}` may not be -inf.")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise ParameterError(f"`{lo_name}` must be <= `{hi_name}` entrywise; got {lo[i]:.6g} > {hi[i]:.6g} at index {i}.")
    if inside is not None:
        eq_name, eq = inside
        bad = np.flatnonzero((eq < lo) | (eq > hi))
        if bad.size:
            i = int(bad[0])
            raise ParameterError(
                f"`{eq_name}` must lie within [`{lo_name}`, `{hi_name}`]; got {eq[i]:.6g} outside "
                f"[{lo[i]:.6g}, {hi[i]:.6g}] at index {i} (bounds are on absolute values, not deviations)."
            )
    return lo, hi


def readonly(a: Any) -> np.ndarray:
    """A read-only float copy of `a` (for the arrays that frozen results hold).

    Parameters
    ----------
    a : array_like
        The values (any unit).

    Returns
    -------
    ndarray
    """
    out = np.array(a, dtype=float)
    out.flags.writeable = False
    return out


def as_state_space(A: Any, B: Any, *, a_name: str = "A", b_name: str = "B") -> tuple[np.ndarray, np.ndarray]:
    """The matrices ``(A, B)`` of ``ẋ = A x + B u``: A finite and square (n x n), B finite n x m.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (1/s).
    B : array_like, shape (n, m) or (n,)
        Input matrix (state unit / (s · input unit)); a single input may be given as a length-n
        vector (it becomes n x 1).
    a_name, b_name : str
        Names of the two arguments in error messages (dimensionless).

    Returns
    -------
    tuple of ndarray
        ``(A, B)`` as float arrays.
    """
    A = check_square(a_name, as_matrix(a_name, A))
    n = A.shape[0]
    if np.ndim(B) == 1 and np.shape(B)[0] == n:
        B = np.reshape(B, (n, 1))
    return A, as_matrix(b_name, B, (n, None))
