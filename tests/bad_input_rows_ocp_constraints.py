"""Bad-input rows of the stabilised OCP (issue 12): AngleOfAttackBounds, the inner gain, the control hold, the
n_intervals alias, interval_defects. The OCP rows use a 2-state LinearSystem with N <= 4 (about a second)."""

from __future__ import annotations

import numpy as np

from bad_input_table import Row, n1
from tether_ocp import ParameterError, ShapeError
from tether_ocp.linearization import LinearSystem
from tether_ocp.ocp import AngleOfAttackBounds, OCPOptions, OCPSpec, interval_defects, radau_iia, refine_substeps, resolve_inner_gain, solve_ocp

NAN = float("nan")
I2, I1 = np.eye(2), np.eye(1)
LIN = LinearSystem(A=np.array([[0.0, 1.0], [0.0, 0.0]]), B=np.array([[0.0], [1.0]]), x_eq=np.zeros(2), u_eq=np.zeros(1),
                   state_names=("p", "v"), input_names=("a",))


def _spec(**kw):
    return OCPSpec(**(dict(t_f=1.0, n_intervals=4, x0=np.zeros(2), x_eq=np.zeros(2), u_eq=np.zeros(1), Q=I2, R=I1, S_f=I2,
                           z_f=np.array([1.0, 0.0])) | kw))


def _ocp(**kw):
    return lambda: solve_ocp(LIN, _spec(**kw), diagnose=False)


def _solved():
    spec = _spec()
    return spec, solve_ocp(LIN, spec)


ROWS = [
    Row("AngleOfAttackBounds", "on a LinearSystem (no alpha, beta outputs)", _ocp(constraints=(AngleOfAttackBounds(),)),
        ParameterError, r"`AngleOfAttackBounds` needs a TetherModel"),
    Row("AngleOfAttackBounds", "negative limit", _ocp(constraints=(AngleOfAttackBounds(limit=-0.1),)), ParameterError,
        r"`AngleOfAttackBounds.limit` must be"),
    Row("AngleOfAttackBounds", "NaN limit", _ocp(constraints=(AngleOfAttackBounds(limit=NAN),)), ParameterError,
        r"`AngleOfAttackBounds.limit`"),
    Row("ocp.OCPSpec", "inner gain of the wrong shape", _ocp(inner_gain=np.zeros((2, 2))), ShapeError, r"`spec.inner_gain` must have shape \(1, 2\)"),
    Row("ocp.OCPSpec", "NaN in the inner gain", lambda: _spec(inner_gain=np.array([[NAN, 0.0]])), ParameterError,
        r"`spec.inner_gain` must be a finite matrix"),
    Row("ocp.OCPSpec", "unknown inner gain name", lambda: _spec(inner_gain="pid"), ParameterError, r"`spec.inner_gain` must be a gain matrix"),
    Row("ocp.OCPSpec", "n_intervals and N disagree", lambda: _spec(N=5), ParameterError, r"`spec.n_intervals` and its alias `N` must agree"),
    Row("ocp.OCPSpec", "no interval count", lambda: _spec(n_intervals=None), ParameterError, r"`spec.n_intervals` \(or its alias `N`\) is required"),
    Row("ocp.OCPSpec", "zero intervals", lambda: _spec(n_intervals=0), ParameterError, r"`spec.n_intervals` must be an integer >= 1"),
    Row("ocp.OCPOptions", "unknown control hold", lambda: OCPOptions(control_hold="cubic"), ParameterError, r"`spec.control_hold` must be one of"),
    Row("ocp.resolve_inner_gain", "'lqr' on a LinearSystem", lambda: resolve_inner_gain(LIN, _spec(inner_gain="lqr")), ParameterError,
        r"`spec.inner_gain='lqr'` needs a TetherModel"),
    Row("ocp.radau_iia", "degree 0", lambda: radau_iia(0), ParameterError, r"`degree` must be an integer in 1\.\.9"),
    Row("interval_defects", "a result of another problem", lambda: interval_defects(n1()[0], *_solved()), ParameterError,
        r"`result.x` must have shape \(5, 12\)"),
    Row("interval_defects", "a loose tolerance", lambda: interval_defects(n1()[0], *_solved(), rtol=1e-3), ParameterError,
        r"`rtol` must be in \(0, 1e-6\]"),
    Row("interval_defects", "a LinearSystem", lambda: interval_defects(LIN, *_solved()), ParameterError, r"`model` must be a TetherModel"),
    Row("refine_substeps", "a negative tolerance", lambda: refine_substeps(n1()[0], *_solved(), -0.01), ParameterError,
        r"`max_defect` must be a positive share"),
    Row("refine_substeps", "a tolerance for a state the model lacks", lambda: refine_substeps(n1()[0], *_solved(), {"x_9": 0.01}),
        ParameterError, r"`max_defect` must be a positive share.*x_9"),
    Row("refine_substeps", "max_substeps below the spec's", lambda: refine_substeps(n1()[0], *_solved(), 0.01, max_substeps=0),
        ParameterError, r"`max_substeps` must be an int >= spec.options.substeps"),
    Row("refine_substeps", "a result where the spec goes", lambda: refine_substeps(n1()[0], _solved()[1], _solved()[1], 0.01),
        ParameterError, r"`spec` and `result` must be an OCPSpec and its OCPResult"),
]
