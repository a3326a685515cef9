"""Bad-input rows of tvlqr, the time-varying LQR along a plan (see tests/test_bad_input.py). Every row fails in the
argument checks, before any integration, so the file runs in well under a second."""

import numpy as np

from bad_input_table import Row, n1
from tether_ocp import ActuatorLimits, ParameterError, ShapeError, StateFeedback, Trajectory, tvlqr

NAN = float("nan")


def _plan(t=(0.0, 10.0, 20.0), x=None, u=None):
    m, eq, _ = n1()
    t = np.asarray(t, dtype=float)
    x = np.tile(eq.x, (t.size, 1)) if x is None else x
    u = np.tile(eq.u, (t.size, 1)) if u is None else u
    return Trajectory(t, x, u, m.state_names, m.input_names)


def _call(**kw):
    m, eq, _ = n1()
    args = dict(model=m, plan=_plan(), Q=np.eye(m.nx), R=np.eye(m.nu)) | kw
    return lambda: tvlqr(args.pop("model"), args.pop("plan"), args.pop("Q"), args.pop("R"), **args)


def _thrust_plan():
    m, eq, _ = n1("thrust")
    return Trajectory(np.array([0.0, 10.0, 20.0]), np.tile(eq.x, (3, 1)), np.tile(eq.u, (3, 1)), m.state_names, m.input_names)


def _x_nan():
    m, eq, _ = n1()
    x = np.tile(eq.x, (3, 1))
    x[1, 4] = NAN
    return x


ROWS = [
    Row("tvlqr", "model not a TetherModel", _call(model="model"), ParameterError, "`model` must be a TetherModel"),
    Row("tvlqr", "plan not a Trajectory", _call(plan=np.zeros((3, 12))), ParameterError, "`plan` must be a Trajectory"),
    Row("tvlqr", "plan with one time", lambda: _call(plan=_plan(t=(0.0,), x=n1()[1].x[None], u=n1()[1].u[None]))(),
        ParameterError, r"`plan.t` must be finite and strictly increasing with at least 2"),
    Row("tvlqr", "plan times not increasing", lambda: _call(plan=_plan(t=(0.0, 20.0, 10.0)))(), ParameterError,
        "strictly increasing"),
    Row("tvlqr", "NaN in the plan's states", lambda: _call(plan=_plan(x=_x_nan()))(), ParameterError, r"`plan.x`.*finite"),
    Row("tvlqr", "a plan of the thrust model (6 inputs) for the aero model", lambda: _call(plan=_thrust_plan())(), ShapeError,
        r"`plan.u` must have shape \(3, 3\)"),
    Row("tvlqr", "Q of the wrong shape", _call(Q=np.eye(11)), ShapeError, "`Q`"),
    Row("tvlqr", "Q not PSD", _call(Q=-np.eye(12)), ParameterError, "`Q` must be positive semidefinite"),
    Row("tvlqr", "R singular", _call(R=np.zeros((3, 3))), ParameterError, "`R`"),
    Row("tvlqr", "S_f not symmetric", _call(S_f=np.triu(np.ones((12, 12)))), ParameterError, "`S_f`"),
    Row("tvlqr", "limits not ActuatorLimits", _call(limits=(0.1, 0.1, 0.1)), ParameterError, "`limits` must be an ActuatorLimits"),
    Row("tvlqr", "limits on 6 inputs", _call(limits=ActuatorLimits.symmetric(np.ones(6))), ParameterError, "on 3 inputs"),
    Row("tvlqr", "after with the wrong gain shape", _call(after=StateFeedback(np.zeros((3, 3)), np.zeros(3), np.zeros(3))),
        ParameterError, r"`after` must be a StateFeedback with a \(3, 12\) gain"),
    Row("tvlqr", "unknown reference", _call(reference="spline"), ParameterError, "`reference`"),
    Row("tvlqr", "unknown u_hold", _call(u_hold="cubic"), ParameterError, "`u_hold`"),
    Row("tvlqr", "unknown method", _call(method="euler"), ParameterError, "`method`"),
    Row("tvlqr", "non-positive max_step", _call(max_step=0.0), ParameterError, "`max_step` must be a positive"),
    Row("tvlqr", "rtol of 1", _call(rtol=1.0), ParameterError, r"`rtol` must be in \(0, 1\)"),
    Row("tvlqr", "plan_law with the wrong gain shape", _call(plan_law=StateFeedback(np.zeros((3, 3)), np.zeros(3), np.zeros(3))),
        ParameterError, r"`plan_law` must be a StateFeedback or TimeVaryingFeedback with a \(3, 12\) gain"),
    Row("tvlqr", "plan_law with the linear reference", lambda: _call(plan_law=StateFeedback(np.zeros((3, 12)), n1()[1].x, n1()[1].u),
                                                                     reference="linear")(), ParameterError, r"with reference='integrate'"),
]
