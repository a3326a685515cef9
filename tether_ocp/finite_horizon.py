"""Finite-horizon LQ terminal and tracking control: the Riccati differential equation (paper Eqs. 16, 20–23).

In: a linear model ``ẋ = A x + B u`` in deviation coordinates, weights ``Q, R``, a terminal weight
``S_f`` and target ``z_f``, a horizon ``[t0, t_f]`` and an optional reference ``z_r`` (none, a
constant vector or a function of time). Out: a frozen :class:`FiniteHorizonLQ` holding the optimal
time-varying law ``u = −K(t) x + k(t)``, the Riccati solution ``S(t), s(t), c(t)`` on a grid and at
any time of the horizon, the optimal cost ``J*(x0)`` and the optimal linear trajectory.

Problem (Eq. 16; Eq. 20 is ``z_r = 0``)::

    J = ½ (x_f − z_f)ᵀ S_f (x_f − z_f) + ½ ∫_{t0}^{t_f} [(x − z_r)ᵀ Q (x − z_r) + uᵀ R u] dt.

Derivation and sign convention. With ``G = B R⁻¹ Bᵀ`` and the Hamiltonian
``H = ½(x − z_r)ᵀQ(x − z_r) + ½uᵀRu + λᵀ(Ax + Bu)`` the necessary conditions are ``u = −R⁻¹Bᵀλ``,
``ẋ = Ax − Gλ`` (Eq. 21a), ``λ̇ = −Aᵀλ − Q(x − z_r)`` (Eq. 21b, printed for ``z_r = 0``) and
``λ(t_f) = S_f (x_f − z_f)``. This module splits the co-state as ``λ = S x − s``, which gives

    −Ṡ = AᵀS + SA − SGS + Q,                 S(t_f) = S_f          (Eq. 22)
    −ṡ = (A − GS)ᵀ s + Q z_r,                 s(t_f) = S_f z_f      (Eq. 23 for z_r = 0)
    −ċ = z_rᵀ Q z_r − sᵀ G s,                 c(t_f) = z_fᵀ S_f z_f
    u  = −R⁻¹Bᵀ(S x − s) = −K x + k,          K = R⁻¹BᵀS,  k = R⁻¹Bᵀ s
    J*(x, t) = ½ xᵀ S x − sᵀ x + ½ c.

The paper's boundary condition ``s(t_f) = S_f z_f`` (Eq. 23) holds only for the split ``λ = S x − s``:
with ``λ = S x + s`` the terminal condition ``λ(t_f) = S_f x_f − S_f z_f`` forces
``s(t_f) = −S_f z_f``. The text after Eq. 21 prints the initial co-state as
``λ0 = S(t0) x0 + s(t0)``; that sign contradicts Eq. 23 and is a misprint; the consistent one is
``λ0 = S(t0) x0 − s(t0)``. (Eq. 23's differential equation is homogeneous for ``z_r = 0`` and is the
same under either sign, so only the boundary condition decides.)

Methods: ``"exact"`` (the exact flow map of the Riccati equation from grid point to grid point: the
Davison–Maki step with the Hamiltonian exponential, or for stiff problems on long steps the scattering
form with doubling, chosen automatically; exact between grid points) and ``"ode"`` (Radau on
the vectorized equation; small models, a cross-check); ``"auto"`` is ``"exact"``, which applies to
every problem accepted. The kernel is :mod:`tether_ocp._riccati_flow`, where the methods are
described; this module holds the API and the argument validation (:mod:`tether_ocp.validation`).
Reference: A. E. Bryson and Y.-C. Ho, *Applied Optimal Control*, 1975, Sec. 5.2 (the ``S, s`` split).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, Union

import numpy as np
from numpy.typing import ArrayLike

from ._riccati_flow import finite_grid_report, solve_riccati_flow
from .errors import ParameterError, ShapeError
from .trajectory import Trajectory
from .validation import (as_float, as_matrix, as_vector, check_choice, check_finite, check_square, check_symmetric_pd,
                         check_symmetric_psd, readonly)

__all__ = ["FiniteHorizonLQ", "finite_horizon_lq", "PolynomialTrackingLQ", "polynomial_tracking_lq"]

Reference = Union[None, ArrayLike, Callable[[float], ArrayLike]]
Method = Literal["auto", "exact", "ode"]
_METHODS = ("auto", "exact", "ode")
_DEFAULT_INTERVALS = 200  # default grid: horizon / 200


# ---------------------------------------------------------------- result
@dataclass(frozen=True)
class FiniteHorizonLQ:
    """The optimal finite-horizon LQ law ``u = −K(t) x + k(t)`` and its Riccati solution.

    Attributes
    ----------
    t : ndarray, shape (n_t,)
        Ascending grid on ``[t0, t_f]`` (s); ``t[0] = t0``, ``t[-1] = t_f``.
    S_grid : ndarray, shape (n_t, n, n)
        ``S(t)`` on the grid (symmetric PSD).
    s_grid : ndarray, shape (n_t, n)
        ``s(t)`` on the grid (co-state split ``λ = S x − s``).
    c_grid : ndarray, shape (n_t,)
        The scalar ``c(t)`` of the optimal cost-to-go ``½xᵀSx − sᵀx + ½c``.
    K_grid : ndarray, shape (n_t, m, n)
        Feedback gain ``K(t) = R⁻¹BᵀS(t)``.
    k_grid : ndarray, shape (n_t, m)
        Feedforward ``k(t) = R⁻¹Bᵀs(t)``.
    method : {"exact", "ode"}
        The method used (``"auto"`` resolved).
    success : bool
        False if the backward integration stopped early (grid values after the failure are NaN).
    message : str
        Solver report.
    A, B, Q, R, S_f, z_f, t0, t_f, z_r
        The (validated) problem data; ``z_r`` is None, an ndarray (n,) or the callable.
    """

    t: np.ndarray
    S_grid: np.ndarray
    s_grid: np.ndarray
    c_grid: np.ndarray
    K_grid: np.ndarray
    k_grid: np.ndarray
    method: Literal["exact", "ode"]
    success: bool
    message: str
    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    S_f: np.ndarray
    z_f: np.ndarray
    t0: float
    t_f: float
    z_r: np.ndarray | Callable[[float], ArrayLike] | None
    _dense: Callable[[float], tuple[np.ndarray, np.ndarray, float]] = field(repr=False, compare=False)
    _trajectory: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] = field(repr=False, compare=False)

    def __repr__(self) -> str:
        n, m = self.B.shape
        return (f"FiniteHorizonLQ(method={self.method!r}, n={n}, m={m}, t0={self.t0:g}, t_f={self.t_f:g}, "
                f"n_t={len(self.t)}, success={self.success})")

    # -- dense evaluation
    def _times(self, t: ArrayLike) -> np.ndarray:
        ts = np.asarray(t, dtype=float)
        slack = 1e-12 * (self.t_f - self.t0)
        if ts.size and (not np.all(np.isfinite(ts)) or ts.min() < self.t0 - slack or ts.max() > self.t_f + slack):
            got = f"t = {float(ts):g}" if ts.ndim == 0 else f"times from {ts.min():g} to {ts.max():g}"
            raise ParameterError(f"`t` must lie in the horizon [t0, t_f] = [{self.t0:g}, {self.t_f:g}] s; got {got}.")
        return np.clip(ts, self.t0, self.t_f)

    def _map(self, t: ArrayLike, pick: Callable[[np.ndarray, np.ndarray, float], np.ndarray]) -> np.ndarray:
        ts = self._times(t)
        out = [pick(*self._dense(float(ti))) for ti in ts.ravel()]
        return out[0] if ts.ndim == 0 else np.stack(out).reshape(ts.shape + out[0].shape)

    def S(self, t: ArrayLike) -> np.ndarray:
        """Riccati matrix ``S(t)``, shape (n, n) (or (n_t, n, n) for an array of times).

        Parameters
        ----------
        t : float or array_like
            Time or times in ``[t0, t_f]`` (s).
        """
        return self._map(t, lambda S, s, c: S)

    def s(self, t: ArrayLike) -> np.ndarray:
        """Riccati vector ``s(t)``, shape (n,) (or (n_t, n)).

        Parameters
        ----------
        t : float or array_like
            Time or times in ``[t0, t_f]`` (s).
        """
        return self._map(t, lambda S, s, c: s)

    def c(self, t: ArrayLike) -> np.ndarray:
        """Scalar ``c(t)`` of the cost-to-go (0-d array, or (n_t,)).

        Parameters
        ----------
        t : float or array_like
            Time or times in ``[t0, t_f]`` (s).
        """
        return self._map(t, lambda S, s, c: np.asarray(c))

    def gain(self, t: ArrayLike) -> np.ndarray:
        """Feedback gain ``K(t) = R⁻¹BᵀS(t)``, shape (m, n) (or (n_t, m, n)).

        Parameters
        ----------
        t : float or array_like
            Time or times in ``[t0, t_f]`` (s).
        """
        return self._map(t, lambda S, s, c: np.linalg.solve(self.R, self.B.T @ S))

    def feedforward(self, t: ArrayLike) -> np.ndarray:
        """Feedforward ``k(t) = R⁻¹Bᵀs(t)``, shape (m,) (or (n_t, m)); the law is ``u = −K x + k``.

        Parameters
        ----------
        t : float or array_like
            Time or times in ``[t0, t_f]`` (s).
        """
        return self._map(t, lambda S, s, c: np.linalg.solve(self.R, self.B.T @ s))

    def cost(self, x0: ArrayLike) -> float:
        """Optimal cost ``J* = ½x0ᵀS(t0)x0 − s(t0)ᵀx0 + ½c(t0)`` from the deviation ``x0`` (n,) at ``t0``.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Initial deviation at ``t0`` (SI units of the states).
        """
        x0 = as_vector("x0", x0, self.A.shape[0])
        return float(0.5 * x0 @ self.S_grid[0] @ x0 - self.s_grid[0] @ x0 + 0.5 * self.c_grid[0])

    def simulate_linear(self, x0: ArrayLike, t: ArrayLike | None = None) -> Trajectory:
        """Optimal trajectory of the linear model from ``x(t0) = x0`` under ``u = −K(t)x + k(t)``.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Initial deviation at ``t0`` (SI units of the states).
        t : array_like, shape (n_t,), optional
            Ascending output times in ``[t0, t_f]`` (s); default the grid :attr:`t`.

        Returns
        -------
        Trajectory
            ``t`` the output times (s), ``x`` (n_t, n) the deviation states and ``u`` (n_t, m) the
            optimal controls at them, named ``"x_0", …`` and ``"u_0", …`` (units unknown here).

        Notes
        -----
        The exact method with constant ``z_r`` steps the exact closed-loop transition
        ``x̃(t_b) = [I + G_δ S̃(t_b)]⁻¹ A_δ x̃(t_a)`` between output times; otherwise Radau
        integrates the closed loop (relative tolerance 1e-10).
        """
        n, m = self.B.shape
        x0 = as_vector("x0", x0, n)
        ts = self.t if t is None else self._times(np.atleast_1d(t))
        if ts.ndim != 1 or np.any(np.diff(ts) < 0):
            raise ParameterError(f"`t` must be a 1-D ascending array of times; got shape {ts.shape}.")
        xs, us = self._trajectory(ts, x0)
        ok = bool(np.all(np.isfinite(xs)))
        return Trajectory(t=ts, x=xs, u=us, state_names=tuple(f"x_{i}" for i in range(n)),
                          input_names=tuple(f"u_{j}" for j in range(m)), success=ok,
                          message="" if ok else "the closed-loop integration stopped early (NaN after it)",
                          info={"kind": "finite-horizon LQ, linear model", "method": self.method})


# ---------------------------------------------------------------- argument checks
def _validate(A, B, Q, R, S_f, z_f, t0, t_f, method, grid_step):
    """Every rule of :func:`finite_horizon_lq` but the reference's, in order; the validated values."""
    A = check_square("A", as_matrix("A", A))
    n = A.shape[0]
    if np.ndim(B) == 1 and len(B) == n:  # a single input may be given as a vector
        B = np.reshape(B, (n, 1))
    B = as_matrix("B", B, (n, None))
    m = B.shape[1]
    Q = check_symmetric_psd("Q", check_square("Q", as_matrix("Q", Q), n))
    R = check_symmetric_pd("R", check_square("R", as_matrix("R", R), m))
    S_f = check_symmetric_psd("S_f", check_square("S_f", as_matrix("S_f", S_f), n))
    z_f = as_vector("z_f", z_f, n)
    t0, t_f = as_float("t0", t0, unit="s"), as_float("t_f", t_f, unit="s")
    if not t_f > t0:
        raise ParameterError(f"`t_f` must be greater than `t0` (horizon > 0); got t_f = {t_f:g}, t0 = {t0:g}.")
    grid_step = (t_f - t0) / _DEFAULT_INTERVALS if grid_step is None else grid_step
    grid_step = as_float("grid_step", grid_step, positive=True, unit="s")
    return A, B, Q, R, S_f, z_f, t0, t_f, check_choice("method", method, _METHODS), grid_step


