"""Nonlinear simulation of a built model under any controller, with CasADi integrators (CVODES).

In: a :class:`~tether_ocp.model.TetherModel`, an initial state, a final time and a controller.
Out: a :class:`~tether_ocp.trajectory.Trajectory` with ``t`` (n_t,), ``x`` (n_t, nx), ``u`` (the
applied input) and ``u_commanded`` (n_t, nu) and the model's outputs along it (numpy, SI units, time
on the first axis).

Controllers (:mod:`tether_ocp.feedback`)
----------------------------------------
* ``None``: the constant control `u` (zeros by default): one integrator call over the whole grid.
* :class:`~tether_ocp.feedback.StateFeedback` ``u = u_eq - K (x - x_eq)`` or
  :class:`~tether_ocp.feedback.TimeVaryingFeedback`, with optional actuator limits: the law and the
  saturation are embedded in the symbolic right-hand side (continuous feedback, compiled once).
* any :class:`~tether_ocp.feedback.SampledController` (``sample_time`` in s and
  ``__call__(t, x) -> u``): called at every sample and held constant in between (zero-order
  hold), e.g. :class:`tether_ocp.mpc.LinearMPC`. Optional ``limits`` saturate what it commands, as
  a real actuator would.

CVODES (Adams by default; BDF on request). Default tolerances (rtol 1e-10 with per-state absolute
tolerances from the states' scales) keep the error below 1e-6 of the excursion over two orbits
(checked in ``tests/test_simulation.py``).
"""

from __future__ import annotations

import time as _time
from typing import Callable

import casadi as ca
import numpy as np

from .errors import ParameterError
from .feedback import ActuatorLimits, SampledController, StateFeedback, TimeVaryingFeedback
from .model import _VECTOR_OUTPUTS, TetherModel
from .trajectory import Trajectory
from .validation import as_float, check_choice

__all__ = ["simulate", "default_abstol"]

# Earlier homes of these names (tether_ocp.simulation.Trajectory etc.) keep working.
_COMPAT = (ActuatorLimits, StateFeedback, TimeVaryingFeedback, Trajectory)


