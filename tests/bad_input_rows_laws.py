"""Bad-input rows of the control laws (issue 13): lqr, bryson, finite_horizon_lq, polynomial_tracking_lq, the OCP
(solve_ocp, OCPSpec, OCPOptions and its constraints) and the two MPCs. Every OCP row is a 2-state LinearSystem with
N <= 5, so the whole file runs in about a second."""

from __future__ import annotations

import numpy as np

from bad_input_table import Row
from tether_ocp import ControlDesignError, ParameterError, ShapeError, bryson, finite_horizon_lq, lqr, polynomial_tracking_lq
from tether_ocp.linearization import LinearSystem
from tether_ocp.mpc import LinearMPC
from tether_ocp.ocp import ControlBounds, OCPOptions, OCPSpec, TensionBounds, TerminalTarget, TetherSlack, solve_ocp
from tether_ocp.shrinking_mpc import ShrinkingHorizonMPC
from tether_ocp.weights import target_weighted

NAN, INF = float("nan"), float("inf")
I2, I1 = np.eye(2), np.eye(1)
A2, B2 = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])  # a double integrator
A_UNC = np.diag([1.0, -1.0])  # the unstable mode 1/s is not reached by B2
LIN = LinearSystem(A=A2, B=B2, x_eq=np.zeros(2), u_eq=np.zeros(1), state_names=("p", "v"), input_names=("a",))


def _lqr(**kw):
    args = dict(A=A2, B=B2, Q=I2, R=I1) | kw
    return lambda: lqr(args["A"], args["B"], args["Q"], args["R"])


def _fh(**kw):
    args = dict(A=A2, B=B2, Q=I2, R=I1, S_f=I2, z_f=np.zeros(2), t_f=10.0) | kw
    return lambda: finite_horizon_lq(args.pop("A"), args.pop("B"), args.pop("Q"), args.pop("R"), **args)


def _poly(**kw):
    args = dict(A=A2, B=B2, Q=I2, R=I1, S_f=I2, z_f=np.zeros(2), t_f=10.0, z_r_coeffs=np.zeros((2, 2))) | kw
    return lambda: polynomial_tracking_lq(args.pop("A"), args.pop("B"), args.pop("Q"), args.pop("R"), **args)


def _spec(**kw):
    return OCPSpec(**(dict(t_f=1.0, N=4, x0=np.zeros(2), x_eq=np.zeros(2), u_eq=np.zeros(1), Q=I2, R=I1, S_f=I2,
                           z_f=np.array([1.0, 0.0])) | kw))


def _ocp(**kw):
    return lambda: solve_ocp(LIN, _spec(**kw), diagnose=False)


def _mpc(**kw):
    args = dict(A=A2, B=B2, Q=I2, R=I1, dt=0.1, horizon=5, x_eq=np.zeros(2), u_eq=np.zeros(1)) | kw
    return lambda: LinearMPC(args.pop("A"), args.pop("B"), args.pop("Q"), args.pop("R"), **args)


def _shrinking(**kw):
    args = dict(lin=LIN, Q=I2, R=I1, S_f=I2, z_f=np.zeros(2), eq=(np.zeros(2), np.zeros(1)), t_f=1.0, dt=0.1,
                limits=(np.array([-1.0]), np.array([1.0])), x_min=np.full(2, -np.inf)) | kw
    return lambda: ShrinkingHorizonMPC(**args)


def _tension_on_linear():
    return solve_ocp(LIN, _spec(constraints=(TensionBounds(0.0, 1e3),)))