def _reference(z_r: Reference, n: int, t0: float, t_f: float) -> np.ndarray | Callable[[float], np.ndarray] | None:
    """The validated reference: None (also for z_r = 0), an (n,) array, or a float-returning callable."""
    if z_r is None:
        return None
    if not callable(z_r):
        z = as_vector("z_r", z_r, n)
        return None if not np.any(z) else z

    def ref(t: float) -> np.ndarray:
        return np.asarray(z_r(t), dtype=float)

    for t in (t0, t_f):
        try:
            z = ref(t)
        except Exception as exc:  # a user function may raise anything; re-raise with the argument's name
            raise ParameterError(f"`z_r` must be callable as z_r(t) -> (n,) array; calling it at t = {t:g} raised {exc!r}.") from exc
        if z.shape != (n,):
            raise ShapeError(f"`z_r(t)` must return shape ({n},); got shape {z.shape} at t = {t:g}.")
        check_finite("z_r(t)", z)
    return ref



# ---------------------------------------------------------------- public entry point
def finite_horizon_lq(
    A: ArrayLike,
    B: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    *,
    S_f: ArrayLike,
    z_f: ArrayLike,
    t_f: float,
    z_r: Reference = None,
    t0: float = 0.0,
    method: Method = "auto",
    grid_step: float | None = None,
) -> FiniteHorizonLQ:
    """Solve the finite-horizon LQ terminal/tracking problem (paper Eq. 16) by the Riccati equation.

    Minimizes ``J = ½(x_f − z_f)ᵀS_f(x_f − z_f) + ½∫[(x − z_r)ᵀQ(x − z_r) + uᵀRu] dt`` subject to
    ``ẋ = A x + B u`` on ``[t0, t_f]``; the optimum is ``u = −K(t)x + k(t)`` with the co-state
    split ``λ = S x − s`` (the only sign consistent with the paper's ``s(t_f) = S_f z_f``; see
    the module docstring).

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (1/s) of the deviation dynamics.
    B : array_like, shape (n, m)
        Input matrix (SI units).
    Q : array_like, shape (n, n)
        Symmetric positive semidefinite state weight (SI units).
    R : array_like, shape (m, m)
        Symmetric positive definite input weight (SI units).
    S_f : array_like, shape (n, n)
        Symmetric positive semidefinite terminal weight (SI units).
    z_f : array_like, shape (n,)
        Desired deviation state at ``t_f`` (SI units of the states).
    t_f : float
        Final time (s); must exceed ``t0``.
    z_r : None, array_like (n,) or callable ``t -> (n,)``, optional
        Reference deviation state during the maneuver (SI units of the states; None = 0, Eq. 20).
    t0 : float, default 0.0
        Initial time (s).
    method : {"auto", "exact", "ode"}, default "auto"
        ``"exact"``: the exact flow map of the Riccati equation (the Davison–Maki step with the
        Hamiltonian exponential; the scattering form with doubling for stiff problems on long steps),
        step by step along the grid. ``"ode"``: Radau on the
        vectorized Riccati equation (small models; a cross-check). ``"auto"``: ``"exact"``.
    grid_step : float, optional
        Spacing (s) of the stored grid, laid backward from ``t_f`` (the first interval may be
        shorter); default ``(t_f − t0)/200``. Values between grid points are exact (``"exact"``)
        or the Radau dense output (``"ode"``).

    Returns
    -------
    FiniteHorizonLQ
        Gains, Riccati solution, cost and trajectory helpers.

    Raises
    ------
    ShapeError, ParameterError
        On wrong shapes, non-finite values, ``Q``/``S_f`` not symmetric PSD, ``R`` not symmetric
        PD, ``t_f ≤ t0``, a bad ``grid_step`` or ``method``, a ``z_r`` of the wrong shape.

    Examples
    --------
    >>> lq = finite_horizon_lq([[0.0]], [[1.0]], [[1.0]], [[1.0]], S_f=[[0.0]], z_f=[0.0], t_f=50.0)
    >>> round(float(lq.gain(0.0)[0, 0]), 12)
    1.0
    """
    A, B, Q, R, S_f, z_f, t0, t_f, method, grid_step = _validate(A, B, Q, R, S_f, z_f, t0, t_f, method, grid_step)
    n = A.shape[0]
    z_ref = _reference(z_r, n, t0, t_f)
    horizon = t_f - t0

    # -- grid in backward time τ = t_f − t: 0, h, 2h, ..., horizon
    n_int = max(1, math.ceil(horizon / grid_step - 1e-9))
    tau = np.minimum(np.arange(n_int + 1) * grid_step, horizon)
    tau[-1] = horizon
    tau = np.unique(tau)

    G = B @ np.linalg.solve(R, B.T)
    G = 0.5 * (G + G.T)
    used = "ode" if method == "ode" else "exact"
    grid, dense, trajectory, ok, msg = solve_riccati_flow(used, A, B, Q, R, G, S_f, z_f, z_ref, t0, t_f, tau)

    grid = grid[::-1]  # ascending time
    S_grid = np.array([g[0] for g in grid])
    s_grid = np.array([g[1] for g in grid])
    c_grid = np.array([g[2] for g in grid])
    RiB = np.linalg.solve(R, B.T)
    t_grid = (t_f - tau)[::-1]
    t_grid[0], t_grid[-1] = t0, t_f
    K_grid, k_grid = np.einsum("mi,tij->tmj", RiB, S_grid), s_grid @ RiB.T
    ok, msg = finite_grid_report(t_grid, dict(S=S_grid, s=s_grid, c=c_grid, K=K_grid, k=k_grid), A, B, t_f, ok, msg)
    return FiniteHorizonLQ(
        t=readonly(t_grid), S_grid=readonly(S_grid), s_grid=readonly(s_grid), c_grid=readonly(c_grid),
        K_grid=readonly(K_grid), k_grid=readonly(k_grid), method=used, success=ok, message=msg,
        A=readonly(A), B=readonly(B), Q=readonly(Q), R=readonly(R), S_f=readonly(S_f), z_f=readonly(z_f),
        t0=t0, t_f=t_f,
        z_r=z_ref,
        _dense=dense,
        _trajectory=trajectory,
    )


