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

Methods. ``"exact"`` propagates the Riccati solution of the system augmented by a constant state,
``x̃ = (x, 1)``, ``S̃ = [[S, −s], [−sᵀ, c]]`` (so S, s and c come out of one matrix equation), with
the exact flow map of the Riccati equation over a step ``δ`` (``τ = t_f − t``)::

    S̃(τ + δ) = Q_δ + A_δᵀ S̃(τ) [I + G_δ S̃(τ)]⁻¹ A_δ,

where ``(A_δ, G_δ, Q_δ)`` is the scattering form of the Hamiltonian matrix exponential over ``δ``,
built from ``e^{Hδ/2^k}`` on a short substep and ``k`` exact doublings (see :func:`_scattering`).
Only bounded, PSD quantities are combined, so it is stable for any horizon and any stiffness,
needs no algebraic Riccati solution (unstabilizable modes are fine), and is exact between grid
points too (dense output by one more flow map). A callable ``z_r`` keeps the exact ``S(t)`` and
integrates ``s, c`` backward with Radau (costly: one flow-map evaluation per right-hand side).
The classical alternative ``S = S∞ + Δ`` about the stabilizing algebraic solution was tried and
dropped: when weakly controlled slow modes make ``‖S∞‖ ≫ ‖S(t)‖`` (orbital-rate modes under
aerodynamic control), the residual floor of the computed ``S∞`` (≈ ε‖S∞‖²‖G‖) drives an error of
order ``τ·residual`` (6e-7 relative at τ = 10 s on the 66-state stand-in of ``bench/riccati.py``, against 5e-13 here).
``"ode"`` integrates the vectorized augmented Riccati equation backward with Radau (analytic
Jacobian, rtol 1e-10), symmetrized; its Jacobian has ``(n+1)⁴`` entries, so it is meant for small
models and as a cross-check. ``"auto"`` is ``"exact"``, which applies to every problem accepted.

References: A. E. Bryson and Y.-C. Ho, *Applied Optimal Control*, 1975, Sec. 5.2 (tracking, the
``S, s`` split); E. K.-W. Chu, H.-Y. Fan, W.-W. Lin, "A structure-preserving doubling algorithm for
continuous-time algebraic Riccati equations", Linear Algebra Appl. 396, 2005 (the doubling
formulas); N. J. Higham, SIAM J. Matrix Anal. Appl. 26(4), 2005 (Padé degree for expm).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Literal, Union

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from ._checks import as_matrix, check_finite, check_square, check_symmetric_pd, check_symmetric_psd
from .errors import ParameterError, ShapeError

__all__ = ["FiniteHorizonLQ", "finite_horizon_lq", "PolynomialTrackingLQ", "polynomial_tracking_lq"]

Reference = Union[None, ArrayLike, Callable[[float], ArrayLike]]
Method = Literal["auto", "exact", "ode"]
_METHODS = ("auto", "exact", "ode")
_RTOL = 1e-10  # Radau tolerance of the "ode" method and of the callable-z_r co-state integration
_DEFAULT_INTERVALS = 200  # default grid: horizon / 200