ROWS = [
    # lqr
    Row("lqr", "NaN in A", _lqr(A=np.array([[NAN, 1.0], [0.0, 0.0]])), ParameterError, r"`A` must be finite"),
    Row("lqr", "inf in B", _lqr(B=np.array([[0.0], [INF]])), ParameterError, r"`B` must be finite"),
    Row("lqr", "B of the wrong shape", _lqr(B=np.ones((3, 1))), ShapeError, r"`B` must have shape"),
    Row("lqr", "string Q", _lqr(Q="eye"), ParameterError, r"`Q` must be"),
    Row("lqr", "boolean R", _lqr(R=np.array([[True]])), ParameterError, r"`R` must be .*boolean"),
    Row("lqr", "indefinite Q", _lqr(Q=-I2), ParameterError, r"`Q` must be positive semidefinite"),
    Row("lqr", "non-symmetric Q", _lqr(Q=np.array([[1.0, 2.0], [0.0, 1.0]])), ParameterError, r"`Q` must be symmetric"),
    Row("lqr", "singular R", _lqr(R=np.zeros((1, 1))), ParameterError, r"`R` must be positive definite"),
    Row("lqr", "unstabilizable pair", _lqr(A=A_UNC), ControlDesignError, r"stabiliz"),
    # bryson
    Row("bryson", "NaN bound", lambda: bryson([NAN, 1.0], [1.0]), ParameterError, r"`max_state` entries must be positive"),
    Row("bryson", "negative bound", lambda: bryson([1.0], [-1.0]), ParameterError, r"`max_control` entries must be positive"),
    Row("bryson", "infinite control bound", lambda: bryson([1.0], [INF]), ParameterError, r"`max_control` entries must be positive and finite"),
    Row("bryson", "string bound", lambda: bryson("1", [1.0]), ParameterError, r"`max_state`"),
    Row("target_weighted", "non-square S", lambda: target_weighted(np.ones((2, 3)), np.array([True, False]), 5.0), ShapeError,
        r"`S` must be square; got shape \(2, 3\)"),
    Row("target_weighted", "target of the wrong length", lambda: target_weighted(I2, np.array([True]), 5.0), ShapeError,
        r"`target` must be a boolean array of shape \(2,\); got bool of shape \(1,\)"),
    Row("target_weighted", "target not boolean", lambda: target_weighted(I2, np.array([1, 0]), 5.0), ShapeError,
        r"`target` must be a boolean array of shape \(2,\); got int64"),
    Row("target_weighted", "negative scale", lambda: target_weighted(I2, np.array([True, False]), -1.0), ParameterError,
        r"`scale` must be a positive finite number; got -1.0"),
    Row("bryson", "2-D bounds", lambda: bryson(np.ones((2, 2)), [1.0]), ShapeError, r"`max_state` must be a non-empty 1-D"),
    # finite_horizon_lq
    Row("finite_horizon_lq", "NaN t_f", _fh(t_f=NAN), ParameterError, r"`t_f`"),
    Row("finite_horizon_lq", "boolean t_f", _fh(t_f=True), ParameterError, r"`t_f`"),
    Row("finite_horizon_lq", "z_f of the wrong shape", _fh(z_f=np.zeros(3)), ShapeError, r"`z_f`"),
    Row("finite_horizon_lq", "indefinite S_f", _fh(S_f=-I2), ParameterError, r"`S_f` must be positive semidefinite"),
    Row("finite_horizon_lq", "indefinite R", _fh(R=-I1), ParameterError, r"`R` must be positive definite"),
    Row("finite_horizon_lq", "string method", _fh(method="fast"), ParameterError, r"`method` must be one of"),
    Row("finite_horizon_lq", "unreachable unstable mode over 400 s (overflow)", _fh(A=np.diag([1.0, -1.0]), t_f=400.0, S_f=I2),
        None, r"overflowed: S.* not finite at t = .*unstable mode the input cannot reach"),
    # polynomial_tracking_lq
    Row("polynomial_tracking_lq", "NaN coefficient", _poly(z_r_coeffs=np.array([[NAN, 0.0], [0.0, 0.0]])), ParameterError, r"`z_r_coeffs`"),
    Row("polynomial_tracking_lq", "coefficients of the wrong width", _poly(z_r_coeffs=np.zeros((2, 3))), ShapeError, r"`z_r_coeffs`"),
    Row("polynomial_tracking_lq", "non-symmetric Q", _poly(Q=np.array([[1.0, 2.0], [0.0, 1.0]])), ParameterError, r"`Q` must be symmetric"),
    Row("polynomial_tracking_lq", "unreachable unstable mode over 400 s (overflow)", _poly(A=np.diag([1.0, -1.0]), t_f=400.0),
        None, r"overflowed.*unstable mode the input cannot reach"),
    # OCPSpec
    Row("OCPSpec", "NaN t_f", lambda: _spec(t_f=NAN), ParameterError, r"`spec.t_f` must be a positive finite number"),
    Row("OCPSpec", "float N", lambda: _spec(N=4.0), ParameterError, r"`spec.N` must be an integer"),
    Row("OCPSpec", "boolean N", lambda: _spec(N=True), ParameterError, r"`spec.N` must be an integer"),
    Row("OCPSpec", "NaN tol", lambda: _spec(tol=NAN), ParameterError, r"`spec.tol` must be a positive finite number"),
    Row("OCPSpec", "options not an OCPOptions", lambda: _spec(options={"tol": 1e-6}), ParameterError, r"`spec.options` must be an OCPOptions"),
    # OCPOptions
    Row("ocp.OCPOptions", "NaN tol", lambda: OCPOptions(tol=NAN), ParameterError, r"`spec.tol`"),
    Row("ocp.OCPOptions", "negative max_iter", lambda: OCPOptions(max_iter=-1), ParameterError, r"`spec.max_iter` must be an integer >= 0"),
    Row("ocp.OCPOptions", "boolean max_iter", lambda: OCPOptions(max_iter=True), ParameterError, r"`spec.max_iter`"),
    Row("ocp.OCPOptions", "NaN substeps", lambda: OCPOptions(substeps=NAN), ParameterError, r"`spec.substeps` must be an integer"),
    Row("ocp.OCPOptions", "degree 0", lambda: OCPOptions(degree=0), ParameterError, r"`spec.degree` must be an integer in 1\.\.9"),
    Row("ocp.OCPOptions", "string integrator", lambda: OCPOptions(integrator="euler"), ParameterError, r"`spec.integrator` must be one of"),
    Row("ocp.OCPOptions", "unknown derivatives", lambda: OCPOptions(derivatives="sx"), ParameterError, r"`spec.derivatives` must be one of"),
    Row("ocp.OCPOptions", "unknown Ipopt option", lambda: OCPOptions(ipopt_options={"no_such_option": 1}), ParameterError,
        r"`spec.ipopt_options`.*'no_such_option'.*No such IPOPT option"),
    Row("ocp.OCPOptions", "ill-typed Ipopt option", lambda: OCPOptions(ipopt_options={"max_iter": "many"}), ParameterError,
        r"`spec.ipopt_options`.*'max_iter'.*type mismatch"),
    Row("ocp.OCPOptions", "Ipopt option value out of range", lambda: OCPOptions(ipopt_options={"tol": -1.0}), ParameterError,
        r"'tol'.*not a valid setting"),
    # solve_ocp
    Row("solve_ocp", "indefinite Q", _ocp(Q=-I2), ParameterError, r"`spec.Q` must be positive semidefinite; its smallest eigenvalue is -1"),
    Row("solve_ocp", "non-symmetric Q with an indefinite symmetric part", _ocp(Q=np.array([[1.0, 3.0], [1.0, 1.0]])), ParameterError,
        r"`spec.Q` must be symmetric"),
    Row("solve_ocp", "singular R", _ocp(R=np.zeros((1, 1))), ParameterError, r"`spec.R` must be positive definite"),
    Row("solve_ocp", "indefinite S_f", _ocp(S_f=np.diag([1.0, -1.0])), ParameterError, r"`spec.S_f` must be positive semidefinite"),
    Row("solve_ocp", "NaN in S_f", _ocp(S_f=np.diag([1.0, NAN])), ParameterError, r"`spec.S_f` must be finite"),
    Row("solve_ocp", "x0 of the wrong shape", _ocp(x0=np.zeros(3)), ShapeError, r"`spec.x0` must have shape \(2,\)"),
    Row("solve_ocp", "model not a model", lambda: solve_ocp("lin", _spec()), ParameterError, r"`model` must be a TetherModel or a LinearSystem"),
    Row("solve_ocp", "terminal target out of reach within tight control bounds",
        _ocp(constraints=(ControlBounds([-0.1], [0.1]), TerminalTarget(("p",)))), None, r"Infeasible_Problem_Detected; worst-violated constraint: terminal"),
    Row("solve_ocp", "two control bounds that exclude each other",
        _ocp(constraints=(ControlBounds([-0.1], [0.1]), ControlBounds([0.5], [1.0], name="push"))), ParameterError,
        r"`control_bounds` and `push`|`push` and `control_bounds`"),
    # the constraints
    Row("ControlBounds", "NaN bound", _ocp(constraints=(ControlBounds([NAN], [1.0]),)), ParameterError, r"`ControlBounds.u_min` must not hold NaN"),
    Row("ControlBounds", "bounds of the wrong length", _ocp(constraints=(ControlBounds([-1.0, -1.0], [1.0, 1.0]),)), ShapeError,
        r"`ControlBounds.u_min` must have shape \(1,\)"),
    Row("ControlBounds", "u_min > u_max", _ocp(constraints=(ControlBounds([1.0], [-1.0]),)), ParameterError,
        r"`ControlBounds.u_min` must be <= `ControlBounds.u_max`"),
    Row("ControlBounds", "string bound", _ocp(constraints=(ControlBounds("low", [1.0]),)), ParameterError, r"`ControlBounds.u_min`"),
    Row("TetherSlack", "a slack constraint given as a string", _ocp(constraints=("slack",)), ParameterError,
        r"`spec.constraints` items must be ControlBounds, TetherSlack"),
    Row("TensionBounds", "NaN t_max", _ocp(constraints=(TensionBounds(0.0, NAN),)), ParameterError, r"`TensionBounds.t_max`"),
    Row("TensionBounds", "t_min > t_max", _ocp(constraints=(TensionBounds(10.0, 1.0),)), ParameterError, r"t_min <= t_max"),
    Row("TensionBounds", "on a LinearSystem (no segments)", _tension_on_linear, ParameterError, r"`TensionBounds` needs a TetherModel"),
    Row("TerminalTarget", "unknown state name", _ocp(constraints=(TerminalTarget(("theta_1",)),)), ParameterError,
        r"`TerminalTarget.states` must be state names"),
    # LinearMPC
    Row("mpc.LinearMPC", "NaN dt", _mpc(dt=NAN), ParameterError, r"`dt` must be a positive finite number"),
    Row("mpc.LinearMPC", "boolean horizon", _mpc(horizon=True), ParameterError, r"`horizon` must be an integer"),
    Row("mpc.LinearMPC", "indefinite Q", _mpc(Q=-I2), ParameterError, r"`Q` must be positive semidefinite"),
    Row("mpc.LinearMPC", "singular R", _mpc(R=np.zeros((1, 1))), ParameterError, r"`R` must be positive definite"),
    Row("mpc.LinearMPC", "u_eq outside the bounds", _mpc(u_min=[0.5], u_max=[1.0]), ParameterError, r"`u_eq` must lie within"),
    Row("mpc.LinearMPC", "string warm_start", _mpc(warm_start="cold"), ParameterError, r"`warm_start` must be one of"),
    Row("mpc.LinearMPC", "Q of the wrong shape", _mpc(Q=np.eye(3)), ShapeError, r"`Q` must have shape \(2, 2\)"),
    # ShrinkingHorizonMPC
    Row("shrinking_mpc.ShrinkingHorizonMPC", "NaN t_f", _shrinking(t_f=NAN), ParameterError, r"`t_f` must be a positive finite number"),
    Row("shrinking_mpc.ShrinkingHorizonMPC", "indefinite Q", _shrinking(Q=-I2), ParameterError, r"`Q` must be positive semidefinite"),
    Row("shrinking_mpc.ShrinkingHorizonMPC", "indefinite S_f", _shrinking(S_f=-I2), ParameterError, r"`S_f` must be positive semidefinite"),
    Row("shrinking_mpc.ShrinkingHorizonMPC", "R of the wrong shape", _shrinking(R=np.eye(2)), ShapeError, r"`R` must have shape \(1, 1\)"),
    Row("shrinking_mpc.ShrinkingHorizonMPC", "lin not a LinearSystem", _shrinking(lin="lin"), ParameterError, r"`lin` must be a LinearSystem"),
    Row("shrinking_mpc.ShrinkingHorizonMPC", "u_min > u_max", _shrinking(limits=(np.array([1.0]), np.array([-1.0]))), ParameterError,
        r"`u_min` must be <= `u_max`"),
]

