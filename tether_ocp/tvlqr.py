"""Time-varying LQR along a planned trajectory: fly an OCP plan (or any recorded run) on the nonlinear model.

In: a :class:`~tether_ocp.model.TetherModel`, a plan (a :class:`~tether_ocp.trajectory.Trajectory` with
``t``, ``x*``, ``u*``, absolute SI values, e.g. :attr:`tether_ocp.ocp.OCPResult.trajectory`), weights
``Q, R`` and a terminal weight ``S_f``. Out: a :class:`TVLQRFeedback`, a
:class:`~tether_ocp.feedback.TimeVaryingFeedback` that :func:`tether_ocp.simulate` integrates
continuously (the law is embedded in the right-hand side, compiled once), with
``u = u*(t) − K(t) (x − x*(t))``, ``K(t) = R⁻¹ B(t)ᵀ S(t)``, optionally saturated.

Steps. (1) The reference between the plan's samples: ``"integrate"`` (default) integrates the model
from every sample ``x*_k`` under the plan's own control over ``[t_k, t_{k+1}]`` (CVODES, tight
tolerances) and stores the states and their exact slopes ``f(x*, u*, t)`` on a sub-grid of at most
`max_step` seconds; ``x*(t)`` is the cubic Hermite interpolant of that (error O(h⁴) inside each
interval; at a sample the reference may jump by the plan's own defect; with ``plan_law``, the closed-loop
law that made the plan, each sample is integrated under that law and u* is its output: no jump). ``"linear"``
interpolates the plan's states linearly. (2) The exact CasADi Jacobians ``A(t) = ∂f/∂x``, ``B(t) = ∂f/∂u`` at
``(x*(t), u*(t), t)`` (time-varying models included). (3) The Riccati differential equation
``−Ṡ = AᵀS + SA − S B R⁻¹ Bᵀ S + Q``, ``S(t_f) = S_f``, backward: ``"frozen"`` (default) steps
the exact flow map of :func:`tether_ocp.finite_horizon_lq` (its kernel, Hamiltonian scattering form
with doubling: any stiffness, e.g. the large terminal gains near ``t_f``) over every sub-interval with
``A, B`` frozen at its midpoint (second order in the sub-step); ``"ode"`` integrates the vectorised
equation with Radau (scipy, exact Jacobian) interval by interval with ``A(t), B(t)`` evaluated at the
Hermite reference at every stage: the cross-check, 10-25x slower (one CasADi call per stage). On the
last 200 s of maneuver 1 the two agree to about 1e-3 of ``sqrt(S_ii S_jj)`` at the default 1 s sub-step.

The plan's input. ``u_hold="zoh"`` (default) holds ``u*[k]`` on ``[t_k, t_{k+1})``, as an OCP with
piecewise-constant controls does (an OCP result's trajectory repeats its last control row);
``"linear"`` interpolates the samples linearly, for a plan sampled densely from a continuous law (a
recorded closed loop, or an OCP whose control inside an interval varies with the state, e.g. a
pre-stabilising inner gain ``u = u_eq − K₀ (x − x_eq) + c_k``: pass that plan sampled finely, its
``u`` the total control along ``x*``). The same hold is used to integrate the reference, so the
law applies the plan's control exactly as the reference was built with it.

Exactness. On a model whose right-hand side the plan satisfies exactly (e.g. a linear model and a
plan made by its own control), ``x = x*(t)`` makes ``x − x*(t)`` zero up to the interpolation of
``x*``, fourth order in the sub-step (measured 7e-6 of the excursion at the default 1 s, 4.5e-7 at
0.5 s: ``tests/test_tvlqr.py``), so the replay reproduces the plan; any deviation is fed back through
the time-varying gain, and on a linear model its index is ``½ δx0ᵀ S(0) δx0``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from .errors import ParameterError
from .feedback import ActuatorLimits, StateFeedback, TimeVaryingFeedback
from ._riccati_flow import _flow, _scattering  # finite_horizon_lq's exact flow map, one frozen step
from .model import TetherModel
from .simulation import default_abstol
from .trajectory import Trajectory
from .validation import as_float, as_matrix, check_choice, check_square, check_symmetric_pd, check_symmetric_psd

__all__ = ["tvlqr", "TVLQRFeedback"]

_REFERENCES = ("integrate", "linear")
_HOLDS = ("zoh", "linear")
_METHODS = ("frozen", "ode")


@dataclass(frozen=True, eq=False)
class TVLQRFeedback(TimeVaryingFeedback):
    """The time-varying LQR ``u = u*(t) − K(t) (x − x*(t))`` along a plan, built by :func:`tvlqr`.

    Inside the horizon the law evaluates the cubic Hermite reference ``x*(t)``, the plan's input
    ``u*(t)`` (held as built) and ``K(t)`` (linear between sub-grid points, one-sided at the plan's
    samples where ``B`` jumps) exactly, symbolically in :meth:`symbolic` and numerically in
    :meth:`commanded`. The inherited fields hold the same law on the sub-grid in the form of
    :class:`~tether_ocp.feedback.TimeVaryingFeedback` (``x_eq = 0``, ``u_eq = 0``,
    ``k = u* + K x*``), which linear interpolation would approximate. After ``t_grid[-1]`` the `hold`
    law, or the final gain about the final reference point.

    Attributes
    ----------
    t_grid : ndarray, shape (M+1,)
        The sub-grid (s): the plan's sample times and the points between them.
    K_grid : ndarray, shape (M+1, nu, nx)
        ``K`` at the sub-grid (right-hand values; SI).
    k_grid : ndarray, shape (M+1, nu)
        ``u* + K x*`` at the sub-grid (input units).
    x_eq : ndarray, shape (nx,)
        Zeros (the law works in absolute coordinates; SI).
    u_eq : ndarray, shape (nu,)
        Zeros (SI).
    hold : StateFeedback or None
        The law after the horizon.
    limits : ActuatorLimits or None
        Saturation of the applied input.
    S_grid : ndarray, shape (M+1, nx, nx)
        The Riccati solution at the sub-grid (symmetric PSD; SI).
    x_ref : ndarray, shape (M+1, nx)
        The reference at the sub-grid (right-hand values at the plan's samples; SI).
    u_ref : ndarray, shape (M+1, nu)
        The plan's input at the sub-grid (right-hand values; SI).
    reference : {"integrate", "linear"}
        How ``x*(t)`` was built between the plan's samples.
    u_hold : {"zoh", "linear"}
        How the plan's input is held between its samples.
    method : {"frozen", "ode"}
        How the Riccati equation was integrated.
    success : bool
        False when the reference integration or the Riccati integration failed.
    message : str
        What was done or what failed.
    build_time : float
        Wall time of :func:`tvlqr` (s).
    """

    S_grid: np.ndarray = None
    x_ref: np.ndarray = None
    u_ref: np.ndarray = None
    reference: str = "integrate"
    u_hold: str = "zoh"
    method: str = "frozen"
    success: bool = True
    message: str = ""
    build_time: float = 0.0
    _table: dict = field(default=None, repr=False, compare=False)

    def symbolic(self, x, t):
        """The unsaturated command as a CasADi expression of the state `x` and time `t` (s).

        Parameters
        ----------
        x : casadi.SX, shape (nx,)
            State symbol (SI).
        t : casadi.SX
            Time symbol (s).
        """
        tab = self._table
        x_ref, u_ref, K = _symbolic_lookup(tab, t, self.x_eq.size, self.u_eq.size)
        u = u_ref - K @ (x - x_ref)
        if self.hold is not None:
            u = ca.if_else(t <= self.t_grid[-1], u, self.hold.commanded(x))
        return u

    def commanded(self, x, t: float = 0.0):
        """The unsaturated command at state `x` (SI) and time `t` (s), numpy.

        Parameters
        ----------
        x : array_like, shape (nx,)
            State (SI).
        t : float
            Time (s).
        """
        x = np.asarray(x, dtype=float)
        if self.hold is not None and t > self.t_grid[-1]:
            return self.hold.commanded(x)
        x_ref, u_ref, K = self.at(t)
        return u_ref - K @ (x - x_ref)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference state, the plan's input and the gain at time `t` (clipped to the horizon).

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        (ndarray (nx,), ndarray (nu,), ndarray (nu, nx))
        """
        i, s = _locate(self._table, float(t))
        row = _packed(self._table)[i]
        return _evaluate(row, s, self.x_eq.size, self.u_eq.size, lambda a, n, m: a.reshape(n, m))

    def reference_trajectory(self, t=None) -> Trajectory:
        """The reference ``x*(t)`` and input ``u*(t)`` as a Trajectory (e.g. to compare a replay with the plan).

        Parameters
        ----------
        t : array_like, optional
            Times (s) in the horizon; default the sub-grid.

        Returns
        -------
        Trajectory
        """
        ts = self.t_grid if t is None else np.asarray(t, dtype=float).ravel()
        pts = [self.at(tk) for tk in ts]
        nx, nu = self.x_eq.size, self.u_eq.size
        return Trajectory(ts, np.array([p[0] for p in pts]), np.array([p[1] for p in pts]),
                          tuple(f"x_{i}" for i in range(nx)), tuple(f"u_{j}" for j in range(nu)),
                          info={"kind": "TVLQR reference", "reference": self.reference})


# ---------------------------------------------------------------- the segment table
# One row per sub-interval i of [T0_i, T0_i + H_i]: the Hermite data of x* (Y0, Y1 and the scaled slopes D0 = H m0,
# D1 = H m1), the input at both ends (U0, U1; equal for a zero-order hold) and the gain at both ends (K0, K1).
_KEYS = ("Y0", "Y1", "D0", "D1", "U0", "U1", "K0", "K1")


def _packed(tab: dict) -> np.ndarray:
    if "_rows" not in tab:
        M = tab["T0"].size
        tab["_rows"] = np.hstack([tab[k].reshape(M, -1) for k in _KEYS])
    return tab["_rows"]


def _evaluate(row, s, nx: int, nu: int, as_gain):
    """x*, u*, K from one packed row at the local coordinate s in [0, 1] (numpy or CasADi)."""
    o = np.cumsum([0, nx, nx, nx, nx, nu, nu, nu * nx, nu * nx])
    part = [row[o[j]:o[j + 1]] for j in range(8)]
    s2, s3 = s * s, s * s * s
    x = (2 * s3 - 3 * s2 + 1) * part[0] + (-2 * s3 + 3 * s2) * part[1] + (s3 - 2 * s2 + s) * part[2] + (s3 - s2) * part[3]
    u = (1 - s) * part[4] + s * part[5]
    K = (1 - s) * as_gain(part[6], nu, nx) + s * as_gain(part[7], nu, nx)
    return x, u, K


def _symbolic_lookup(tab: dict, t, nx: int, nu: int, lo=0, hi=None):
    """x*, u*, K at the CasADi time `t` (clipped to the horizon), from sub-intervals lo..hi-1 (symbolic or numbers)."""
    M = tab["T0"].size
    hi = M if hi is None else hi
    knots = np.append(tab["T0"], tab["T0"][-1] + tab["H"][-1])
    rows = _packed(tab)
    if M == 1:  # an interpolant needs two grid points
        rows = np.vstack([rows, rows])
    opts = {"lookup_mode": ["binary"]} if knots.size > 64 else {}
    index = ca.interpolant("tvlqr_index", "linear", [knots], np.arange(knots.size, dtype=float), opts)
    table = ca.interpolant("tvlqr_table", "linear", [np.arange(rows.shape[0], dtype=float)], rows.ravel())
    pos = index(ca.fmin(ca.fmax(t, knots[0]), knots[-1]))  # i + s on sub-interval i: continuous, piecewise linear
    i = ca.fmin(ca.fmax(ca.floor(pos), lo), hi - 1)  # an exact table row: no blending of two sub-intervals
    s = ca.fmin(ca.fmax(pos - i, 0.0), 1.0)
    return _evaluate(table(i), s, nx, nu, lambda a, n, m: ca.reshape(a, m, n).T)


def _locate(tab: dict, t: float, lo: int = 0, hi: int | None = None) -> tuple[int, float]:
    """Sub-interval index (within [lo, hi)) and local coordinate of time t, clipped."""
    T0, H = tab["T0"], tab["H"]
    hi = T0.size if hi is None else hi
    i = int(np.clip(np.searchsorted(T0, t, side="right") - 1, lo, hi - 1))
    return i, float(np.clip((t - T0[i]) / H[i], 0.0, 1.0))


# ---------------------------------------------------------------- public entry point
def tvlqr(model: TetherModel, plan: Trajectory, Q, R, S_f=None, *, limits: ActuatorLimits | None = None,
          after: StateFeedback | None = None, reference: Literal["integrate", "linear"] = "integrate",
          u_hold: Literal["zoh", "linear"] = "zoh", method: Literal["frozen", "ode"] = "frozen",
          max_step: float = 1.0, rtol: float = 1e-9, plan_law: StateFeedback | TimeVaryingFeedback | None = None) -> TVLQRFeedback:
    """A time-varying LQR that flies `plan` on `model`: ``u = u*(t) − K(t) (x − x*(t))``.

    Linearizes `model` along the plan (exact CasADi Jacobians at the reference ``x*(t)`` and the
    plan's input ``u*(t)``) and integrates the Riccati equation
    ``−Ṡ = AᵀS + SA − S B R⁻¹ Bᵀ S + Q`` backward from ``S(t_f) = S_f``; ``K = R⁻¹ Bᵀ S``. The
    result is simulated with :func:`tether_ocp.simulate` like any TimeVaryingFeedback. See the module
    docstring for the reference, the input hold and the two Riccati methods.

    Parameters
    ----------
    model : TetherModel
        The model the plan is flown on (its ``f_t``; time-varying environments included).
    plan : Trajectory
        Times ``t`` (s, strictly increasing, at least 2), states ``x`` (n_t, nx) and inputs ``u``
        (n_t, nu), absolute SI values; e.g. ``OCPResult.trajectory`` (last control row repeated).
    Q : array_like, shape (nx, nx)
        Symmetric PSD state weight of the tracking index (cost per SI unit squared per s).
    R : array_like, shape (nu, nu)
        Symmetric PD input weight (cost per SI unit squared per s).
    S_f : array_like, shape (nx, nx), optional
        Symmetric PSD terminal weight (cost per SI unit squared); zeros if None.
    limits : ActuatorLimits, optional
        Saturation of the applied input (SI).
    after : StateFeedback, optional
        The law after the plan's last time (e.g. an LQR about the target trim); None keeps the
        final gain about the final reference point.
    reference : {"integrate", "linear"}
        ``x*(t)`` between samples: the model integrated from every sample under the plan's input,
        or linear interpolation of the samples.
    u_hold : {"zoh", "linear"}
        The plan's input between samples: held (``u[k]`` on ``[t_k, t_{k+1})``) or interpolated.
    method : {"frozen", "ode"}
        Riccati integration: the exact flow with ``A, B`` frozen at each sub-interval's midpoint, or
        Radau along the exact ``A(t), B(t)``.
    max_step : float
        Largest sub-interval (s) of the reference and of the stored Riccati solution.
    rtol : float
        Relative tolerance of the reference integration (CVODES) and of Radau (dimensionless).
    plan_law : StateFeedback or TimeVaryingFeedback, optional
        The closed-loop law that made the plan (e.g. an OCP's inner gain and correction): with
        ``reference="integrate"`` each sample is integrated under it and ``u*`` on the sub-grid is its
        applied output along ``x*``, so the reference is continuous (no jump at the samples) and
        consistent with the law to the integration tolerance; `u_hold` then applies between
        sub-grid points (``"linear"`` recommended).

    Returns
    -------
    TVLQRFeedback
        ``success`` False with a message when an integration failed (the law is then not usable).

    Raises
    ------
    ParameterError, ShapeError
        A plan that does not fit the model, non-finite values, weights of the wrong shape or not
        symmetric PSD/PD, a bad option or tolerance.
    """
    started = time.perf_counter()
    plan, Q, R, S_f = _validate(model, plan, Q, R, S_f, limits, after)
    reference = check_choice("reference", reference, _REFERENCES)
    u_hold = check_choice("u_hold", u_hold, _HOLDS)
    method = check_choice("method", method, _METHODS)
    max_step = as_float("max_step", max_step, positive=True, unit="s")
    if not 0 < as_float("rtol", rtol) < 1:
        raise ParameterError(f"`rtol` must be in (0, 1); got {rtol!r}.")
    if plan_law is not None and (not isinstance(plan_law, (StateFeedback, TimeVaryingFeedback)) or
                                 plan_law.gain_shape != (model.nu, model.nx) or reference != "integrate"):
        raise ParameterError(f"`plan_law` must be a StateFeedback or TimeVaryingFeedback with a ({model.nu}, {model.nx}) gain, "
                             f"with reference='integrate'; got {type(plan_law).__name__} with reference={reference!r}.")
    tab, ok, msg = _reference_table(model, plan, reference, u_hold, max_step, rtol, plan_law)
    if ok:
        S_knots, ok, msg = (_riccati_ode if method == "ode" else _riccati_frozen)(model, tab, Q, R, S_f, rtol)
    else:
        S_knots = np.full((tab["T0"].size + 1, model.nx, model.nx), np.nan)
    _gains(model, tab, R, S_knots)
    M = tab["T0"].size
    t_grid = np.append(tab["T0"], tab["T0"][-1] + tab["H"][-1])
    K_grid = np.concatenate([tab["K0"], tab["K1"][-1:]])
    x_ref, u_ref = np.vstack([tab["Y0"], tab["Y1"][-1:]]), np.vstack([tab["U0"], tab["U1"][-1:]])
    k_grid = u_ref + np.einsum("tij,tj->ti", K_grid, x_ref)
    if not ok:  # keep the law constructible (finite fields) but unusable: say why
        K_grid, k_grid = np.nan_to_num(K_grid), np.nan_to_num(k_grid)
    return TVLQRFeedback(t_grid, K_grid, k_grid, np.zeros(model.nx), np.zeros(model.nu), hold=after, limits=limits,
                         S_grid=S_knots, x_ref=x_ref, u_ref=u_ref, reference=reference, u_hold=u_hold, method=method,
                         success=ok, message=msg + f" ({M} sub-intervals)", build_time=time.perf_counter() - started,
                         _table=tab)


def _validate(model, plan, Q, R, S_f, limits, after):
    if not isinstance(model, TetherModel):
        raise ParameterError(f"`model` must be a TetherModel; got {type(model).__name__}.")
    if not isinstance(plan, Trajectory):
        raise ParameterError(f"`plan` must be a Trajectory (e.g. OCPResult.trajectory); got {type(plan).__name__}.")
    nx, nu = model.nx, model.nu
    t = np.asarray(plan.t, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ParameterError(f"`plan.t` must be finite and strictly increasing with at least 2 times (s); got {t.size} "
                             f"times{'' if t.size < 2 else f' from {t.min():g} to {t.max():g}'}.")
    as_matrix("plan.x", plan.x, (t.size, nx))
    as_matrix("plan.u", plan.u, (t.size, nu))
    Q = check_symmetric_psd("Q", check_square("Q", as_matrix("Q", Q), nx))
    R = check_symmetric_pd("R", check_square("R", as_matrix("R", R), nu))
    S_f = np.zeros((nx, nx)) if S_f is None else check_symmetric_psd("S_f", check_square("S_f", as_matrix("S_f", S_f), nx))
    if limits is not None and (not isinstance(limits, ActuatorLimits) or limits.u_min.shape != (nu,)):
        raise ParameterError(f"`limits` must be an ActuatorLimits on {nu} inputs or None; got {limits!r}.")
    if after is not None and (not isinstance(after, StateFeedback) or after.gain_shape != (nu, nx)):
        raise ParameterError(f"`after` must be a StateFeedback with a ({nu}, {nx}) gain or None; got {after!r}.")
    return plan, Q, R, S_f


def _reference_table(model, plan, reference, u_hold, max_step, rtol, law=None):
    """The Hermite table of x* and the input on the sub-grid (gains filled in later); under `law` if given."""
    t, X, U = np.asarray(plan.t, float), np.asarray(plan.x, float), np.asarray(plan.u, float)
    n_sub = [max(1, math.ceil((t[k + 1] - t[k]) / max_step - 1e-9)) for k in range(t.size - 1)]
    T0, H, Y0, Y1, U0, U1, interval = [], [], [], [], [], [], []
    F = _IntervalFlow(model, rtol, law) if reference == "integrate" else None
    ok, msg = True, f"reference by {reference}" + (" under the plan's law" if law is not None else f", input {u_hold}")
    for k, m in enumerate(n_sub):
        ua, ub = U[k], (U[k + 1] if u_hold == "linear" else U[k])
        s = np.linspace(0.0, 1.0, m + 1)
        xs = np.outer(1 - s, X[k]) + np.outer(s, X[k + 1])
        if F is not None and ok:
            try:
                xs = F(X[k], ua, ub, t[k], t[k + 1] - t[k], m)
            except RuntimeError as exc:
                ok, msg = False, f"the reference integration failed on [{t[k]:g}, {t[k + 1]:g}] s: {str(exc)[:120]}"
        us = np.outer(1 - s, ua) + np.outer(s, ub) if law is None else np.array([law(tj, xj) for tj, xj in zip(t[k] + s * (t[k + 1] - t[k]), xs)])
        T0.append(t[k] + s[:-1] * (t[k + 1] - t[k]))
        H.append(np.diff(s) * (t[k + 1] - t[k]))
        Y0.append(xs[:-1]), Y1.append(xs[1:]), U0.append(us[:-1]), U1.append(us[1:])
        interval.append(np.full(m, k))
    tab = {"T0": np.concatenate(T0), "H": np.concatenate(H), "Y0": np.vstack(Y0), "Y1": np.vstack(Y1),
           "U0": np.vstack(U0), "U1": np.vstack(U1), "interval": np.concatenate(interval)}
    tab["K0"] = tab["K1"] = np.zeros((tab["T0"].size, model.nu, model.nx))  # filled by _gains
    if reference == "integrate":
        f = model.f_t.map(tab["T0"].size)
        tab["D0"] = np.array(f(tab["Y0"].T, tab["U0"].T, tab["T0"][None, :])).T * tab["H"][:, None]
        tab["D1"] = np.array(f(tab["Y1"].T, tab["U1"].T, (tab["T0"] + tab["H"])[None, :])).T * tab["H"][:, None]
    else:
        tab["D0"] = tab["D1"] = tab["Y1"] - tab["Y0"]
    return tab, ok, msg


class _IntervalFlow:
    """CVODES over one plan interval in normalised time τ, input ``(1 − τ) u_a + τ u_b`` (or the plan's law, applied);
    states at m + 1 points."""

    def __init__(self, model: TetherModel, rtol: float, law=None):
        self.model, self.rtol, self.cache, self.law = model, rtol, {}, law
        self.scale = default_abstol(model) / 1e-12  # one scalar absolute tolerance for every unit, as simulate

    def __call__(self, x0, u_a, u_b, t0: float, h: float, m: int) -> np.ndarray:
        res = self._integrator(m)(x0=x0 / self.scale, p=np.concatenate([u_a, u_b, [t0, h]]))
        return np.vstack([x0, np.array(res["xf"]).T * self.scale])

    def _integrator(self, m: int):
        if m not in self.cache:
            md, nu = self.model, self.model.nu
            z, tau, p = ca.SX.sym("z", md.nx), ca.SX.sym("tau"), ca.SX.sym("p", 2 * nu + 2)
            u, h = (1 - tau) * p[:nu] + tau * p[nu:2 * nu], p[2 * nu + 1]
            if self.law is not None:
                u = self.law.symbolic(z * self.scale, p[2 * nu] + h * tau)
                u = self.law.limits.clip_symbolic(u) if self.law.limits is not None else u
            ode = h * md.f_t(z * self.scale, u, p[2 * nu] + h * tau) / self.scale
            opts = {"abstol": 1e-12, "reltol": self.rtol, "max_num_steps": 500000, "show_eval_warnings": False}
            grid = list(np.linspace(0.0, 1.0, m + 1)[1:])
            self.cache[m] = ca.integrator("tvlqr_ref", "cvodes", {"x": z, "p": p, "t": tau, "ode": ode}, 0.0, grid, opts)
        return self.cache[m]


# ---------------------------------------------------------------- linearization, Riccati, gains
def _jacobians(model: TetherModel, x, u, t) -> tuple[np.ndarray, np.ndarray]:
    """A (n, nx, nx) and B (n, nx, nu) at n points (rows of x, u; t (n,))."""
    n = x.shape[0]
    A, B = model.jacobians().map(n)(x.T, u.T, np.asarray(t, float)[None, :])
    A, B = np.array(A), np.array(B)  # horizontally stacked: (nx, n nx), (nx, n nu)
    return A.reshape(model.nx, n, model.nx).transpose(1, 0, 2), B.reshape(model.nx, n, model.nu).transpose(1, 0, 2)


def _gains(model, tab, R, S_knots) -> None:
    """K0, K1 of every sub-interval: R⁻¹ Bᵀ S with B one-sided at the sub-interval's ends."""
    T1 = tab["T0"] + tab["H"]
    _, B0 = _jacobians(model, tab["Y0"], tab["U0"], tab["T0"])
    _, B1 = _jacobians(model, tab["Y1"], tab["U1"], T1)
    tab["K0"] = np.linalg.solve(R, np.einsum("tji,tjk->tik", B0, S_knots[:-1]))
    tab["K1"] = np.linalg.solve(R, np.einsum("tji,tjk->tik", B1, S_knots[1:]))
    tab.pop("_rows", None)


def _scales(Q, S_f, horizon) -> np.ndarray:
    """Absolute tolerance per entry of S: rtol-sized against sqrt(sigma_i sigma_j), sigma from the weights."""
    sig = np.maximum(np.diag(S_f), np.diag(Q) * horizon)
    sig = np.where(sig > 0, sig, max(sig.max(), 1.0) * 1e-12)
    return np.sqrt(np.outer(sig, sig))


def _riccati_ode(model, tab, Q, R, S_f, rtol):
    """Radau on vec(S) with A, B exact at the Hermite reference, one plan interval at a time (A, B jump where the
    input does), backward from S_f. A cross-check of "frozen": every stage costs one CasADi Jacobian call."""
    n, M = model.nx, tab["T0"].size
    atol = (rtol * _scales(Q, S_f, tab["T0"][-1] + tab["H"][-1] - tab["T0"][0])).ravel()
    Rinv, eye, jac, rows = np.linalg.inv(R), np.eye(n), model.jacobians(), _packed(tab)
    S_knots = np.full((M + 1, n, n), np.nan)
    S_knots[M] = S = S_f
    nfev = 0
    for k in np.unique(tab["interval"])[::-1]:
        idx = np.flatnonzero(tab["interval"] == k)
        lo, hi = int(idx[0]), int(idx[-1]) + 1

        def AB(t, lo=lo, hi=hi):
            i, s = _locate(tab, t, lo, hi)
            x, u, _ = _evaluate(rows[i], s, n, model.nu, lambda a, p, q: np.zeros((p, q)))
            A, B = jac(x, u, t)
            return np.array(A), np.array(B)

        def rhs(t, y):
            A, B = AB(t)
            Sm = y.reshape(n, n)
            SB = Sm @ B
            return -(A.T @ Sm + Sm @ A - SB @ Rinv @ SB.T + Q).ravel()

        def jacobian(t, y):  # d(rhs) = −(Fᵀ dS + dS F), F = A − G S; row-major vec(X Y Z) = (X ⊗ Zᵀ) vec(Y)
            A, B = AB(t)
            F = A - B @ Rinv @ B.T @ y.reshape(n, n)
            return -(np.kron(F.T, eye) + np.kron(eye, F.T))

        t_out = np.append(tab["T0"][lo:hi], tab["T0"][hi - 1] + tab["H"][hi - 1])[::-1]
        sol = solve_ivp(rhs, (t_out[0], t_out[-1]), S.ravel(), method="Radau", t_eval=t_out, rtol=rtol, atol=atol, jac=jacobian)
        nfev += sol.nfev
        if not sol.success:
            return S_knots, False, f"the Riccati integration failed on [{t_out[-1]:g}, {t_out[0]:g}] s: {sol.message}"
        Ss = sol.y.T.reshape(-1, n, n)[::-1]
        S_knots[lo:hi] = 0.5 * (Ss + Ss.transpose(0, 2, 1))[:-1]
        S = S_knots[lo]
    return S_knots, True, f"Riccati by Radau along the exact A(t), B(t) (rtol {rtol:g}, {nfev} evaluations)"


def _riccati_frozen(model, tab, Q, R, S_f, rtol):
    """The exact flow over every sub-interval with A, B frozen at its midpoint (finite_horizon_lq's kernel, one step each)."""
    n, M = model.nx, tab["T0"].size
    rows = _packed(tab)
    mids = [_evaluate(rows[i], 0.5, n, model.nu, lambda a, p, q: np.zeros((p, q))) for i in range(M)]
    A, B = _jacobians(model, np.array([m[0] for m in mids]), np.array([m[1] for m in mids]), tab["T0"] + 0.5 * tab["H"])
    G = np.einsum("tij,jk,tlk->til", B, np.linalg.inv(R), B)
    S_knots = np.full((M + 1, n, n), np.nan)
    S_knots[M] = S = S_f
    for i in range(M - 1, -1, -1):
        S = _flow(S, *_scattering(A[i], 0.5 * (G[i] + G[i].transpose()), Q, float(tab["H"][i])))
        if not np.all(np.isfinite(S)):
            return S_knots, False, f"the frozen Riccati step failed at t = {tab['T0'][i]:g} s (non-finite S)"
        S_knots[i] = S
    return S_knots, True, "Riccati by the exact flow with A, B frozen at each sub-interval's midpoint"