def default_abstol(model: TetherModel) -> np.ndarray:
    """Per-state absolute tolerances of CVODES.

    Parameters
    ----------
    model : TetherModel
        The model whose state units set the tolerances: 1e-12 rad, 1e-9 m, 1e-12 m/s, 1e-14 rad/s.

    Returns
    -------
    ndarray, shape (nx,)
    """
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
    controller: StateFeedback | TimeVaryingFeedback | SampledController | None = None,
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
        The model to integrate (its ``f_t``; time-varying environments included).
    x0 : array_like, shape (nx,)
        Initial state (SI units of ``model.state_units``).
    t_final : float
        Final time (s), > 0.
    controller : None, StateFeedback, TimeVaryingFeedback or SampledController
        See the module docstring.
    u : array_like, shape (nu,), optional
        Constant control when `controller` is None (SI: rad, N, N m); zeros by default.
    t_eval : array_like, optional
        Output times (s), increasing from 0 to `t_final`; default every `dt_output` s. For a
        sampled controller the grid is merged with the sample times.
    dt_output : float
        Spacing of the default output grid (s).
    limits : ActuatorLimits, optional
        Saturation of a sampled controller's command (a StateFeedback carries its own).
    rtol : float
        CVODES relative tolerance (dimensionless; absolute tolerances per state:
        :func:`default_abstol`).
    max_step : float, optional
        Largest integrator step (s).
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
        ``success`` False, with the part reached and a message, when CVODES fails, or when a sampled
        controller raises or returns anything but a finite vector of ``nu`` inputs (the message
        names the controller's type, the time and what it returned or raised). Nothing is raised
        from inside the run: what was reached is kept.

    Raises
    ------
    ParameterError
        Bad arguments (checked before anything runs): a non-finite `x0`, a gain of the wrong
        shape, a bad grid, tolerance or method.
    """
    if not isinstance(model, TetherModel):
        raise ParameterError(f"`model` must be a TetherModel; got {type(model).__name__}.")
    x0 = model.check_state(x0)
    if not np.all(np.isfinite(x0)):
        raise ParameterError(f"`x0` must be finite; got NaN or inf at index {int(np.flatnonzero(~np.isfinite(x0))[0])} "
                             f"({model.state_names[int(np.flatnonzero(~np.isfinite(x0))[0])]}).")
    t_final = as_float("t_final", t_final, positive=True, unit="s")
    if not 0 < as_float("rtol", rtol) < 1:
        raise ParameterError(f"`rtol` must be in (0, 1); got {rtol!r}.")
    method = check_choice("method", method, ("auto", "adams", "bdf"))
    if method == "auto":
        method = "bdf" if isinstance(controller, (StateFeedback, TimeVaryingFeedback)) else "adams"
    grid = _output_grid(t_final, t_eval, dt_output)
    run = _Run(model, x0, grid, rtol, max_step, method, _time.perf_counter())
    if controller is None:
        return run.constant(model.check_input(u))
    if isinstance(controller, (StateFeedback, TimeVaryingFeedback)):
        return run.feedback(controller)
    sample = getattr(controller, "sample_time", None)
    if not callable(controller) or sample is None or not (np.isfinite(sample) and sample > 0):
        raise ParameterError(
            "`controller` must be None, a StateFeedback, or a callable (t, x) -> u with a positive `sample_time` attribute."
        )
    return run.sampled(controller, float(sample), limits, progress)


def _output_grid(t_final: float, t_eval, dt_output: float) -> np.ndarray:
    if t_eval is None:
        dt_output = as_float("dt_output", dt_output, positive=True, unit="s")
        return np.append(np.arange(0.0, t_final, dt_output), t_final)
    grid = np.asarray(t_eval, dtype=float).ravel()
    if grid.size < 2 or grid[0] != 0.0 or np.any(np.diff(grid) <= 0) or abs(grid[-1] - t_final) > 1e-9 * t_final:
        raise ParameterError("`t_eval` must be increasing, start at 0 and end at `t_final`.")
    return grid


class _Run:
    """One simulation: the model, the start, the output grid and the integrator settings."""

    def __init__(self, model, x0, grid, rtol, max_step, method, start):
        self.model, self.x0, self.grid, self.rtol, self.max_step, self.method, self.start = model, x0, grid, rtol, max_step, method, start

    def integrator(self, rhs, p_sym, grid):
        return _integrator(self.model, rhs, p_sym, grid, self.rtol, self.max_step, self.method)

    def constant(self, u_const: np.ndarray) -> Trajectory:
        m = self.model
        F, scale = self.integrator(m.xdot_expr, m.u_sym, self.grid)
        res = _call(F, self.x0 / scale, u_const)
        if res is None:
            return self.partial(m.xdot_expr, m.u_sym, u_const)
        xs = np.vstack([self.x0, (np.array(res["xf"]).T * scale)])
        U = np.tile(u_const, (self.grid.size, 1))
        return self.finish(self.grid, xs, U, U, "constant control")

    def feedback(self, law: StateFeedback | TimeVaryingFeedback) -> Trajectory:
        m = self.model
        if law.gain_shape != (m.nu, m.nx):
            raise ParameterError(f"`controller`'s gain must be ({m.nu}, {m.nx}) = (nu, nx); got {law.gain_shape}.")
        u_app = law.symbolic(m.x_sym, m.t_sym)
        if law.limits is not None:
            u_app = law.limits.clip_symbolic(u_app)
        rhs = ca.substitute(m.xdot_expr, m.u_sym, u_app)
        tv = isinstance(law, TimeVaryingFeedback)
        F, scale = self.integrator(rhs, ca.SX.sym("p0", 0), self.grid)
        res = _call(F, self.x0 / scale, ca.DM.zeros(0))
        if res is None:
            return self.partial(rhs, ca.SX.sym("p0", 0), np.zeros(0), law, time_varying=tv)
        xs = np.vstack([self.x0, (np.array(res["xf"]).T * scale)])
        Uc = np.array([law.commanded(xk, tk) for xk, tk in zip(xs, self.grid)])
        Ua = np.array([law(tk, xk) for xk, tk in zip(xs, self.grid)])
        return self.finish(self.grid, xs, Ua, Uc, "time-varying state feedback" if tv else "continuous state feedback")

    def step_function(self, cache: dict, rhs, p_sym, h: float, time_varying: bool):
        """The (cached) integrator over one step of length h, with the start time as a parameter."""
        if h not in cache:
            tau0 = ca.SX.sym("tau0")
            shifted = ca.substitute(rhs, self.model.t_sym, self.model.t_sym + tau0) if time_varying else rhs
            cache[h] = self.integrator(shifted, ca.vertcat(p_sym, tau0), [0.0, h])
        return cache[h]

    def sampled(self, controller, sample: float, limits, progress) -> Trajectory:
        m, t_final = self.model, self.grid[-1]
        samples = np.arange(0.0, t_final, sample)
        grid = np.unique(np.concatenate([self.grid, samples, [t_final]]))
        cache, xs, Ua, Uc = {}, [self.x0], [], []
        x, k_sample, u_c = self.x0, 0, None
        for i in range(grid.size - 1):
            t0, t1 = grid[i], grid[i + 1]
            if k_sample < samples.size and abs(t0 - samples[k_sample]) <= 1e-9 * max(1.0, t_final):
                u_c, broke = _ask(controller, float(t0), x.copy(), m.nu)
                if broke:
                    return self.stopped(grid[: i + 1], np.array(xs), Ua, Uc, broke)
                u_a = limits.clip(u_c) if limits is not None else u_c
                k_sample += 1
                if progress is not None and k_sample % 50 == 0:
                    progress(f"sample {k_sample} of {samples.size}, t = {t0:.0f} s, elapsed {_time.perf_counter() - self.start:.1f} s")
            Uc.append(u_c)
            Ua.append(u_a)
            F, scale = self.step_function(cache, m.xdot_expr, m.u_sym, round(t1 - t0, 9), m.time_varying)
            res = _call(F, x / scale, np.concatenate([u_a, [t0]]))
            if res is None:
                return self.stopped(grid[: i + 1], np.array(xs), Ua[:-1], Uc[:-1], f"CVODES failed on [{t0:.1f}, {t1:.1f}] s")
            x = np.array(res["xf"]).ravel() * scale
            xs.append(x)
        Uc.append(u_c)
        Ua.append(u_a)
        return self.finish(grid, np.array(xs), np.array(Ua), np.array(Uc), "sampled controller")

    def partial(self, rhs, p_sym, p_val, law=None, time_varying=False) -> Trajectory:
        """After a failed one-shot integration: integrate interval by interval and return what was reached."""
        grid, cache, xs, x = self.grid, {}, [self.x0], self.x0
        for i in range(grid.size - 1):
            F, scale = self.step_function(cache, rhs, p_sym, round(grid[i + 1] - grid[i], 9), self.model.time_varying or time_varying)
            res = _call(F, x / scale, np.concatenate([p_val, [grid[i]]]))
            if res is None:
                break
            x = np.array(res["xf"]).ravel() * scale
            xs.append(x)
        xs = np.array(xs)
        n = xs.shape[0]
        if law is not None:
            Uc = np.array([law.commanded(xk, tk) for xk, tk in zip(xs, grid)])
            Ua = np.array([law(tk, xk) for xk, tk in zip(xs, grid)])
        else:
            Uc = Ua = np.tile(p_val, (n, 1))
        t_fail = grid[min(n, grid.size - 1)]
        return self.finish(grid[:n], xs, Ua, Uc, "partial", success=False,
                           message=f"CVODES failed between t = {grid[n - 1]:.1f} s and {t_fail:.1f} s")

    def stopped(self, grid, xs, Ua, Uc, message) -> Trajectory:
        """A sampled run that stopped at ``grid[-1]``: the reached part, its inputs (the last repeated) and outputs."""
        if not Ua:  # stopped at the first sample: no input was applied
            nan = np.full((1, self.model.nu), np.nan)
            return self.finish(grid[:1], np.atleast_2d(xs)[:1], nan, nan, "sampled controller", success=False, message=message)
        Ua, Uc = np.array(Ua + Ua[-1:]), np.array(Uc + Uc[-1:])
        return self.finish(grid, np.atleast_2d(xs), Ua, Uc, "sampled controller", success=False, message=message)

    def finish(self, grid, xs, Ua, Uc, kind, success=True, message=None) -> Trajectory:
        m = self.model
        wall = _time.perf_counter() - self.start
        outs = m.outputs.map(grid.size)(xs.T, Ua.T, grid[None, :])
        outputs = {}
        for name, val in zip(m.outputs.name_out(), outs):
            a = np.array(val)
            if name == "positions":
                outputs[name] = a.reshape(3, grid.size, m.n_segments).transpose(1, 0, 2)
            elif name in _VECTOR_OUTPUTS:
                outputs[name] = a.T.copy()
            else:
                outputs[name] = a.ravel()
        return Trajectory(t=grid, x=xs, u=Ua, u_commanded=Uc, outputs=outputs, state_names=m.state_names,
                          input_names=m.input_names, state_units=m.state_units, input_units=m.input_units, success=success,
                          message=message or f"integrated ({kind})", wall_time=wall, info={"kind": kind})


def _ask(controller, t: float, x: np.ndarray, nu: int) -> tuple[np.ndarray | None, str]:
    """The controller's command at (t, x), or the reason it broke the rule (a finite vector of nu inputs)."""
    who = type(controller).__name__
    try:
        u = controller(t, x)
    except Exception as exc:  # a user's controller may raise anything: stop and report it, keep what was reached
        return None, f"controller {who} raised {type(exc).__name__}: {exc} at t = {t:g} s"
    try:
        u = np.asarray(u, dtype=float).ravel() if u is not None else None
    except (TypeError, ValueError):
        u = None
    if u is None or u.shape != (nu,) or not np.all(np.isfinite(u)):
        return None, (f"controller {who} returned {_short(u)} at t = {t:g} s; it must return a finite vector of "
                      f"{nu} inputs")
    return u, ""


def _short(u) -> str:
    return "None" if u is None else f"an array of shape {u.shape}" if u.shape != (u.size,) or u.size > 8 else repr(u.tolist())


def _call(F, x0, p):
    try:
        return F(x0=x0, p=p)
    except RuntimeError:
        return None
