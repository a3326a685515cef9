"""Nonlinear simulation of a built model under any controller, with CasADi integrators (CVODES).

In: a :class:`~tether_ocp.model.TetherModel`, an initial state, a final time and a controller.
Out: a :class:`Trajectory` with ``t`` (n_t,), ``x`` (n_t, nx), ``u_applied`` and ``u_commanded``
(n_t, nu) and the model's outputs along it (numpy, SI units, time on the first axis).

Controllers
-----------
* ``None``: the constant control `u` (zeros by default): one integrator call over the whole grid.
* :class:`StateFeedback` ``u = u_eq - K (x - x_eq)`` with optional actuator limits: the law and
  the saturation are embedded in the symbolic right-hand side (continuous feedback, compiled once).
* any object with ``sample_time`` (s) and ``__call__(t, x) -> u``: called at every sample and held
  constant in between (zero-order hold), e.g. :class:`tether_ocp.mpc.LinearMPC`.
  Optional ``limits`` saturate what it commands, as a real actuator would.

CVODES (Adams by default; BDF on request). Default tolerances (rtol 1e-10 with per-state absolute tolerances from the states' scales) keep the
error below 1e-6 of the excursion over two orbits (checked in ``tests/test_simulation.py``).
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from typing import Any, Callable

import casadi as ca
import numpy as np

from .errors import ParameterError
from .model import _VECTOR_OUTPUTS, TetherModel

__all__ = ["simulate", "Trajectory", "StateFeedback", "TimeVaryingFeedback", "ActuatorLimits"]


@dataclass(frozen=True)
class ActuatorLimits:
    """Symmetric or asymmetric bounds on the applied control: u_min <= u <= u_max (SI, absolute)."""

    u_min: np.ndarray
    u_max: np.ndarray

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.u_min, dtype=float).ravel(), np.asarray(self.u_max, dtype=float).ravel()
        if lo.shape != hi.shape:
            raise ParameterError(f"`u_min` and `u_max` must have the same shape; got {lo.shape} and {hi.shape}.")
        if np.any(lo > hi):
            raise ParameterError(f"`u_min` must be <= `u_max` entrywise; got u_min={lo}, u_max={hi}.")
        object.__setattr__(self, "u_min", lo)
        object.__setattr__(self, "u_max", hi)

    @classmethod
    def symmetric(cls, bound) -> "ActuatorLimits":
        b = np.abs(np.asarray(bound, dtype=float).ravel())
        return cls(-b, b)

    def clip(self, u: np.ndarray) -> np.ndarray:
        return np.clip(u, self.u_min, self.u_max)


@dataclass(frozen=True, eq=False)
class StateFeedback:
    """Linear state feedback ``u = u_eq - K (x - x_eq)`` (python-control's sign), optionally saturated.

    Attributes
    ----------
    K : ndarray (nu, nx)
    x_eq : ndarray (nx,)
    u_eq : ndarray (nu,)
    limits : ActuatorLimits or None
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
        if self.limits is not None and self.limits.u_min.shape != u_eq.shape:
            raise ParameterError(f"`limits` must bound {u_eq.size} inputs; got {self.limits.u_min.size}.")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "x_eq", x_eq)
        object.__setattr__(self, "u_eq", u_eq)

    def commanded(self, x, t: float = 0.0):
        """The unsaturated command (numpy or CasADi); `t` is ignored (time-invariant law)."""
        return self.u_eq - self.K @ (x - self.x_eq)

    def symbolic(self, x, t):
        """The unsaturated command as a CasADi expression of the state (and time)."""
        return self.commanded(x)

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        u = self.commanded(np.asarray(x, dtype=float))
        return self.limits.clip(u) if self.limits is not None else u


