"""Controllers for the closed-loop simulation: a small protocol, actuator limits and linear state feedback.

In: gains and operating points (numpy, SI), e.g. from :func:`tether_ocp.lqr` or
:func:`tether_ocp.finite_horizon_lq`. Out: controller objects that :func:`tether_ocp.simulate`
runs, either embedded symbolically in the right-hand side (:class:`StateFeedback`,
:class:`TimeVaryingFeedback`: continuous feedback, compiled once) or called at sample times (any
:class:`SampledController`, e.g. :class:`tether_ocp.mpc.LinearMPC`).

Sign convention as python-control's: ``u = u_eq − K (x − x_eq)`` (plus a feedforward ``k(t)`` for
the time-varying law).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import casadi as ca
import numpy as np

from .errors import ParameterError
from .validation import as_vector, check_finite

# The designs these laws are made from (FiniteHorizonLQ, Equilibrium, Trajectory) are read by attribute only,
# so this layer imports none of the layers above it.

__all__ = ["SampledController", "ActuatorLimits", "StateFeedback", "TimeVaryingFeedback"]


@runtime_checkable
class SampledController(Protocol):
    """What :func:`tether_ocp.simulate` needs of a sampled controller: a sample time and ``(t, x) -> u``.

    The returned input (absolute, SI) is held constant until the next sample (zero-order hold).
    """

    sample_time: float

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:  # pragma: no cover - protocol
        ...


@dataclass(frozen=True)
class ActuatorLimits:
    """Bounds on the applied control, ``u_min <= u <= u_max`` (absolute values, SI: rad, N, N m).

    Attributes
    ----------
    u_min, u_max : ndarray, shape (nu,)
        Lower and upper bounds, ``u_min <= u_max`` entrywise.
    """

    u_min: np.ndarray
    u_max: np.ndarray

    def __post_init__(self) -> None:
        lo = as_vector("u_min", np.ravel(np.asarray(self.u_min, dtype=float)), allow_inf=True)
        hi = as_vector("u_max", np.ravel(np.asarray(self.u_max, dtype=float)), allow_inf=True)
        if lo.shape != hi.shape:
            raise ParameterError(f"`u_min` and `u_max` must have the same shape; got {lo.shape} and {hi.shape}.")
        if np.any(lo > hi):
            raise ParameterError(f"`u_min` must be <= `u_max` entrywise; got u_min={lo}, u_max={hi}.")
        object.__setattr__(self, "u_min", lo)
        object.__setattr__(self, "u_max", hi)

    @classmethod
    def symmetric(cls, bound) -> "ActuatorLimits":
        """``-|bound| <= u <= |bound|``; `bound` shape (nu,), SI units."""
        b = np.abs(np.asarray(bound, dtype=float).ravel())
        return cls(-b, b)

    def clip(self, u: np.ndarray) -> np.ndarray:
        """`u` saturated to the limits (numpy)."""
        return np.clip(u, self.u_min, self.u_max)

    def clip_symbolic(self, u):
        """`u` saturated to the limits (CasADi expression)."""
        return ca.fmin(ca.fmax(u, ca.DM(self.u_min)), ca.DM(self.u_max))


@dataclass(frozen=True, eq=False)
class StateFeedback:
    """Linear state feedback ``u = u_eq − K (x − x_eq)`` (python-control's sign), optionally saturated.

    Attributes
    ----------
    K : ndarray, shape (nu, nx)
        Gain in SI units (input unit per state unit).
    x_eq : ndarray, shape (nx,)
        Operating state.
    u_eq : ndarray, shape (nu,)
        Operating input.
    limits : ActuatorLimits or None
        Saturation of the applied input.
    """

    K: np.ndarray
    x_eq: np.ndarray
    u_eq: np.ndarray
    limits: ActuatorLimits | None = None

    def __post_init__(self) -> None:
        K = np.atleast_2d(np.asarray(self.K, dtype=float))
        x_eq = np.asarray(self.x_eq, dtype=float).ravel()
        u_eq = np.asarray(self.u_eq, dtype=float).ravel()
        if K.shape != (u_eq.size, x_eq.size):
            raise ParameterError(f"`K` must have shape ({u_eq.size}, {x_eq.size}) = (nu, nx); got {K.shape}.")
        for name, val in (("K", K), ("x_eq", x_eq), ("u_eq", u_eq)):
            check_finite(name, val)
        if self.limits is not None and self.limits.u_min.shape != u_eq.shape:
            raise ParameterError(f"`limits` must bound {u_eq.size} inputs; got {self.limits.u_min.size}.")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "x_eq", x_eq)
        object.__setattr__(self, "u_eq", u_eq)

    @property
    def gain_shape(self) -> tuple[int, int]:
        """``(nu, nx)``."""
        return self.K.shape

    def commanded(self, x, t: float = 0.0):
        """The unsaturated command at state `x` (numpy or CasADi); `t` is ignored (time-invariant law)."""
        return self.u_eq - self.K @ (x - self.x_eq)

    def symbolic(self, x, t):
        """The unsaturated command as a CasADi expression of the state `x` (and time `t`, unused)."""
        return self.commanded(x)

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        u = self.commanded(np.asarray(x, dtype=float))
        return self.limits.clip(u) if self.limits is not None else u


@dataclass(frozen=True, eq=False)
class TimeVaryingFeedback:
    """``u = u_eq + k(t) − K(t) (x − x_eq)`` on [t_grid[0], t_grid[-1]], then the `hold` law (if any).

    K(t) and k(t) are interpolated linearly between grid points (e.g. the finite-horizon LQ grid:
    :meth:`from_lq`). Embedded symbolically in the right-hand side like :class:`StateFeedback`.
    After the last grid time the law switches to `hold` (e.g. an LQR about the trim at the
    maneuver's target) or keeps the final gain if `hold` is None.

    Attributes
    ----------
    t_grid : ndarray, shape (n_t,)
        Strictly increasing times, s.
    K_grid : ndarray, shape (n_t, nu, nx)
        Gains at the grid times.
    k_grid : ndarray, shape (n_t, nu)
        Feedforward at the grid times (input units).
    x_eq : ndarray, shape (nx,)
    u_eq : ndarray, shape (nu,)
    hold : StateFeedback or None
    limits : ActuatorLimits or None
        Saturation of the applied input (both phases).
    """

    t_grid: np.ndarray
    K_grid: np.ndarray
    k_grid: np.ndarray
    x_eq: np.ndarray
    u_eq: np.ndarray
    hold: StateFeedback | None = None
    limits: ActuatorLimits | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.t_grid, dtype=float).ravel()
        K = np.asarray(self.K_grid, dtype=float)
        k = np.asarray(self.k_grid, dtype=float)
        x_eq, u_eq = np.asarray(self.x_eq, dtype=float).ravel(), np.asarray(self.u_eq, dtype=float).ravel()
        if t.size < 2 or np.any(np.diff(t) <= 0):
            raise ParameterError("`t_grid` must be strictly increasing with at least 2 points.")
        if K.shape != (t.size, u_eq.size, x_eq.size):
            raise ParameterError(f"`K_grid` must have shape {(t.size, u_eq.size, x_eq.size)}; got {K.shape}.")
        if k.shape != (t.size, u_eq.size):
            raise ParameterError(f"`k_grid` must have shape {(t.size, u_eq.size)}; got {k.shape}.")
        for name, val in (("t_grid", t), ("K_grid", K), ("k_grid", k), ("x_eq", x_eq), ("u_eq", u_eq)):
            check_finite(name, val)
        for name, val in (("t_grid", t), ("K_grid", K), ("k_grid", k), ("x_eq", x_eq), ("u_eq", u_eq)):
            object.__setattr__(self, name, val)

    @classmethod
    def from_lq(cls, lq: "FiniteHorizonLQ", eq: "Equilibrium", *, hold: StateFeedback | None = None,
                limits: ActuatorLimits | None = None) -> "TimeVaryingFeedback":
        """The law of a finite-horizon LQ design about the equilibrium `eq`.

        Parameters
        ----------
        lq : FiniteHorizonLQ
            The design (its ``t``, ``K_grid``, ``k_grid``), in deviations from `eq`.
        eq : Equilibrium
            The operating point (``eq.x``, ``eq.u``).
        hold : StateFeedback, optional
            The law after the horizon.
        limits : ActuatorLimits, optional
            Saturation of the applied input.

        Returns
        -------
        TimeVaryingFeedback
        """
        return cls(lq.t, lq.K_grid, lq.k_grid, eq.x, eq.u, hold=hold, limits=limits)

    @classmethod
    def tracking(cls, plan: "Trajectory", K: np.ndarray, x_eq: np.ndarray, u_eq: np.ndarray, *,
                 limits: ActuatorLimits | None = None) -> "TimeVaryingFeedback":
        """Fly a planned trajectory with a gain around it: ``u = u*(t) − K (x − x*(t))``.

        `K` is one gain (nu, nx) or one per sample of the plan (n_t, nu, nx). The plan's input is
        held between its samples as the law's feedforward is interpolated linearly, so give a plan
        sampled finely enough (an OCP plan's nodes with ``u[k]`` held on ``[t_k, t_{k+1})``).

        Parameters
        ----------
        plan : Trajectory
            The nominal ``t``, ``x*`` and ``u*`` (absolute, SI).
        K : ndarray, shape (nu, nx) or (n_t, nu, nx)
        x_eq, u_eq : ndarray
            Operating point the law's deviations are measured from.
        limits : ActuatorLimits, optional

        Returns
        -------
        TimeVaryingFeedback
        """
        K = np.asarray(K, dtype=float)
        n_t = plan.t.size
        if K.shape not in ((plan.nu, plan.nx), (n_t, plan.nu, plan.nx)):
            raise ParameterError(f"`K` must have shape (nu, nx) = ({plan.nu}, {plan.nx}) or (n_t, nu, nx) = "
                                 f"({n_t}, {plan.nu}, {plan.nx}) to fit the plan; got {K.shape}.")
        K_grid = np.repeat(K[None], n_t, axis=0) if K.ndim == 2 else K
        x_eq, u_eq = np.asarray(x_eq, dtype=float), np.asarray(u_eq, dtype=float)
        dx = plan.x - x_eq
        k = plan.u - u_eq + (dx @ K.T if K.ndim == 2 else np.einsum("tij,tj->ti", K_grid, dx))
        return cls(plan.t, K_grid, k, x_eq, u_eq, limits=limits)

    @property
    def gain_shape(self) -> tuple[int, int]:
        """``(nu, nx)``."""
        return self.K_grid.shape[1:]

    def symbolic(self, x, t):
        """The unsaturated command as a CasADi expression of the state `x` and time `t`."""
        nu, nx = self.K_grid.shape[1:]
        Kf = ca.interpolant("K_t", "linear", [self.t_grid], self.K_grid.reshape(self.t_grid.size, -1).ravel())
        kf = ca.interpolant("k_t", "linear", [self.t_grid], self.k_grid.ravel())
        tc = ca.fmin(ca.fmax(t, self.t_grid[0]), self.t_grid[-1])
        K = ca.reshape(Kf(tc), nx, nu).T  # row-major (nu, nx) flattening
        u = self.u_eq + kf(tc) - K @ (x - self.x_eq)
        if self.hold is not None:
            u = ca.if_else(t <= self.t_grid[-1], u, self.hold.commanded(x))
        return u

    def commanded(self, x, t: float = 0.0):
        """The unsaturated command at state `x` and time `t` (numpy)."""
        x = np.asarray(x, dtype=float)
        if self.hold is not None and t > self.t_grid[-1]:
            return self.hold.commanded(x)
        tc = min(max(t, self.t_grid[0]), self.t_grid[-1])
        K = np.array([np.interp(tc, self.t_grid, self.K_grid[:, i, j]) for i in range(self.K_grid.shape[1])
                      for j in range(self.K_grid.shape[2])]).reshape(self.K_grid.shape[1:])
        k = np.array([np.interp(tc, self.t_grid, self.k_grid[:, i]) for i in range(self.k_grid.shape[1])])
        return self.u_eq + k - K @ (x - self.x_eq)

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        u = self.commanded(x, t)
        return self.limits.clip(u) if self.limits is not None else u