@dataclass(frozen=True, eq=False)
class PolynomialTrackingLQ:
    """The tracking law for a polynomial reference, on the original state: ``u = −K(t) x + k(t)``.

    Attributes
    ----------
    t : ndarray, shape (n_t,)
        Ascending grid on ``[t0, t_f]`` (s).
    K_grid : ndarray, shape (n_t, m, n)
        Feedback gain on the original state (SI units).
    k_grid : ndarray, shape (n_t, m)
        Feedforward including the reference: ``k(t) = k_aug(t) − K_w(t) w(t)`` (SI units of the inputs).
    augmented : FiniteHorizonLQ
        The LQ problem on the state augmented with the reference generator ``w = (1, τ, …, τ^d)``.
    n : int
        Number of original states (the first ``n`` of the augmented state).
    """

    t: np.ndarray
    K_grid: np.ndarray
    k_grid: np.ndarray
    augmented: FiniteHorizonLQ
    n: int

    def cost(self, x0: ArrayLike) -> float:
        """Optimal cost from the initial deviation `x0`.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Initial deviation of the original state at ``t0`` (SI units of the states).
        """
        w0 = np.zeros(self.augmented.A.shape[0] - self.n)
        w0[0] = 1.0
        return self.augmented.cost(np.concatenate([as_vector("x0", x0, self.n), w0]))

    @property
    def method(self) -> str:
        """The method of the augmented solve (``"exact"``)."""
        return self.augmented.method

    @property
    def success(self) -> bool:
        """Whether the augmented solve succeeded."""
        return self.augmented.success

    @property
    def message(self) -> str:
        """The augmented solve's report."""
        return self.augmented.message