# ---------------------------------------------------------------- result
@dataclass(frozen=True)
class FiniteHorizonLQ:
    """The optimal finite-horizon LQ law ``u = −K(t) x + k(t)`` and its Riccati solution.

    Attributes
    ----------
    t : ndarray, shape (n_t,)
        Ascending grid on ``[t0, t_f]`` [s]; ``t[0] = t0``, ``t[-1] = t_f``.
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
    _trajectory: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] | None = field(repr=False, compare=False)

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
        """Riccati matrix ``S(t)``, shape (n, n) (or (n_t, n, n) for an array of times)."""
        return self._map(t, lambda S, s, c: S)

    def s(self, t: ArrayLike) -> np.ndarray:
        """Riccati vector ``s(t)``, shape (n,) (or (n_t, n))."""
        return self._map(t, lambda S, s, c: s)

    def c(self, t: ArrayLike) -> np.ndarray:
        """Scalar ``c(t)`` of the cost-to-go (0-d array, or (n_t,))."""
        return self._map(t, lambda S, s, c: np.asarray(c))

    def gain(self, t: ArrayLike) -> np.ndarray:
        """Feedback gain ``K(t) = R⁻¹BᵀS(t)``, shape (m, n) (or (n_t, m, n))."""
        return self._map(t, lambda S, s, c: np.linalg.solve(self.R, self.B.T @ S))

    def feedforward(self, t: ArrayLike) -> np.ndarray:
        """Feedforward ``k(t) = R⁻¹Bᵀs(t)``, shape (m,) (or (n_t, m)); the law is ``u = −K x + k``."""
        return self._map(t, lambda S, s, c: np.linalg.solve(self.R, self.B.T @ s))

    def cost(self, x0: ArrayLike) -> float:
        """Optimal cost ``J* = ½x0ᵀS(t0)x0 − s(t0)ᵀx0 + ½c(t0)`` from the deviation ``x0`` (n,) at ``t0``."""
        x0 = _vector("x0", x0, self.A.shape[0])
        return float(0.5 * x0 @ self.S_grid[0] @ x0 - self.s_grid[0] @ x0 + 0.5 * self.c_grid[0])

    def simulate_linear(self, x0: ArrayLike, t: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Optimal trajectory of the linear model from ``x(t0) = x0`` under ``u = −K(t)x + k(t)``.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Initial deviation at ``t0``.
        t : array_like, shape (n_t,), optional
            Ascending output times in ``[t0, t_f]`` [s]; default the grid :attr:`t`.

        Returns
        -------
        x : ndarray, shape (n_t, n)
            States at ``t``.
        u : ndarray, shape (n_t, m)
            Optimal controls at ``t``.

        Notes
        -----
        The exact method with constant ``z_r`` steps the exact closed-loop transition
        ``x̃(t_b) = [I + G_δ S̃(t_b)]⁻¹ A_δ x̃(t_a)`` between output times; otherwise Radau
        integrates the closed loop (relative tolerance 1e-10).
        """
        n = self.A.shape[0]
        x0 = _vector("x0", x0, n)
        ts = self.t if t is None else self._times(np.atleast_1d(t))
        if ts.ndim != 1 or np.any(np.diff(ts) < 0):
            raise ParameterError(f"`t` must be a 1-D ascending array of times; got shape {ts.shape}.")
        if self._trajectory is not None:
            return self._trajectory(ts, x0)
        G = self.B @ np.linalg.solve(self.R, self.B.T)

        def dense(ti: float):
            return self._dense(min(max(ti, self.t0), self.t_f))

        def rhs(ti, x):
            S, s, _ = dense(ti)
            return self.A @ x - G @ (S @ x - s)

        def jac(ti, x):
            return self.A - G @ dense(ti)[0]

        xs = np.repeat(x0[None], len(ts), 0)
        if ts[-1] > self.t0:
            scale = max(1.0, float(np.max(np.abs(x0))), float(np.max(np.abs(self.z_f))))
            sol = solve_ivp(rhs, (self.t0, float(ts[-1])), x0, method="Radau", t_eval=ts, jac=jac,
                            rtol=_RTOL, atol=1e-13 * scale)
            xs = _pad(sol.y.T, len(ts))
        u = []
        for ti, xi in zip(ts, xs):
            S, s, _ = dense(float(ti))
            u.append(-np.linalg.solve(self.R, self.B.T @ (S @ xi - s)))
        return xs, np.array(u)


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


# ---------------------------------------------------------------- argument checks
def _vector(name: str, v: ArrayLike, n: int) -> np.ndarray:
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"`{name}` must be a real vector of shape ({n},); got {type(v).__name__}.") from exc
    if a.shape != (n,):
        raise ShapeError(f"`{name}` must have shape ({n},); got shape {a.shape}.")
    return check_finite(name, a)


def _time(name: str, v: float) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"`{name}` must be a real number [s]; got {v!r}.") from exc
    if not math.isfinite(x):
        raise ParameterError(f"`{name}` must be finite; got {x}.")
    return x