@dataclass(frozen=True, eq=False)
class TimeVaryingFeedback:
    """``u = u_eq + k(t) - K(t) (x - x_eq)`` on [t_grid[0], t_grid[-1]], then the `hold` law (if any).

    K(t) and k(t) are interpolated linearly between grid points (the finite-horizon LQ grid; see
    :func:`tether_ocp.finite_horizon.finite_horizon_lq`). Embedded symbolically in the right-hand side
    like :class:`StateFeedback`. After the last grid time the law switches to `hold` (e.g. an LQR
    about the trim at the maneuver's target) or keeps the final gain if `hold` is None.

    Attributes
    ----------
    t_grid : (n_t,)  K_grid : (n_t, nu, nx)  k_grid : (n_t, nu)  x_eq : (nx,)  u_eq : (nu,)
    hold : StateFeedback or None
    limits : ActuatorLimits or None (applies in both phases)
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
            object.__setattr__(self, name, val)

    def symbolic(self, x, t):
        """The unsaturated command as a CasADi expression of the state and time."""
        import casadi as ca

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
        """The unsaturated command at time `t` (numpy)."""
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


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A simulated trajectory (SI units, time on the first axis).

    Attributes
    ----------
    t : (n_t,)  x : (n_t, nx)  u_applied, u_commanded : (n_t, nu)
    outputs : dict of name -> array (n_t, ...) ("positions" is (n_t, 3, n))
    success, message : integration status.
    wall_time : s.
    """

    t: np.ndarray
    x: np.ndarray
    u_applied: np.ndarray
    u_commanded: np.ndarray
    outputs: dict[str, np.ndarray]
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    success: bool = True
    message: str = ""
    wall_time: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def u(self) -> np.ndarray:
        """The applied control (alias of ``u_applied``)."""
        return self.u_applied

    def state(self, name: str) -> np.ndarray:
        """History of one state by name."""
        if name not in self.state_names:
            raise ParameterError(f"`name` must be one of the state names {self.state_names}; got {name!r}.")
        return self.x[:, self.state_names.index(name)]


def default_abstol(model: TetherModel) -> np.ndarray:
    """Per-state absolute tolerances: 1e-12 rad, 1e-9 m, 1e-12 m/s and 1e-14 rad/s scale (x rtol-like)."""
    tol = np.empty(model.nx)
    for i, unit in enumerate(model.state_units):
        tol[i] = {"rad": 1e-12, "m": 1e-9, "m/s": 1e-12, "rad/s": 1e-14}[unit]
    return tol


def _integrator(model: TetherModel, rhs_x, p_sym, grid, rtol, max_step, method="adams"):
    # Scale the state so that one scalar absolute tolerance fits every unit (CVODES takes a scalar).
    scale = default_abstol(model) / 1e-12
    z = ca.SX.sym("z", model.nx)
    ode = ca.substitute(rhs_x, model.x_sym, z * scale) / scale
    dae = {"x": z, "p": p_sym, "t": model.t_sym, "ode": ode}
    opts = {"abstol": 1e-12, "reltol": rtol, "max_num_steps": 500000, "linear_multistep_method": method}
    if method == "adams":  # non-stiff: the tether's axial and transverse modes are lightly damped oscillations to resolve
        opts["nonlinear_solver_iteration"] = "functional"
    if max_step is not None:
        opts["max_step_size"] = float(max_step)
    return ca.integrator("sim", "cvodes", dae, float(grid[0]), list(map(float, grid[1:])), opts), scale


