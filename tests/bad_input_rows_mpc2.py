"""Bad-input rows of the pre-stabilised MPC (issue 12): PrestabilisedMPC and sampled_lqr_gain, on a double integrator;
and LinearMPC's `solver` choice (issue 14)."""

from __future__ import annotations

import numpy as np

from bad_input_table import Row
from tether_ocp import ControlDesignError, ParameterError, ShapeError
from tether_ocp.linearization import LinearSystem
from tether_ocp.mpc import LinearMPC
from tether_ocp.prestabilised_mpc import PrestabilisedMPC, sampled_lqr_gain, shrinking_blocks

NAN, INF = float("nan"), float("inf")
I2, I1 = np.eye(2), np.eye(1)
A2, B2 = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
LIN = LinearSystem(A=A2, B=B2, x_eq=np.zeros(2), u_eq=np.zeros(1), state_names=("p", "v"), input_names=("a",))


def _pre(**kw):
    args = dict(lin=LIN, Q=I2, R=I1, S_f=I2, z_f=np.zeros(2), eq=(np.zeros(2), np.zeros(1)), t_f=2.0, dt=0.1,
                limits=(np.array([-1.0]), np.array([1.0])), x_min=np.full(2, -np.inf)) | kw
    return lambda: PrestabilisedMPC(**args)


def _gain(**kw):
    args = dict(A=A2, B=B2, Q=I2, R=I1, dt=0.1) | kw
    return lambda: sampled_lqr_gain(**args)


E = "prestabilised_mpc.PrestabilisedMPC"
G = "prestabilised_mpc.sampled_lqr_gain"
B = "prestabilised_mpc.shrinking_blocks"
ROWS = [
    Row(E, "not a LinearSystem", _pre(lin="lin"), ParameterError, r"`lin` must be a LinearSystem"),
    Row(E, "NaN dt", _pre(dt=NAN), ParameterError, r"`dt` must be a positive finite number"),
    Row(E, "negative t_f", _pre(t_f=-1.0), ParameterError, r"`t_f` must be a positive"),
    Row(E, "indefinite Q", _pre(Q=-I2), ParameterError, r"`Q` must be positive semidefinite"),
    Row(E, "singular R", _pre(R=np.zeros((1, 1))), ParameterError, r"`R` must be positive definite"),
    Row(E, "S_f of the wrong shape", _pre(S_f=np.eye(3)), ShapeError, r"`S_f` must have shape"),
    Row(E, "z_f with NaN", _pre(z_f=np.array([NAN, 0.0])), ParameterError, r"`z_f`"),
    Row(E, "u_eq outside the limits", _pre(limits=(np.array([0.5]), np.array([1.0]))), ParameterError, r"`u_eq` must lie within"),
    Row(E, "boolean block", _pre(block=True), ParameterError, r"`block` must be an integer"),
    Row(E, "zero block", _pre(block=0), ParameterError, r"`block` must be"),
    Row(E, "block lengths not summing to n_samples", _pre(block=[10, 5]), ParameterError, r"`block` lengths must sum to n_samples = 20"),
    Row(E, "a zero block length", _pre(block=[20, 0]), ParameterError, r"`block` must be"),
    Row(E, "zero check_every", _pre(check_every=0), ParameterError, r"`check_every` must be"),
    Row(E, "unknown inner law", _pre(inner="pid"), ParameterError, r"`inner` must be one of"),
    Row(E, "K with terminal_lq", _pre(inner="terminal_lq", K=np.ones((1, 2))), ParameterError, r"`K` applies to `inner`=.lqr. only"),
    Row(E, "indefinite inner Q", _pre(inner_weights=(-I2, I1)), ParameterError, r"`inner_weights\[0\]` must be positive semidefinite"),
    Row(E, "K of the wrong shape", _pre(K=np.ones((2, 2))), ShapeError, r"`K` must have shape"),
    Row(E, "destabilising K", _pre(K=np.array([[-1.0, -1.0]])), ControlDesignError, r"`K` must stabilise"),
    Row(E, "inner_weights not a pair", _pre(inner_weights=I2), ParameterError, r"`inner_weights` must be a pair"),
    Row(E, "zero state scale", _pre(state_scale=np.array([0.0, 1.0])), ParameterError, r"`state_scale` entries must be positive"),
    Row(E, "negative eps_abs", _pre(eps_abs=-1e-5), ParameterError, r"`eps_abs`"),
    Row(E, "zero max_iter", _pre(max_iter=0), ParameterError, r"`max_iter`"),
    Row(G, "NaN in A", _gain(A=np.array([[NAN, 1.0], [0.0, 0.0]])), ParameterError, r"`A` must be finite"),
    Row(G, "B of the wrong shape", _gain(B=np.ones((3, 1))), ShapeError, r"`B` must have shape"),
    Row(G, "indefinite Q", _gain(Q=-I2), ParameterError, r"`Q` must be positive semidefinite"),
    Row(G, "singular R", _gain(R=np.zeros((1, 1))), ParameterError, r"`R` must be positive definite"),
    Row(G, "zero dt", _gain(dt=0.0), ParameterError, r"`dt` must be a positive"),
    Row(G, "unstabilizable pair", _gain(A=np.diag([1.0, -1.0])), ControlDesignError, r"no stabilizing discrete Riccati"),
    Row(B, "more blocks than samples", lambda: shrinking_blocks(5, 6), ParameterError, r"`n_blocks` must be at most"),
    Row(B, "zero blocks", lambda: shrinking_blocks(5, 0), ParameterError, r"`n_blocks` must be"),
    Row(B, "float samples", lambda: shrinking_blocks(5.5, 2), ParameterError, r"`n_samples` must be an integer"),
    # LinearMPC's solver (its other rows are in bad_input_rows_laws.py)
    Row("mpc.LinearMPC", "unknown solver", lambda: LinearMPC(A2, B2, I2, I1, dt=0.1, horizon=5, x_eq=np.zeros(2), u_eq=np.zeros(1),
                                                             solver="qpoases"), ParameterError, r"`solver` must be one of 'daqp', 'osqp'"),
    Row("mpc.LinearMPC", "solver not a string", lambda: LinearMPC(A2, B2, I2, I1, dt=0.1, horizon=5, x_eq=np.zeros(2),
                                                                  u_eq=np.zeros(1), solver=None), ParameterError, r"`solver` must be one of"),
]
