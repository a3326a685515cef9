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

Methods. ``"exact"`` (time-invariant data; ``z_r`` constant or absent) writes the Riccati solution of
the system augmented by a constant state, ``S̃ = [[S, −s], [−sᵀ, c]]``, as
``S̃(τ) = S̃∞(τ) + Δ(τ)`` around the stabilizing algebraic solution (``τ = t_f − t``). With
``F = Ã − G̃ S̃∞`` (stable up to the constant mode), ``E(τ) = e^{Fτ}`` and the Gramian
``W(τ) = ∫_0^τ e^{Fρ} G̃ e^{Fᵀρ} dρ`` the deviation obeys the closed form

    Δ(τ) = E(τ)ᵀ Δ(0) [I + W(τ) Δ(0)]⁻¹ E(τ),

applied step by step along the grid (the exact flow map of the Riccati equation over one step).
Only decaying exponentials appear, so it is stable for any horizon and any stiffness;
``E``, ``W`` come from a Van Loan matrix exponential on a short substep and exact doubling.
A callable ``z_r`` keeps the exact ``S(t)`` and integrates ``s, c`` backward with Radau.
``"ode"`` integrates the vectorized augmented Riccati equation backward with Radau (analytic
Jacobian), symmetrized; it needs no algebraic solution but costs ``O(n⁶)`` per Jacobian
factorization, so it is meant for small models and as a cross-check. ``"auto"`` uses ``"exact"``
when a stabilizing algebraic solution exists and ``"ode"`` otherwise.

References: A. E. Bryson and Y.-C. Ho, *Applied Optimal Control*, 1975, Sec. 5.2 (tracking, the
``S, s`` split); C. F. Van Loan, IEEE TAC 23(3), 1978 (integrals of matrix exponentials).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Literal, Union

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from ._checks import as_matrix, check_finite, check_square, check_symmetric_pd, check_symmetric_psd
from .errors import ControlDesignError, ParameterError, ShapeError

__all__ = ["FiniteHorizonLQ", "finite_horizon_lq"]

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

    # -- dense evaluation
    def _times(self, t: ArrayLike) -> np.ndarray:
        ts = np.asarray(t, dtype=float)
        slack = 1e-12 * (self.t_f - self.t0)
        if not np.all(np.isfinite(ts)) or np.any(ts < self.t0 - slack) or np.any(ts > self.t_f + slack):
            raise ParameterError(
                f"`t` must lie in the horizon [t0, t_f] = [{self.t0:g}, {self.t_f:g}] s; got "
                f"{ts.min() if ts.size else ts!r}..{ts.max() if ts.size else ts!r}."
            )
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
        ``[I + W Δ(t_b)]⁻¹ E`` between output times; otherwise Radau integrates the closed loop
        (relative tolerance 1e-10).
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


def _transition(F: np.ndarray, G: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """``E = e^{Fδ}`` and ``W = ∫_0^δ e^{Fρ} G e^{Fᵀρ} dρ``: Van Loan on ``δ/2^k``, then exact doubling.

    The substep makes the Van Loan block ``[[−F, G], [0, Fᵀ]] δ/2^k`` of 1-norm ≤ 1; the doubling
    ``W(2h) = W(h) + E(h) W(h) E(h)ᵀ``, ``E(2h) = E(h)²`` only adds PSD terms and never forms the
    growing ``e^{−Fδ}``.
    """
    n = F.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:], M[n:, n:] = -F, G, F.T
    k = max(0, math.ceil(math.log2(max(np.linalg.norm(M, 1) * delta, 1e-300))))
    X = _expm_small(M * (delta / 2.0**k))
    E = X[n:, n:].T
    W = E @ X[:n, n:]
    for _ in range(k):
        W = W + E @ W @ E.T
        E = E @ E
    return E, 0.5 * (W + W.T)