def simulate(
    model: TetherModel,
    x0,
    t_final: float,
    controller: StateFeedback | Callable | None = None,
    *,
    u=None,
    t_eval=None,
    dt_output: float = 10.0,
    limits: ActuatorLimits | None = None,
    rtol: float = 1e-10,
    max_step: float | None = None,
    method: str = "auto",
    progress: Callable[[str], None] | None = None,
) -> Trajectory:
    """Integrate the nonlinear model from `x0` over [0, `t_final`].

    Parameters
    ----------
    model : TetherModel
    x0 : array (nx,)
        Initial state (SI).
    t_final : float
        Final time, s (> 0).
    controller : None, StateFeedback or sampled callable
        See the module docstring.
    u : array (nu,), optional
        Constant control when `controller` is None.
    t_eval : array, optional
        Output times (increasing, from 0 to t_final); default every `dt_output` s. For a sampled
        controller the grid must contain the sample times (it is merged with them).
    limits : ActuatorLimits, optional
        Saturation of a sampled controller's command (a StateFeedback carries its own).
    rtol : float
        CVODES relative tolerance (absolute tolerances per state: :func:`default_abstol`).
    max_step : float, optional
        Largest integrator step, s.
    method : {"auto", "adams", "bdf"}
        CVODES multistep method. ``"adams"`` (functional iteration): the tether's axial and transverse
        modes are lightly damped oscillations that must be resolved anyway, so a non-stiff method is
        1.2x (n = 1) to 4x (n = 20) faster than BDF at the same tolerance. ``"bdf"`` (Newton iteration):
        closed loops made stiff by high feedback gains (a terminal LQ law near t_f). ``"auto"``:
        BDF for the embedded feedback laws, Adams otherwise.
    progress : callable(str), optional
        Receives a line of progress now and then for long sampled runs.

    Returns
    -------
    Trajectory
    """
    if not isinstance(model, TetherModel):
        raise ParameterError(f"`model` must be a TetherModel; got {type(model).__name__}.")
    x0 = model.check_state(x0)
    if not (np.isfinite(t_final) and t_final > 0):
        raise ParameterError(f"`t_final` must be positive (s); got {t_final!r}.")
    if not (np.isfinite(rtol) and 0 < rtol < 1):
        raise ParameterError(f"`rtol` must be in (0, 1); got {rtol!r}.")
    if method not in ("auto", "adams", "bdf"):
        raise ParameterError(f"`method` must be 'auto', 'adams' or 'bdf'; got {method!r}.")
    if method == "auto":
        method = "bdf" if isinstance(controller, (StateFeedback, TimeVaryingFeedback)) else "adams"
    if t_eval is None:
        if not (np.isfinite(dt_output) and dt_output > 0):
            raise ParameterError(f"`dt_output` must be positive (s); got {dt_output!r}.")
        grid = np.arange(0.0, t_final, dt_output)
        grid = np.append(grid, t_final)
    else:
        grid = np.asarray(t_eval, dtype=float).ravel()
        if grid.size < 2 or grid[0] != 0.0 or np.any(np.diff(grid) <= 0) or abs(grid[-1] - t_final) > 1e-9 * t_final:
            raise ParameterError("`t_eval` must be increasing, start at 0 and end at `t_final`.")
    start = _time.perf_counter()
    if controller is None:
        u_const = model.check_input(u)
        F, scale = _integrator(model, model.xdot_expr, model.u_sym, grid, rtol, max_step, method)
        res = _call(F, x0 / scale, u_const)
        if res is None:
            return _partial(model, model.xdot_expr, model.u_sym, u_const, grid, x0, rtol, max_step, start, method=method)
        xs = np.vstack([x0, (np.array(res["xf"]).T * scale)])
        U = np.tile(u_const, (grid.size, 1))
        return _finish(model, grid, xs, U, U, start, "constant control")
    if isinstance(controller, (StateFeedback, TimeVaryingFeedback)):
        K_shape = controller.K.shape if isinstance(controller, StateFeedback) else controller.K_grid.shape[1:]
        if K_shape != (model.nu, model.nx):
            raise ParameterError(f"`controller`'s gain must be ({model.nu}, {model.nx}) = (nu, nx); got {K_shape}.")
        u_app = controller.symbolic(model.x_sym, model.t_sym)
        if controller.limits is not None:
            u_app = ca.fmin(ca.fmax(u_app, ca.DM(controller.limits.u_min)), ca.DM(controller.limits.u_max))
        rhs = ca.substitute(model.xdot_expr, model.u_sym, u_app)
        tv = isinstance(controller, TimeVaryingFeedback)
        F, scale = _integrator(model, rhs, ca.SX.sym("p0", 0), grid, rtol, max_step, method)
        res = _call(F, x0 / scale, ca.DM.zeros(0))
        if res is None:
            return _partial(model, rhs, ca.SX.sym("p0", 0), np.zeros(0), grid, x0, rtol, max_step, start, controller, time_varying=tv,
                            method=method)
        xs = np.vstack([x0, (np.array(res["xf"]).T * scale)])
        Uc = np.array([controller.commanded(xk, tk) for xk, tk in zip(xs, grid)])
        Ua = np.array([controller(tk, xk) for xk, tk in zip(xs, grid)])
        return _finish(model, grid, xs, Ua, Uc, start, "time-varying state feedback" if tv else "continuous state feedback")
    sample = getattr(controller, "sample_time", None)
    if not callable(controller) or sample is None or not (np.isfinite(sample) and sample > 0):
        raise ParameterError(
            "`controller` must be None, a StateFeedback, or a callable (t, x) -> u with a positive `sample_time` attribute."
        )
    samples = np.arange(0.0, t_final, float(sample))
    grid = np.unique(np.concatenate([grid, samples, [t_final]]))
    F1 = {}
    xs, Ua, Uc = [x0], [], []
    x = x0
    k_sample = 0
    u_hold_c = u_hold_a = None
    for i in range(grid.size - 1):
        t0, t1 = grid[i], grid[i + 1]
        if k_sample < samples.size and abs(t0 - samples[k_sample]) <= 1e-9 * max(1.0, t_final):
            u_hold_c = model.check_input(controller(float(t0), x.copy()))
            u_hold_a = limits.clip(u_hold_c) if limits is not None else u_hold_c
            k_sample += 1
            if progress is not None and k_sample % 50 == 0:
                progress(f"sample {k_sample} of {samples.size}, t = {t0:.0f} s, elapsed {_time.perf_counter() - start:.1f} s")
        Uc.append(u_hold_c)
        Ua.append(u_hold_a)
        h = round(t1 - t0, 9)
        if h not in F1:
            tau0 = ca.SX.sym("tau0")
            rhs = ca.substitute(model.xdot_expr, model.t_sym, model.t_sym + tau0) if model.time_varying else model.xdot_expr
            F1[h] = _integrator(model, rhs, ca.vertcat(model.u_sym, tau0), [0.0, h], rtol, max_step, method)
        F, scale = F1[h]
        res = _call(F, x / scale, np.concatenate([u_hold_a, [t0]]))
        if res is None:
            return _failed(model, grid[: i + 1], np.array(xs), f"CVODES failed on [{t0:.1f}, {t1:.1f}] s", start)
        x = np.array(res["xf"]).ravel() * scale
        xs.append(x)
    Uc.append(u_hold_c)
    Ua.append(u_hold_a)
    return _finish(model, grid, np.array(xs), np.array(Ua), np.array(Uc), start, "sampled controller")