def _reference(z_r: Reference, n: int, t0: float, t_f: float) -> np.ndarray | Callable[[float], np.ndarray] | None:
    if z_r is None:
        return None
    if not callable(z_r):
        z = _vector("z_r", z_r, n)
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


# ---------------------------------------------------------------- exact method: helpers
_PADE9 = (17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0, 2162160.0, 110880.0, 3960.0, 90.0, 1.0)


def _expm_small(X: np.ndarray) -> np.ndarray:
    """``e^X`` by the [9/9] Padé approximant, accurate to roundoff for ‖X‖₁ ≤ 2.1 (Higham 2005, θ₉).

    numpy-only on purpose: on small matrices ``scipy.linalg.expm`` can be 100× slower when numpy's
    and scipy's bundled OpenBLAS thread pools contend for the cores.
    """
    b = _PADE9
    I = np.eye(len(X))
    X2 = X @ X
    X4 = X2 @ X2
    X6 = X4 @ X2
    X8 = X4 @ X4
    U = X @ (b[9] * X8 + b[7] * X6 + b[5] * X4 + b[3] * X2 + b[1] * I)
    V = b[8] * X8 + b[6] * X6 + b[4] * X4 + b[2] * X2 + b[0] * I
    return np.linalg.solve(V - U, V + U)


