"""Bad-input rows of simulate, the feedback laws, ActuatorLimits and Trajectory (see tests/test_bad_input.py)."""

import numpy as np

from bad_input_table import Row, n1
from tether_ocp.simulation import StopWhen
from tether_ocp import ActuatorLimits, ParameterError, ShapeError, StateFeedback, TimeVaryingFeedback, Trajectory, simulate


def _x0(i=None, v=np.nan):
    m, eq, _ = n1()
    x = eq.x.copy()
    if i is not None:
        x[i] = v
    return x


def _sim(*args, **kw):
    m, eq, _ = n1()
    return simulate(m, *(args or (eq.x, 10.0)), **kw)


class _Bad:
    sample_time = 5.0

    def __init__(self, what):
        self.what = what

    def __call__(self, t, x):
        if self.what == "raise":
            raise RuntimeError("sensor lost")
        return None if self.what == "none" else np.array([np.nan, 0.0, 0.0])


def _tumble():
    m, eq, _ = n1()
    return simulate(m, _x0(m.idx_rates.start + 1, 0.9), 10.0, dt_output=1.0, stop_when=StopWhen(body_rate=0.1))


def _sf(K=None, **kw):
    m, eq, _ = n1()
    return StateFeedback(np.zeros((3, 12)) if K is None else K, eq.x, eq.u, **kw)


def _traj(**kw):
    base = dict(t=[0.0, 1.0], x=np.zeros((2, 1)), u=np.zeros((2, 1)), state_names=("a",), input_names=("c",))
    return Trajectory(**{**base, **kw})


ROWS = [
    Row("simulate", "NaN in x0", lambda: _sim(_x0(1), 10.0), ParameterError, r"finite.*theta_1"),
    Row("simulate", "x0 of the wrong shape", lambda: _sim(np.zeros(5), 10.0), ParameterError, "x"),
    Row("simulate", "t_final a string", lambda: _sim(_x0(), "10"), ParameterError, "`t_final` must be a positive finite number"),
    Row("simulate", "negative t_final", lambda: _sim(_x0(), -1.0), ParameterError, "`t_final`"),
    Row("simulate", "rtol a bool", lambda: _sim(rtol=True), ParameterError, "`rtol`"),
    Row("simulate", "unknown method", lambda: _sim(method="rk4"), ParameterError, "`method`"),
    Row("simulate", "t_eval not increasing", lambda: _sim(t_eval=[0.0, 6.0, 5.0, 10.0]), ParameterError, "`t_eval`"),
    Row("simulate", "a gain of the wrong shape", lambda: _sim(_x0(), 10.0, StateFeedback(np.zeros((3, 4)), np.zeros(4), np.zeros(3))),
        ParameterError, r"gain must be \(3, 12\)"),
    Row("simulate", "stop_when not a StopWhen", lambda: _sim(stop_when=85.0), ParameterError, "`stop_when`"),
    Row("simulate", "compiled not a bool", lambda: _sim(compiled="yes"), ParameterError, "`compiled` must be True or False"),
    Row("simulate", "a controller returning None", lambda: _sim(_x0(), 10.0, _Bad("none")), None, r"_Bad returned None at t = 0 s"),
    Row("simulate", "a controller returning NaN", lambda: _sim(_x0(), 10.0, _Bad("nan")), None, r"returned \[nan, 0.0, 0.0\]"),
    Row("simulate", "a controller raising", lambda: _sim(_x0(), 10.0, _Bad("raise")), None, "raised RuntimeError: sensor lost"),
    Row("simulate", "a run leaving the model's range", _tumble, None, r"q reached 0.9 rad/s at t = 0.0 s"),
    Row("StateFeedback", "NaN in K", lambda: _sf(np.full((3, 12), np.nan)), ParameterError, "`K` must be finite"),
    Row("StateFeedback", "K of the wrong shape", lambda: _sf(np.zeros((3, 11))), ParameterError, r"`K` must have shape \(3, 12\)"),
    Row("StateFeedback", "limits for the wrong number of inputs", lambda: _sf(limits=ActuatorLimits([0.0], [1.0])), ParameterError, "`limits`"),
    Row("TimeVaryingFeedback", "t_grid not increasing",
        lambda: TimeVaryingFeedback([1.0, 0.0], np.zeros((2, 1, 2)), np.zeros((2, 1)), np.zeros(2), np.zeros(1)), ParameterError, "`t_grid`"),
    Row("TimeVaryingFeedback", "inf in k_grid",
        lambda: TimeVaryingFeedback([0.0, 1.0], np.zeros((2, 1, 2)), np.array([[0.0], [np.inf]]), np.zeros(2), np.zeros(1)),
        ParameterError, "`k_grid` must be finite"),
    Row("TimeVaryingFeedback", "K_grid of the wrong shape",
        lambda: TimeVaryingFeedback([0.0, 1.0], np.zeros((2, 2, 2)), np.zeros((2, 1)), np.zeros(2), np.zeros(1)), ParameterError, "`K_grid`"),
    Row("TimeVaryingFeedback.from_lq", "a design with NaN gains",
        lambda: TimeVaryingFeedback.from_lq(type("LQ", (), {"t": np.array([0.0, 1.0]), "K_grid": np.full((2, 1, 2), np.nan),
                                                            "k_grid": np.zeros((2, 1))}), type("Eq", (), {"x": np.zeros(2), "u": np.zeros(1)})),
        ParameterError, "`K_grid` must be finite"),
    Row("TimeVaryingFeedback.tracking", "a gain that does not fit the plan",
        lambda: TimeVaryingFeedback.tracking(_traj(), np.zeros((1, 3)), np.zeros(1), np.zeros(1)), ParameterError,
        r"`K` must have shape \(nu, nx\) = \(1, 1\)"),
    Row("ActuatorLimits", "NaN bound", lambda: ActuatorLimits([np.nan], [1.0]), ParameterError, "`u_min`"),
    Row("ActuatorLimits", "u_min > u_max", lambda: ActuatorLimits([1.0], [0.0]), ParameterError, "`u_min` must be <= `u_max`"),
    Row("ActuatorLimits", "shapes differ", lambda: ActuatorLimits([0.0, 0.0], [1.0]), ParameterError, "same shape"),
    Row("Trajectory", "x rows do not match t", lambda: _traj(x=np.zeros((3, 1))), ShapeError, "one row per time sample"),
    Row("Trajectory", "too many state names", lambda: _traj(state_names=("a", "b")), ShapeError, "name the 1 states"),
    Row("Trajectory", "warnings not strings", lambda: _traj(warnings=(1,)), ParameterError, "`warnings`"),
    Row("Trajectory.state", "unknown name", lambda: _traj().state("z"), ParameterError, "state names"),
    Row("Trajectory.input", "unknown name", lambda: _traj().input("z"), ParameterError, "input names"),
]
