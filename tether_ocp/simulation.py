"""Nonlinear simulation of a built model under any controller, with CasADi integrators (CVODES).

In: a :class:`~tether_ocp.model.TetherModel`, an initial state, a final time and a controller. Out: a
:class:`~tether_ocp.trajectory.Trajectory` with ``t`` (n_t,), ``x`` (n_t, nx), ``u`` (applied) and
``u_commanded`` (n_t, nu) and the model's outputs (numpy, SI units, time on the first axis).

Controllers (:mod:`tether_ocp.feedback`): ``None``, the constant control `u` (one integrator call over the
grid); a ``StateFeedback`` ``u = u_eq - K (x - x_eq)`` or ``TimeVaryingFeedback`` with optional limits,
embedded in the symbolic right-hand side; any ``SampledController`` (``sample_time`` in s, ``(t, x) -> u``,
e.g. :class:`tether_ocp.mpc.LinearMPC`), held between samples, its command saturated by ``limits``.

CVODES (Adams; BDF for embedded laws) or a compiled Dormand-Prince (``method="dopri5"``). Default tolerances (rtol
1e-10, per-state absolute ones) keep the error below 1e-6 of the excursion over two orbits (``tests/test_simulation.py``).
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np

from . import _compiled, _dopri5
from .errors import ParameterError
from .feedback import ActuatorLimits, SampledController, StateFeedback, TimeVaryingFeedback
from .model import _VECTOR_OUTPUTS, TetherModel
from .trajectory import Trajectory
from .validation import as_float, check_choice

__all__ = ["simulate", "default_abstol", "StopWhen", "CREDIBLE_AERO_ANGLE"]

# Earlier homes of these names (tether_ocp.simulation.Trajectory etc.) keep working.
_COMPAT = (ActuatorLimits, StateFeedback, TimeVaryingFeedback, Trajectory)

#: |alpha|, |beta| and aerodynamic control deflections (rad) up to which the linear aerodynamics of Table 1
#: (force and moment coefficients linear in the angles and deflections, Eq. 10) are credible: about 15-20 deg
#: for a lifting body. A run beyond it finishes but carries a warning (``Trajectory.warnings``).
CREDIBLE_AERO_ANGLE = float(np.radians(20.0))


@dataclass(frozen=True)
class StopWhen:
    """The model's range: a run that leaves it stops there, with ``success`` False and a message.

    The bounds are the model's coordinate singularities and a tumble, not its credibility (which
    :data:`CREDIBLE_AERO_ANGLE` warns about). Each is checked continuously inside the integrator (see
    :func:`simulate`); ``inf`` (or 0 for `min_length`) switches one off.

    Attributes
    ----------
    pitch : float
        Bound on |Theta| (rad); default 85 deg, short of the 3-2-1 Euler singularity at 90 deg.
    tether_angle : float
        Bound on every |phi_j| (rad); default 85 deg, short of the singularity of theta_j's kinematics
        (cos phi_j = 0).
    body_rate : float
        Bound on |p|, |q| and |r| (rad/s); default 1 rad/s, about 1000 times the orbital rate: a tumble.
    min_length : float
        Lower bound on every segment's length over its unstretched length, (sigma_j + eps_j) / sigma_j
        (dimensionless, in [0, 1)); default 0.1 (the kinematics are singular at zero length).
    """

    pitch: float = float(np.radians(85.0))
    tether_angle: float = float(np.radians(85.0))
    body_rate: float = 1.0
    min_length: float = 0.1

    def __post_init__(self) -> None:
        for name, unit in (("pitch", "rad"), ("tether_angle", "rad"), ("body_rate", "rad/s")):
            object.__setattr__(self, name, as_float(name, getattr(self, name), positive=True, allow_inf=True, unit=unit))
        frac = as_float("min_length", self.min_length, nonnegative=True)
        if not frac < 1:
            raise ParameterError(f"`min_length` must be in [0, 1); got {frac!r}.")
        object.__setattr__(self, "min_length", frac)

    def checks(self, model: TetherModel) -> tuple[ca.Function, tuple[tuple[str, Callable, str], ...]]:
        """``x -> ratios`` (each < 1 inside the range) and per ratio (name, display of x, the range in words).

        Parameters
        ----------
        model : TetherModel
            The model whose states and outputs are checked.

        Returns
        -------
        (casadi.Function, tuple)
        """
        x, n, deg = model.x_sym, model.n_segments, np.degrees
        ratios, what = [], []
        i_th = model.idx_euler.start + 1
        ratios.append(ca.fabs(x[i_th]) / self.pitch)
        what.append(("Theta", lambda x: f"{deg(x[i_th]):.1f} deg", f"|Theta| < {deg(self.pitch):g} deg (3-2-1 Euler angles, singular at 90 deg)"))
        for j in range(1, n + 1):
            i_p, i_e, sig = model.idx_phi(j), model.idx_eps(j), float(model.sigma[j - 1])
            ratios += [ca.fabs(x[i_p]) / self.tether_angle, -x[i_e] / sig / (1.0 - self.min_length)]
            what += [(f"phi_{j}", lambda x, i=i_p: f"{deg(x[i]):.1f} deg", f"|phi_j| < {deg(self.tether_angle):g} deg (singular at 90 deg)"),
                     (f"segment {j}'s length", lambda x, i=i_e, s=sig: f"{(s + x[i]) / s:.3f} of its unstretched length",
                      f"> {self.min_length:g} of the unstretched length")]
        for k, name in zip(range(model.idx_rates.start, model.idx_rates.stop), ("p", "q", "r")):
            ratios.append(ca.fabs(x[k]) / self.body_rate)
            what.append((name, lambda x, k=k: f"{x[k]:.3g} rad/s", f"|{name}| < {self.body_rate:g} rad/s (a tumble)"))
        return ca.Function("range_ratios", [x], [ca.vertcat(*ratios)], ["x"], ["r"]), tuple(what)


#: CVODES step budget per call after a failed run (the interval-by-interval retry and the bisection): near the
#: range's edge the guard's NaN is a recoverable failure, and CVODES would creep towards the edge until its budget.
_RETRY_STEPS = 20000
#: Smallest CVODES step (s; of the unit interval in the bisection) with the range checked: (first pass, after a failure).
#: Without a floor CVODES treats the guard's NaN as recoverable and creeps to the edge in steps down to 1e-17 s until
#: its budget is spent (a 30 deg elevator held until Theta passes 85 deg at 3.7 s: 22 s; 0.07-0.2 s with the floors,
#: 0.02 s unchecked). The first-pass floor leaves runs inside the range bitwise unchanged (tested; 1e-12 did not).
_MIN_STEP = (1e-13, 1e-9)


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


def _integrator(model: TetherModel, rhs_x, p_sym, grid, rtol, max_step, method="adams", max_steps=500000, min_step=0.0,
                compile_=False):
    # Scale the state so that one scalar absolute tolerance fits every unit (CVODES takes a scalar).
    scale = default_abstol(model) / 1e-12
    z = ca.SX.sym("z", model.nx)
    ode = ca.substitute(rhs_x, model.x_sym, z * scale) / scale
    if method == "dopri5" and (F := _dopri5.integrator(model.t_sym, z, p_sym, ode, grid, rtol, 1e-12, max_step, max_steps, min_step)):
        return F, scale
    method, dae = ("adams" if method == "dopri5" else method), {"x": z, "p": p_sym, "t": model.t_sym, "ode": ode}
    if compile_:  # the same expression as C (and its Jacobian, for BDF), cached on disk; None without a compiler
        e = ca.SX(0, 1)
        dae = _compiled.compiled(ca.Function("tether_ode", [model.t_sym, z, e, p_sym, e], [ode, e, e, e], ca.dyn_in(), ca.dyn_out())) or dae
    opts = {"abstol": 1e-12, "reltol": rtol, "max_num_steps": max_steps, "linear_multistep_method": method,
            "show_eval_warnings": False}  # the range guard's NaN (simulate's Notes) is an expected failure
    if method == "adams":  # non-stiff: the tether's axial and transverse modes are lightly damped oscillations to resolve
        opts["nonlinear_solver_iteration"] = "functional"
    if max_step is not None:
        opts["max_step_size"] = float(max_step)
    if min_step > 0:  # the range guard: a floor that stops CVODES creeping towards the range's edge (see _MIN_STEP);
        opts["min_step_size"] = float(min_step)  # its failures at the edge are expected and reported in the message
        opts["disable_internal_warnings"] = True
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
    stop_when: StopWhen | None = StopWhen(),
    compiled: bool = False,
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
    method : {"auto", "adams", "bdf", "dopri5"}
        CVODES multistep method. ``"adams"`` (functional iteration): the tether's axial and transverse
        modes are lightly damped oscillations that must be resolved anyway, so a non-stiff method is
        1.2x (n = 1) to 4x (n = 20) faster than BDF at the same tolerance. ``"bdf"`` (Newton iteration):
        closed loops made stiff by high feedback gains (a terminal LQ law near t_f). ``"auto"``:
        BDF for the embedded feedback laws, Adams otherwise. ``"dopri5"``: Dormand-Prince 5(4) compiled to C
        with the right-hand side (:mod:`tether_ocp._dopri5`; non-stiff runs; CVODES Adams without a compiler
        and for the retries after a failure; the same tolerances; bench/model.py measures it).
    progress : callable(str), optional
        Receives a line of progress now and then for long sampled runs.
    stop_when : StopWhen or None
        The model's range (angles in rad, rates in rad/s); a run that leaves it stops there. Default
        ``StopWhen()``: |Theta|, |phi_j| < 85 deg, body rates < 1 rad/s, segments longer than 0.1 of
        their length. ``None`` switches the check off: CVODES then runs until it gives up (up to
        500 000 steps per call), e.g. to integrate through a tumble on purpose.
    compiled : bool
        Integrate a C compilation of the right-hand side (and its Jacobian), built once per expression and
        cached on disk (:mod:`tether_ocp._compiled`; ``TETHER_OCP_CACHE`` sets the directory). Without a C
        compiler the interpreted one is used. See the Notes for when it pays.

    Returns
    -------
    Trajectory
        ``success`` False, with the part reached and a message, when the run leaves `stop_when`'s
        range (the message names the quantity, its value, the time and the range), when CVODES fails,
        or when a sampled controller raises or returns anything but a finite vector of ``nu`` inputs
        (the message names the controller's type, the time and what it returned or raised). Nothing
        is raised from inside the run: what was reached is kept. ``warnings`` name alpha, beta or a
        deflection beyond :data:`CREDIBLE_AERO_ANGLE` (the peak and its time).

    Raises
    ------
    ParameterError
        Bad arguments (checked before anything runs): a non-finite `x0`, a gain of the wrong
        shape, a bad grid, tolerance or method.

    Notes
    -----
    The range check costs nothing measurable (about 1 % on ``bench/model.py``) and leaves every run that stays inside
    bitwise as before: CVODES integrates ``if_else(all ratios < 1, f, NaN)``, equal to ``f`` inside. Outside, the NaN
    makes CVODES fail within a few steps of the crossing (not after up to 500 000 steps of a tumble); the run is
    integrated again interval by interval up to the failing one, and the crossing is located by bisection (to 2^-14 of
    an output interval): solve_ivp's terminal event without an event function, catching crossings between samples.

    ``compiled=True`` gives bitwise the same trajectory, 1.2-1.5x faster (two-orbit runs, n = 1 and 5:
    CasADi's per-call overhead and CVODES's own work dominate once f is compiled), after a build of
    2-15 s per expression on first use (n = 1-5; more for large n; the gains and limits are constants of the
    expression, so a new law or model means a new build): for sweeps over one model and law, or long runs.
    """
    if not isinstance(model, TetherModel):
        raise ParameterError(f"`model` must be a TetherModel; got {type(model).__name__}.")
    x0 = model.check_state(x0)  # refuses NaN/inf, naming the state
    t_final = as_float("t_final", t_final, positive=True, unit="s")
    if not 0 < as_float("rtol", rtol) < 1:
        raise ParameterError(f"`rtol` must be in (0, 1); got {rtol!r}.")
    method = check_choice("method", method, ("auto", "adams", "bdf", "dopri5"))
    if stop_when is not None and not isinstance(stop_when, StopWhen):
        raise ParameterError(f"`stop_when` must be a StopWhen or None; got {type(stop_when).__name__}.")
    if method == "auto":
        method = "bdf" if isinstance(controller, (StateFeedback, TimeVaryingFeedback)) else "adams"
    grid = _output_grid(t_final, t_eval, dt_output)
    if not isinstance(compiled, bool):
        raise ParameterError(f"`compiled` must be True or False; got {compiled!r}.")
    run = _Run(model, x0, grid, rtol, max_step, method, _time.perf_counter(), stop_when, compiled)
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
    """One simulation: the model, the start, the output grid, the integrator settings and the range."""

    def __init__(self, model, x0, grid, rtol, max_step, method, start, stop_when, compiled):
        self.model, self.x0, self.grid, self.rtol, self.max_step, self.method, self.start = model, x0, grid, rtol, max_step, method, start
        self.ratios, self.what = stop_when.checks(model) if stop_when is not None else (None, ())
        self.compiled = compiled

    def integrator(self, rhs, p_sym, grid, max_steps=500000):
        retry = max_steps == _RETRY_STEPS  # after a failure: interpreted (a one-off run would not repay the build)
        floor = _MIN_STEP[retry] if self.ratios is not None else 0.0
        method = "adams" if retry and self.method == "dopri5" else self.method  # dopri5's build would not pay off either
        return _integrator(self.model, rhs, p_sym, grid, self.rtol, self.max_step, method, max_steps, floor, self.compiled and not retry)

    def guarded(self, rhs):
        """`rhs` with one row NaN outside the range, so that CVODES stops at the crossing. For BDF the row is one whose
        Jacobian pattern holds every state the check reads: Newton's matrices, and so the steps, stay as without it."""
        if self.ratios is None:
            return rhs
        x = self.model.x_sym
        ratio, row = ca.mmax(self.ratios(x)), 0
        if self.method == "bdf":
            needs, pattern = ca.jacobian_sparsity(ratio, x).get_col(), ca.jacobian_sparsity(rhs, x)
            rows, cols = np.array(pattern.row(), dtype=int), np.array(pattern.get_col(), dtype=int)
            row = int(np.argmax(np.bincount(rows[np.isin(cols, needs)], minlength=rhs.numel())))
        return ca.vertcat(rhs[:row], ca.if_else(ratio < 1, rhs[row], np.nan), rhs[row + 1:])

    def outside(self, x, t: float) -> str:
        """The message for a state at (or beyond) the edge of the range, or '' when it is well inside."""
        r = np.array(self.ratios(x)).ravel() if self.ratios is not None else np.zeros(1)
        k = int(np.argmax(r))
        if not r[k] >= 1 - 1e-3:
            return ""
        name, show, rule = self.what[k]
        return f"{name} reached {show(x)} at t = {t:.1f} s, leaving the model's range {rule}; the run stopped there"

    def constant(self, u_const: np.ndarray) -> Trajectory:
        m = self.model
        rhs = self.guarded(m.xdot_expr)
        F, scale = self.integrator(rhs, m.u_sym, self.grid)
        res = _call(F, self.x0 / scale, u_const)
        if res is None:
            return self.partial(rhs, m.u_sym, u_const)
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
        rhs = self.guarded(ca.substitute(m.xdot_expr, m.u_sym, u_app))
        tv, p0 = isinstance(law, TimeVaryingFeedback), ca.SX.sym("p0", 0)
        F, scale = self.integrator(rhs, p0, self.grid)
        res = _call(F, self.x0 / scale, ca.DM.zeros(0))
        if res is None:
            return self.partial(rhs, p0, np.zeros(0), law, time_varying=tv)
        xs = np.vstack([self.x0, (np.array(res["xf"]).T * scale)])
        Uc = np.array([law.commanded(xk, tk) for xk, tk in zip(xs, self.grid)])
        Ua = np.array([law(tk, xk) for xk, tk in zip(xs, self.grid)])
        return self.finish(self.grid, xs, Ua, Uc, "time-varying state feedback" if tv else "continuous state feedback")

    def step_function(self, cache: dict, rhs, p_sym, h: float, time_varying: bool, max_steps=500000):
        """The (cached) integrator over one step of length h, with the start time as a parameter."""
        if h not in cache:
            tau0 = ca.SX.sym("tau0")
            shifted = ca.substitute(rhs, self.model.t_sym, self.model.t_sym + tau0) if time_varying else rhs
            cache[h] = self.integrator(shifted, ca.vertcat(p_sym, tau0), [0.0, h], max_steps)
        return cache[h]

    def reach(self, cache: dict, rhs, p_sym, p_val, x, t0: float, t1: float) -> tuple[float, np.ndarray]:
        """How far from (t0, x) towards t1 the integration gets: bisection on a time-scaled integrator."""
        if "scaled" not in cache:
            tau0, h = ca.SX.sym("tau0"), ca.SX.sym("h")
            scaled = h * ca.substitute(rhs, self.model.t_sym, tau0 + h * self.model.t_sym)
            cache["scaled"] = self.integrator(scaled, ca.vertcat(p_sym, tau0, h), [0.0, 1.0], _RETRY_STEPS)
        F, scale = cache["scaled"]
        lo, hi = t0, t1
        for _ in range(14):
            mid = 0.5 * (lo + hi)
            res = _call(F, x / scale, np.concatenate([p_val, [lo, mid - lo]]))
            if res is None:
                hi = mid
            else:
                lo, x = mid, np.array(res["xf"]).ravel() * scale
        return lo, x

    def sampled(self, controller, sample: float, limits, progress) -> Trajectory:
        m, t_final = self.model, self.grid[-1]
        samples = np.arange(0.0, t_final, sample)
        grid = np.unique(np.concatenate([self.grid, samples, [t_final]]))
        rhs = self.guarded(m.xdot_expr)
        cache, xs, Ua, Uc = {}, [self.x0], [], []
        x, k_sample, u_c = self.x0, 0, None
        for i in range(grid.size - 1):
            t0, t1 = grid[i], grid[i + 1]
            if k_sample < samples.size and abs(t0 - samples[k_sample]) <= 1e-9 * max(1.0, t_final):
                u_c, broke = _ask(controller, float(t0), x.copy(), m.nu)
                if broke:
                    return self.stopped(list(grid[: i + 1]), xs, Ua, Uc, broke)
                u_a = limits.clip(u_c) if limits is not None else u_c
                k_sample += 1
                if progress is not None and k_sample % 50 == 0:
                    progress(f"sample {k_sample} of {samples.size}, t = {t0:.0f} s, elapsed {_time.perf_counter() - self.start:.1f} s")
            Uc.append(u_c)
            Ua.append(u_a)
            F, scale = self.step_function(cache, rhs, m.u_sym, round(t1 - t0, 9), m.time_varying)
            res = _call(F, x / scale, np.concatenate([u_a, [t0]]))
            if res is None:
                t_stop, x_stop = self.reach(cache, rhs, m.u_sym, u_a, x, t0, t1)
                why = self.outside(x_stop, t_stop) or f"CVODES failed at t = {t_stop:.1f} s (on [{t0:.1f}, {t1:.1f}] s)"
                ts = list(grid[: i + 1]) + ([t_stop] if t_stop > t0 else [])
                return self.stopped(ts, xs + ([x_stop] if t_stop > t0 else []), Ua if t_stop > t0 else Ua[:-1],
                                    Uc if t_stop > t0 else Uc[:-1], why)
            x = np.array(res["xf"]).ravel() * scale
            xs.append(x)
        Uc.append(u_c)
        Ua.append(u_a)
        return self.finish(grid, np.array(xs), np.array(Ua), np.array(Uc), "sampled controller")

    def partial(self, rhs, p_sym, p_val, law=None, time_varying=False) -> Trajectory:
        """After a failed one-shot integration: integrate interval by interval, locate the stop, keep what was reached."""
        grid, cache, ts, xs, x = self.grid, {}, [0.0], [self.x0], self.x0
        tv, why = self.model.time_varying or time_varying, ""
        for i in range(grid.size - 1):
            F, scale = self.step_function(cache, rhs, p_sym, round(grid[i + 1] - grid[i], 9), tv, _RETRY_STEPS)
            res = _call(F, x / scale, np.concatenate([p_val, [grid[i]]]))
            if res is None:
                t_stop, x_stop = self.reach(cache, rhs, p_sym, p_val, x, grid[i], grid[i + 1])
                if t_stop > grid[i]:
                    ts.append(t_stop)
                    xs.append(x_stop)
                why = self.outside(x_stop, t_stop) or f"CVODES failed at t = {t_stop:.1f} s"
                break
            x = np.array(res["xf"]).ravel() * scale
            ts.append(grid[i + 1])
            xs.append(x)
        ts, xs = np.array(ts), np.array(xs)
        if law is not None:
            Uc = np.array([law.commanded(xk, tk) for xk, tk in zip(xs, ts)])
            Ua = np.array([law(tk, xk) for xk, tk in zip(xs, ts)])
        else:
            Uc = Ua = np.tile(p_val, (ts.size, 1))
        return self.finish(ts, xs, Ua, Uc, "partial", success=False, message=why or "CVODES failed")

    def stopped(self, grid, xs, Ua, Uc, message) -> Trajectory:
        """A sampled run that stopped at ``grid[-1]``: the reached part, its inputs (the last repeated) and outputs."""
        grid, xs = np.array(grid), np.atleast_2d(np.array(xs))
        if not Ua:  # stopped at the first sample: no input was applied
            nan = np.full((1, self.model.nu), np.nan)
            return self.finish(grid[:1], xs[:1], nan, nan, "sampled controller", success=False, message=message)
        Ua, Uc = np.array(Ua + Ua[-1:]), np.array(Uc + Uc[-1:])
        return self.finish(grid, xs, Ua, Uc, "sampled controller", success=False, message=message)

    def finish(self, grid, xs, Ua, Uc, kind, success=True, message=None) -> Trajectory:
        m = self.model
        wall = _time.perf_counter() - self.start
        outs = m.outputs.map(grid.size)(xs.T, Ua.T, grid[None, :])
        outputs = {name: (a.reshape(3, grid.size, m.n_segments).transpose(1, 0, 2) if name == "positions" else
                          a.T.copy() if name in _VECTOR_OUTPUTS else a.ravel())
                   for name, a in ((name, np.array(val)) for name, val in zip(m.outputs.name_out(), outs))}
        return Trajectory(t=grid, x=xs, u=Ua, u_commanded=Uc, outputs=outputs, state_names=m.state_names,
                          input_names=m.input_names, state_units=m.state_units, input_units=m.input_units, success=success,
                          message=message or f"integrated ({kind})", wall_time=wall, info={"kind": kind},
                          warnings=_credibility_warnings(m, grid, outputs, Ua))


def _credibility_warnings(model: TetherModel, t, outputs: dict, U: np.ndarray) -> tuple[str, ...]:
    """A warning for alpha, beta and each aerodynamic deflection whose peak exceeds CREDIBLE_AERO_ANGLE."""
    if not model.params.aerodynamics:
        return ()
    series = [("alpha", outputs["alpha"]), ("beta", outputs["beta"])]
    series += [(name, U[:, i]) for i, name in enumerate(model.input_names) if name.startswith("delta")]
    out = []
    for name, v in series:
        a = np.abs(np.asarray(v, dtype=float))
        if not np.any(a > CREDIBLE_AERO_ANGLE):
            continue
        k = int(np.nanargmax(a))
        out.append(f"{name} reached {np.degrees(v[k]):.0f} deg at t = {t[k]:.0f} s; the linear aerodynamics of Table 1 "
                   f"are credible to about {np.degrees(CREDIBLE_AERO_ANGLE):.0f} deg")
    return tuple(out)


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