def _flow(D: np.ndarray, E: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Exact Riccati flow map over one step: ``Eᵀ D (I + W D)⁻¹ E`` (``D`` symmetric), symmetrized."""
    Y = np.linalg.solve(np.eye(len(D)) + D @ W, D)  # = (I + D W)⁻¹ D = D (I + W D)⁻¹
    out = E.T @ Y @ E
    return 0.5 * (out + out.T)


def _stabilizing_care(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, G: np.ndarray) -> np.ndarray | None:
    """Stabilizing solution of ``AᵀS + SA − SGS + Q = 0`` refined by Newton–Kleinman steps, or None."""
    try:
        S = scipy.linalg.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(S)):
        return None
    S = 0.5 * (S + S.T)

    def residual(X):
        return float(np.max(np.abs(A.T @ X + X @ A - X @ G @ X + Q)))

    res = residual(S)
    for _ in range(3):  # Kleinman: (A − GS)ᵀX + X(A − GS) = −(Q + SGS)
        Acl = A - G @ S
        if np.max(np.linalg.eigvals(Acl).real) >= 0:
            return None
        X = scipy.linalg.solve_continuous_lyapunov(Acl.T, -(Q + S @ G @ S))
        X = 0.5 * (X + X.T)
        r = residual(X)
        if not r < res:
            break
        S, res = X, r
    if np.max(np.linalg.eigvals(A - G @ S).real) >= 0:
        return None
    return S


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
def _exact(A, B, Q, R, G, S_inf, S_f, z_f, z_r, t0, t_f, tau):
    n = A.shape[0]
    z_const = z_r if isinstance(z_r, np.ndarray) else None
    # reference solution S̃∞(τ) = [[S∞, −s∞], [−s∞ᵀ, ρτ]] of the augmented Riccati equation
    F0 = A - G @ S_inf
    s_inf = np.zeros(n) if z_const is None else np.linalg.solve(-F0.T, Q @ z_const)
    rho = (0.0 if z_const is None else float(z_const @ Q @ z_const)) - float(s_inf @ G @ s_inf)
    At, Gt, _, Sft = _augment(A, G, Q, z_const, S_f, z_f)
    F = np.zeros((n + 1, n + 1))
    F[:n, :n], F[:n, n] = F0, G @ s_inf

    def ref(tau_: float) -> np.ndarray:
        out = np.zeros((n + 1, n + 1))
        out[:n, :n], out[:n, n], out[n, :n], out[n, n] = S_inf, -s_inf, -s_inf, rho * tau_
        return out

    quantum = 4.0 * float(np.spacing(max(abs(t0), abs(t_f), tau[-1])))  # times are known to ~1 ulp

    @lru_cache(maxsize=256)
    def trans_q(steps: int) -> tuple[np.ndarray, np.ndarray]:
        return _transition(F, Gt, steps * quantum)

    def trans(delta: float) -> tuple[np.ndarray, np.ndarray]:
        return trans_q(round(delta / quantum))

    D = [Sft - ref(0.0)]
    for j in range(1, len(tau)):
        D.append(_flow(D[-1], *trans(float(tau[j] - tau[j - 1]))))
    D = np.array(D)

    @lru_cache(maxsize=32)  # Radau re-evaluates the same stage times during its Newton iterations
    def dense_aug(t: float) -> np.ndarray:
        ta = t_f - t
        j = max(0, int(np.searchsorted(tau, ta, side="right")) - 1)
        delta = ta - tau[j]
        Dj = D[j] if round(delta / quantum) == 0 else _flow(D[j], *trans(float(delta)))
        return ref(ta) + Dj

    if z_r is None or z_const is not None:
        def dense(t: float):
            return _split(dense_aug(t))

        RiBt = np.linalg.solve(R, np.hstack([B.T, np.zeros((B.shape[1], 1))]))  # R⁻¹B̃ᵀ

        def trajectory(ts: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            # exact closed-loop transition t_a → t_b of x̃ = (x, 1): [I + W Δ(t_b)]⁻¹ E
            xs, us, x, t_prev = [], [], np.append(x0, 1.0), t0
            for tb in map(float, ts):
                St = dense_aug(tb)
                if tb > t_prev:
                    E, W = trans(tb - t_prev)
                    x = np.linalg.solve(np.eye(n + 1) + W @ (St - ref(t_f - tb)), E @ x)
                    x[n] = 1.0
                xs.append(x[:n].copy())
                us.append(-RiBt @ St @ x)
                t_prev = tb
            return np.array(xs), np.array(us)

        grid = [_split(ref(ta) + Dj) for ta, Dj in zip(tau, D)]
        return grid, dense, trajectory, True, "exact Riccati flow map about the stabilizing algebraic solution"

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
    grid = [(ref(ta)[:n, :n] + Dj[:n, :n], y[:n], float(y[n])) for ta, Dj, y in zip(tau, D, Y)]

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
        ``"exact"``: closed-form flow map about the stabilizing algebraic Riccati solution (needs
        one; raises :class:`ControlDesignError` otherwise). ``"ode"``: Radau on the vectorized
        Riccati equation (small models). ``"auto"``: ``"exact"`` when it applies.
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
        PD, ``t_f ≤ t0``, a bad ``grid_step`` or ``method``.
    ControlDesignError
        ``method="exact"`` without a stabilizing algebraic Riccati solution.

    Examples
    --------
    >>> lq = finite_horizon_lq([[0.0]], [[1.0]], [[1.0]], [[1.0]], S_f=[[0.0]], z_f=[0.0], t_f=50.0)
    >>> round(float(lq.gain(0.0)[0, 0]), 12)
    1.0
    """
    # -- validate
    A = check_square("A", as_matrix("A", A))
    n = A.shape[0]
    B = np.asarray(B, dtype=float) if not isinstance(B, np.ndarray) else B
    if np.ndim(B) == 1 and np.shape(B)[0] == n:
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
    S_inf = None if method == "ode" else _stabilizing_care(A, B, Q, R, G)
    if method == "exact" and S_inf is None:
        raise ControlDesignError(
            "`method`='exact' needs the stabilizing solution of the algebraic Riccati equation, which "
            "does not exist for these (A, B, Q, R) (an unstabilizable mode or an undetectable mode on "
            "the imaginary axis); use method='ode'."
        )
    if S_inf is not None:
        used = "exact"
        grid, dense, trajectory, ok, msg = _exact(A, B, Q, R, G, S_inf, S_f, z_f, z_ref, t0, t_f, tau)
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
        t=t_grid,
        S_grid=S_grid,
        s_grid=s_grid,
        c_grid=c_grid,
        K_grid=np.einsum("mi,tij->tmj", RiB, S_grid),
        k_grid=s_grid @ RiB.T,
        method=used,
        success=ok,
        message=msg,
        A=A, B=B, Q=Q, R=R, S_f=S_f, z_f=z_f, t0=t0, t_f=t_f,
        z_r=z_ref,
        _dense=dense,
        _trajectory=trajectory,
    )