def _scattering(A: np.ndarray, G: np.ndarray, Q: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The exact flow map of ``dS/dτ = AᵀS + SA − SGS + Q`` over ``δ`` as a triple ``(A_δ, G_δ, Q_δ)``.

    ``S(τ + δ) = Q_δ + A_δᵀ S(τ) [I + G_δ S(τ)]⁻¹ A_δ``, with ``G_δ, Q_δ`` symmetric PSD. The triple
    is the scattering form of the Hamiltonian two-point problem on ``[0, δ]``: with ``x(0)`` and
    ``λ(δ)`` given, ``x(δ) = A_δ x(0) − G_δ λ(δ)`` and ``λ(0) = Q_δ x(0) + A_δᵀ λ(δ)``. It comes
    from ``e^{Hδ/2^k}`` (``H = [[A, −G], [−Q, −Aᵀ]]`` of 1-norm ≤ 1 after scaling) and ``k`` exact
    doublings (the Redheffer star product of the map with itself, as in the structure-preserving
    doubling algorithm)::

        A₂ = A (I + GQ)⁻¹ A,   G₂ = G + A (I + GQ)⁻¹ G Aᵀ,   Q₂ = Q + Aᵀ Q (I + GQ)⁻¹ A,

    which only combine bounded, PSD quantities: no growing exponential is ever formed, so any
    ``δ`` and any stiffness are fine. ``G`` and ``Q`` are balanced (``S → γS``) for the first step.
    """
    N = A.shape[0]
    gq, gg = float(np.max(np.abs(Q))), float(np.max(np.abs(G)))
    gamma = math.sqrt(gg / gq) if gq > 0 and gg > 0 else 1.0
    H = np.block([[A, -G / gamma], [-Q * gamma, -A.T]])
    k = max(0, math.ceil(math.log2(max(np.linalg.norm(H, 1) * delta, 1e-300))))
    P = _expm_small(H * (delta / 2.0**k))
    P22_inv = np.linalg.inv(P[N:, N:])  # ≈ I: the substep is short
    Ad, Gd, Qd = P22_inv.T, -P[:N, N:] @ P22_inv, -P22_inv @ P[N:, :N]
    Gd, Qd = 0.5 * (Gd + Gd.T), 0.5 * (Qd + Qd.T)
    eye = np.eye(N)
    for _ in range(k):
        M = eye + Gd @ Qd
        X = np.linalg.solve(M, Ad)
        Y = np.linalg.solve(M, Gd)
        Gd, Qd, Ad = Gd + Ad @ Y @ Ad.T, Qd + Ad.T @ Qd @ X, Ad @ X
        Gd, Qd = 0.5 * (Gd + Gd.T), 0.5 * (Qd + Qd.T)
    return Ad, Gd * gamma, Qd / gamma


def _flow(S: np.ndarray, Ad: np.ndarray, Gd: np.ndarray, Qd: np.ndarray) -> np.ndarray:
    """Apply the flow map: ``Q_δ + A_δᵀ S (I + G_δ S)⁻¹ A_δ`` (``S`` symmetric), symmetrized."""
    Y = np.linalg.solve(np.eye(len(S)) + S @ Gd, S)  # = (I + S G)⁻¹ S = S (I + G S)⁻¹
    out = Qd + Ad.T @ Y @ Ad
    return 0.5 * (out + out.T)


def _augment(A, G, Q, z_r, S_f, z_f):
    """Augmented data for ``x̃ = (x, 1)``: ``Ã, G̃, Q̃, S̃_f`` with ``S̃ = [[S, −s], [−sᵀ, c]]``."""
    n = A.shape[0]
    At, Gt = np.zeros((n + 1, n + 1)), np.zeros((n + 1, n + 1))
    At[:n, :n], Gt[:n, :n] = A, G
    return At, Gt, _affine_quadratic(Q, z_r), _affine_quadratic(S_f, z_f)


def _affine_quadratic(P: np.ndarray, z: np.ndarray | None) -> np.ndarray:
    """``[[P, −Pz], [−zᵀP, zᵀPz]]`` so that ``x̃ᵀ(·)x̃ = (x − z)ᵀP(x − z)``."""
    n = P.shape[0]
    z = np.zeros(n) if z is None else z
    out = np.empty((n + 1, n + 1))
    out[:n, :n], out[:n, n], out[n, :n], out[n, n] = P, -P @ z, -P @ z, z @ P @ z
    return out


def _split(St: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    n = St.shape[0] - 1
    return St[:n, :n].copy(), -St[:n, n].copy(), float(St[n, n])


# ---------------------------------------------------------------- exact method
def _exact(A, B, Q, R, G, S_f, z_f, z_r, t0, t_f, tau):
    n = A.shape[0]
    z_const = z_r if isinstance(z_r, np.ndarray) else None
    At, Gt, Qt, Sft = _augment(A, G, Q, z_const, S_f, z_f)
    quantum = 4.0 * float(np.spacing(max(abs(t0), abs(t_f), tau[-1])))  # times are known to ~1 ulp

    @lru_cache(maxsize=256)
    def flow_map_q(steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _scattering(At, Gt, Qt, steps * quantum)

    def flow_map(delta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return flow_map_q(round(delta / quantum))

    St_grid = [Sft]
    for j in range(1, len(tau)):
        St_grid.append(_flow(St_grid[-1], *flow_map(float(tau[j] - tau[j - 1]))))

    @lru_cache(maxsize=32)  # Radau re-evaluates the same stage times during its Newton iterations
    def dense_aug(t: float) -> np.ndarray:
        ta = t_f - t
        j = max(0, int(np.searchsorted(tau, ta, side="right")) - 1)
        delta = ta - tau[j]
        return St_grid[j] if round(delta / quantum) == 0 else _flow(St_grid[j], *flow_map(float(delta)))

    if z_r is None or z_const is not None:
        def dense(t: float):
            return _split(dense_aug(t))

        RiBt = np.linalg.solve(R, np.hstack([B.T, np.zeros((B.shape[1], 1))]))  # R⁻¹B̃ᵀ

        def trajectory(ts: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            # exact closed-loop transition t_a → t_b of x̃ = (x, 1): x̃_b = [I + G_δ S̃(t_b)]⁻¹ A_δ x̃_a
            xs, us, x, t_prev = [], [], np.append(x0, 1.0), t0
            for tb in map(float, ts):
                St = dense_aug(tb)
                if tb > t_prev:
                    Ad, Gd, _ = flow_map(tb - t_prev)
                    x = np.linalg.solve(np.eye(n + 1) + Gd @ St, Ad @ x)
                    x[n] = 1.0
                xs.append(x[:n].copy())
                us.append(-RiBt @ St @ x)
                t_prev = tb
            return np.array(xs), np.array(us)

        grid = [_split(St) for St in St_grid]
        return grid, dense, trajectory, True, "exact Riccati flow map (Hamiltonian scattering form with doubling)"

    # callable z_r: exact S(t); s and c backward with Radau, y = (s, c), τ = t_f − t
    def rhs(ta, y):
        S = dense_aug(t_f - ta)[:n, :n]
        z = z_r(t_f - ta)
        s = y[:n]
        return np.append((A - G @ S).T @ s + Q @ z, z @ Q @ z - s @ G @ s)

    def jac(ta, y):
        S = dense_aug(t_f - ta)[:n, :n]
        J = np.zeros((n + 1, n + 1))
        J[:n, :n], J[n, :n] = (A - G @ S).T, -2.0 * (G @ y[:n])
        return J

    y0 = np.append(S_f @ z_f, z_f @ S_f @ z_f)
    scale = max(1.0, float(np.max(np.abs(y0))))
    sol = solve_ivp(rhs, (0.0, tau[-1]), y0, method="Radau", t_eval=tau, jac=jac, dense_output=True,
                    rtol=_RTOL, atol=1e-13 * scale)
    Y = _pad(sol.y.T, len(tau))
    grid = [(St[:n, :n].copy(), y[:n], float(y[n])) for St, y in zip(St_grid, Y)]

    def dense_cb(t: float):
        y = sol.sol(t_f - t)
        return dense_aug(t)[:n, :n], y[:n], float(y[n])

    return grid, dense_cb, None, bool(sol.success), "exact S(t); s(t), c(t) by Radau: " + sol.message


def _pad(Y: np.ndarray, n_t: int) -> np.ndarray:
    if len(Y) == n_t:
        return Y
    return np.vstack([Y, np.full((n_t - len(Y), Y.shape[1]), np.nan)])


# ---------------------------------------------------------------- ODE method
def _ode(A, G, Q, S_f, z_f, z_r, t0, t_f, tau):
    n = A.shape[0]
    N = n + 1
    z_const = z_r if isinstance(z_r, np.ndarray) else None
    At, Gt, Qt, Sft = _augment(A, G, Q, z_const, S_f, z_f)

    def Qt_at(ta: float) -> np.ndarray:
        return Qt if not callable(z_r) else _affine_quadratic(Q, z_r(t_f - ta))

    def rhs(ta, y):  # dS̃/dτ = ÃᵀS̃ + S̃Ã − S̃G̃S̃ + Q̃
        S = y.reshape(N, N)
        S = 0.5 * (S + S.T)
        return (At.T @ S + S @ At - S @ Gt @ S + Qt_at(ta)).ravel()

    eye = np.eye(N)

    def jac(ta, y):  # d(rhs) = FᵀdS + dS F, F = Ã − G̃S̃; row-major vec(X Y Z) = (X ⊗ Zᵀ) vec(Y)
        S = y.reshape(N, N)
        FT = (At - Gt @ (0.5 * (S + S.T))).T
        if N <= 20:
            return np.kron(FT, eye) + np.kron(eye, FT)
        return (sp.kron(FT, eye) + sp.kron(eye, FT)).tocsc()

    scale = max(1.0, float(np.max(np.abs(Sft))), float(np.max(np.abs(Qt))))
    sol = solve_ivp(rhs, (0.0, tau[-1]), Sft.ravel(), method="Radau", t_eval=tau, jac=jac, dense_output=True,
                    rtol=_RTOL, atol=1e-13 * scale)
    Y = _pad(sol.y.T, len(tau))
    grid = []
    for y in Y:
        S = y.reshape(N, N)
        grid.append(_split(0.5 * (S + S.T)))

    def dense(t: float):
        S = sol.sol(t_f - t).reshape(N, N)
        return _split(0.5 * (S + S.T))

    return grid, dense, None, bool(sol.success), "Radau on the augmented Riccati equation: " + sol.message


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
        State matrix [1/s] of the deviation dynamics.
    B : array_like, shape (n, m)
        Input matrix.
    Q : array_like, shape (n, n)
        Symmetric positive semidefinite state weight.
    R : array_like, shape (m, m)
        Symmetric positive definite input weight.
    S_f : array_like, shape (n, n)
        Symmetric positive semidefinite terminal weight.
    z_f : array_like, shape (n,)
        Desired deviation state at ``t_f``.
    t_f : float
        Final time [s]; must exceed ``t0``.
    z_r : None, array_like (n,) or callable ``t -> (n,)``, optional
        Reference deviation state during the maneuver (None = 0, Eq. 20).
    t0 : float, default 0.0
        Initial time [s].
    method : {"auto", "exact", "ode"}, default "auto"
        ``"exact"``: the exact flow map of the Riccati equation (Hamiltonian exponential in
        scattering form with doubling), step by step along the grid. ``"ode"``: Radau on the
        vectorized Riccati equation (small models; a cross-check). ``"auto"``: ``"exact"``.
    grid_step : float, optional
        Spacing [s] of the stored grid, laid backward from ``t_f`` (the first interval may be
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
    # -- validate
    A = check_square("A", as_matrix("A", A))
    n = A.shape[0]
    if np.ndim(B) == 1 and len(B) == n:  # a single input may be given as a vector
        B = np.reshape(B, (n, 1))
    B = as_matrix("B", B, (n, None))
    m = B.shape[1]
    Q = check_symmetric_psd("Q", check_square("Q", as_matrix("Q", Q), n))
    R = check_symmetric_pd("R", check_square("R", as_matrix("R", R), m))
    S_f = check_symmetric_psd("S_f", check_square("S_f", as_matrix("S_f", S_f), n))
    z_f = _vector("z_f", z_f, n)
    t0, t_f = _time("t0", t0), _time("t_f", t_f)
    if not t_f > t0:
        raise ParameterError(f"`t_f` must be greater than `t0` (horizon > 0); got t_f = {t_f:g}, t0 = {t0:g}.")
    horizon = t_f - t0
    if grid_step is None:
        grid_step = horizon / _DEFAULT_INTERVALS
    grid_step = _time("grid_step", grid_step)
    if not grid_step > 0:
        raise ParameterError(f"`grid_step` must be positive [s]; got {grid_step:g}.")
    if method not in _METHODS:
        raise ParameterError(f"`method` must be one of {_METHODS}; got {method!r}.")
    z_ref = _reference(z_r, n, t0, t_f)

    # -- grid in backward time τ = t_f − t: 0, h, 2h, ..., horizon
    n_int = max(1, math.ceil(horizon / grid_step - 1e-9))
    tau = np.minimum(np.arange(n_int + 1) * grid_step, horizon)
    tau[-1] = horizon
    tau = np.unique(tau)

    G = B @ np.linalg.solve(R, B.T)
    G = 0.5 * (G + G.T)
    if method in ("auto", "exact"):
        used = "exact"
        grid, dense, trajectory, ok, msg = _exact(A, B, Q, R, G, S_f, z_f, z_ref, t0, t_f, tau)
    else:
        used = "ode"
        grid, dense, trajectory, ok, msg = _ode(A, G, Q, S_f, z_f, z_ref, t0, t_f, tau)

    grid = grid[::-1]  # ascending time
    S_grid = np.array([g[0] for g in grid])
    s_grid = np.array([g[1] for g in grid])
    c_grid = np.array([g[2] for g in grid])
    RiB = np.linalg.solve(R, B.T)
    t_grid = (t_f - tau)[::-1]
    t_grid[0], t_grid[-1] = t0, t_f
    return FiniteHorizonLQ(
        t=_readonly(t_grid),
        S_grid=_readonly(S_grid),
        s_grid=_readonly(s_grid),
        c_grid=_readonly(c_grid),
        K_grid=_readonly(np.einsum("mi,tij->tmj", RiB, S_grid)),
        k_grid=_readonly(s_grid @ RiB.T),
        method=used,
        success=ok,
        message=msg,
        A=_readonly(A), B=_readonly(B), Q=_readonly(Q), R=_readonly(R), S_f=_readonly(S_f), z_f=_readonly(z_f),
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
    t : ndarray (n_t,)
    K_grid : ndarray (n_t, m, n)
    k_grid : ndarray (n_t, m)
        Feedforward including the reference: ``k(t) = k_aug(t) − K_w(t) w(t)``.
    augmented : FiniteHorizonLQ
        The LQ problem on the state augmented with the reference generator ``w = (1, τ, …, τ^d)``.
    """

    t: np.ndarray
    K_grid: np.ndarray
    k_grid: np.ndarray
    augmented: FiniteHorizonLQ
    n: int

    def cost(self, x0: ArrayLike) -> float:
        """Optimal cost from the initial deviation `x0`."""
        w0 = np.zeros(self.augmented.A.shape[0] - self.n)
        w0[0] = 1.0
        return self.augmented.cost(np.concatenate([np.asarray(x0, dtype=float).ravel(), w0]))

    @property
    def method(self) -> str:
        return self.augmented.method

    @property
    def success(self) -> bool:
        return self.augmented.success

    @property
    def message(self) -> str:
        return self.augmented.message


def polynomial_tracking_lq(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, *, S_f: ArrayLike, z_f: ArrayLike, t_f: float,
                           z_r_coeffs: ArrayLike, t0: float = 0.0, grid_step: float | None = None) -> PolynomialTrackingLQ:
    """Finite-horizon LQ with a polynomial reference ``z_r(t) = Σ_i c_i τ^i``, τ = (t − t0)/(t_f − t0), solved exactly.

    The reference is generated by ``w = (1, τ, …, τ^d)`` with ``ẇ_i = (i / (t_f − t0)) w_{i−1}``; the
    problem on ``(x, w)`` has constant matrices, so the exact (matrix-exponential) method of
    :func:`finite_horizon_lq` applies instead of integrating ``s(t)`` for a callable reference.

    Parameters
    ----------
    A, B, Q, R, S_f, z_f, t_f, t0, grid_step
        As in :func:`finite_horizon_lq`.
    z_r_coeffs : array_like, shape (d + 1, n)
        Row i is the vector coefficient c_i of τ^i (e.g. a smoothstep: c_2 = 3 z_f, c_3 = −2 z_f).
    """
    A_ = np.asarray(A, dtype=float)
    n = A_.shape[0]
    C = np.asarray(z_r_coeffs, dtype=float)
    if C.ndim != 2 or C.shape[1] != n or C.shape[0] < 1:
        raise ShapeError(f"`z_r_coeffs` must have shape (d + 1, {n}); got {C.shape}.")
    horizon = float(t_f) - float(t0)
    if not horizon > 0:
        raise ParameterError(f"`t_f` must exceed `t0`; got t0={t0!r}, t_f={t_f!r}.")
    d1 = C.shape[0]
    Aw = np.zeros((d1, d1))
    for i in range(1, d1):
        Aw[i, i - 1] = i / horizon
    Q_ = np.asarray(Q, dtype=float)
    Ct = C.T  # (n, d+1): z_r = Ct @ w
    Qx = np.block([[Q_, -Q_ @ Ct], [-(Q_ @ Ct).T, Ct.T @ Q_ @ Ct]])
    Qx = 0.5 * (Qx + Qx.T)
    Ax = np.block([[A_, np.zeros((n, d1))], [np.zeros((d1, n)), Aw]])
    Bx = np.vstack([np.asarray(B, dtype=float), np.zeros((d1, np.asarray(B).shape[1]))])
    Sfx = np.zeros((n + d1, n + d1))
    Sfx[:n, :n] = np.asarray(S_f, dtype=float)
    zfx = np.concatenate([np.asarray(z_f, dtype=float).ravel(), np.zeros(d1)])
    aug = finite_horizon_lq(Ax, Bx, Qx, R, S_f=Sfx, z_f=zfx, t_f=t_f, t0=t0, grid_step=grid_step)
    tau = (aug.t - t0) / horizon
    W = tau[:, None] ** np.arange(d1)[None, :]
    K = aug.K_grid[:, :, :n]
    k = aug.k_grid - np.einsum("tmi,ti->tm", aug.K_grid[:, :, n:], W)
    return PolynomialTrackingLQ(t=aug.t, K_grid=K, k_grid=k, augmented=aug, n=n)