def polynomial_tracking_lq(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, *, S_f: ArrayLike, z_f: ArrayLike, t_f: float,
                           z_r_coeffs: ArrayLike, t0: float = 0.0, grid_step: float | None = None) -> PolynomialTrackingLQ:
    """Finite-horizon LQ with a polynomial reference ``z_r(t) = Σ_i c_i τ^i``, τ = (t − t0)/(t_f − t0), solved exactly.

    The reference is generated by ``w = (1, τ, …, τ^d)`` with ``ẇ_i = (i / (t_f − t0)) w_{i−1}``; the
    problem on ``(x, w)`` has constant matrices, so the exact (matrix-exponential) method of
    :func:`finite_horizon_lq` applies instead of integrating ``s(t)`` for a callable reference.

    Parameters
    ----------
    A : array_like, shape (n, n)
        The deviation dynamics' state matrix (1/s), as in :func:`finite_horizon_lq`.
    B : array_like, shape (n, m)
        Its input matrix (SI units).
    Q : array_like, shape (n, n)
        The state weight (SI units, symmetric PSD), applied to ``x − z_r``.
    R : array_like, shape (m, m)
        The input weight (SI units, symmetric PD).
    S_f : array_like, shape (n, n)
        The terminal weight (SI units, symmetric PSD).
    z_f : array_like, shape (n,)
        The target deviation at ``t_f`` (SI units of the states).
    t_f : float
        The final time (s), > ``t0``.
    z_r_coeffs : array_like, shape (d + 1, n)
        Row i is the vector coefficient c_i of τ^i (SI units of the states; e.g. a smoothstep:
        c_2 = 3 z_f, c_3 = −2 z_f).
    t0 : float, default 0.0
        Initial time (s).
    grid_step : float, optional
        Spacing of the stored grid (s); default ``(t_f − t0)/200``.

    Returns
    -------
    PolynomialTrackingLQ
        The law on the original state and the augmented solution.

    Raises
    ------
    ShapeError, ParameterError
        As :func:`finite_horizon_lq`, and for ``z_r_coeffs`` of the wrong shape or not finite.
    """
    A_, B_, Q_, R_, S_f_, z_f_, t0, t_f, _, grid_step = _validate(A, B, Q, R, S_f, z_f, t0, t_f, "exact", grid_step)
    n = A_.shape[0]
    C = as_matrix("z_r_coeffs", z_r_coeffs)
    if C.shape[1] != n or C.shape[0] < 1:
        raise ShapeError(f"`z_r_coeffs` must have shape (d + 1, {n}); got {C.shape}.")
    horizon = t_f - t0
    d1 = C.shape[0]
    Aw = np.zeros((d1, d1))
    for i in range(1, d1):
        Aw[i, i - 1] = i / horizon
    Ct = C.T  # (n, d+1): z_r = Ct @ w
    Qx = np.block([[Q_, -Q_ @ Ct], [-(Q_ @ Ct).T, Ct.T @ Q_ @ Ct]])
    Qx = 0.5 * (Qx + Qx.T)
    Ax = np.block([[A_, np.zeros((n, d1))], [np.zeros((d1, n)), Aw]])
    Bx = np.vstack([B_, np.zeros((d1, B_.shape[1]))])
    Sfx = np.zeros((n + d1, n + d1))
    Sfx[:n, :n] = S_f_
    zfx = np.concatenate([z_f_, np.zeros(d1)])
    aug = finite_horizon_lq(Ax, Bx, Qx, R_, S_f=Sfx, z_f=zfx, t_f=t_f, t0=t0, grid_step=grid_step)
    tau = (aug.t - t0) / horizon
    W = tau[:, None] ** np.arange(d1)[None, :]
    K = aug.K_grid[:, :, :n]
    k = aug.k_grid - np.einsum("tmi,ti->tm", aug.K_grid[:, :, n:], W)
    return PolynomialTrackingLQ(t=aug.t, K_grid=K, k_grid=k, augmented=aug, n=n)