def _partial(model, rhs, p_sym, p_val, grid, x0, rtol, max_step, start, feedback=None, time_varying=False, method="adams"):
    """After a failed one-shot integration: integrate interval by interval and return what was reached."""
    tau0 = ca.SX.sym("tau0")
    shifted = ca.substitute(rhs, model.t_sym, model.t_sym + tau0) if (model.time_varying or time_varying) else rhs
    cache, xs, x = {}, [x0], x0
    for i in range(grid.size - 1):
        h = round(grid[i + 1] - grid[i], 9)
        if h not in cache:
            cache[h] = _integrator(model, shifted, ca.vertcat(p_sym, tau0), [0.0, h], rtol, max_step, method)
        F, scale = cache[h]
        res = _call(F, x / scale, np.concatenate([p_val, [grid[i]]]))
        if res is None:
            break
        x = np.array(res["xf"]).ravel() * scale
        xs.append(x)
    xs = np.array(xs)
    n = xs.shape[0]
    if feedback is not None:
        Uc = np.array([feedback.commanded(xk, tk) for xk, tk in zip(xs, grid)])
        Ua = np.array([feedback(tk, xk) for xk, tk in zip(xs, grid)])
    else:
        Uc = Ua = np.tile(p_val, (n, 1))
    traj = _finish(model, grid[:n], xs, Ua, Uc, start, "partial")
    t_fail = grid[min(n, grid.size - 1)]
    return Trajectory(t=traj.t, x=traj.x, u_applied=traj.u_applied, u_commanded=traj.u_commanded, outputs=traj.outputs,
                      state_names=traj.state_names, input_names=traj.input_names, success=False,
                      message=f"CVODES failed between t = {grid[n - 1]:.1f} s and {t_fail:.1f} s", wall_time=traj.wall_time)


def _call(F, x0, p):
    try:
        return F(x0=x0, p=p)
    except RuntimeError:
        return None


def _failed(model, grid, xs, message, start):
    xs = np.atleast_2d(xs)
    n = xs.shape[0]
    U = np.full((n, model.nu), np.nan)
    return Trajectory(t=np.asarray(grid)[:n], x=xs, u_applied=U, u_commanded=U, outputs={},
                      state_names=model.state_names, input_names=model.input_names, success=False,
                      message=message, wall_time=_time.perf_counter() - start)


def _finish(model, grid, xs, Ua, Uc, start, kind):
    wall = _time.perf_counter() - start
    outs = model.outputs.map(grid.size)(xs.T, Ua.T, grid[None, :])
    names = model.outputs.name_out()
    outputs = {}
    for name, val in zip(names, outs):
        a = np.array(val)
        if name == "positions":
            outputs[name] = a.reshape(3, grid.size, model.n_segments).transpose(1, 0, 2)
        elif name in _VECTOR_OUTPUTS:
            outputs[name] = a.T.copy()
        else:
            outputs[name] = a.ravel()
    return Trajectory(t=grid, x=xs, u_applied=Ua, u_commanded=Uc, outputs=outputs, state_names=model.state_names,
                      input_names=model.input_names, success=True, message=f"integrated ({kind})", wall_time=wall)
