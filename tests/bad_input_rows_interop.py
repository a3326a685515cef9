"""Bad-input rows of the interop and export entries (issue 16): lqr called with a system, LinearSystem.to_control /
from_control, TetherModel.state, SystemParams.replace, the Trajectory exporters and the command line's helpers.
Every row is a 1- or 2-state system or the cached n = 1 model, so the file runs in well under a second."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bad_input_table import Row, n1
from tether_ocp import ParameterError, Trajectory, build_model, lqr, paper_1994
from tether_ocp.cli import list_studies
from tether_ocp.linearization import LinearSystem

I2, I1 = np.eye(2), np.eye(1)
LIN = LinearSystem(A=[[0.0, 1.0], [0.0, 0.0]], B=[[0.0], [1.0]], x_eq=np.zeros(2), u_eq=np.zeros(1), state_names=("p", "v"),
                   input_names=("a",))
TRAJ = Trajectory(t=[0.0, 1.0], x=[[0.0], [1.0]], u=[[0.0], [0.0]], state_names=("s",), input_names=("f",))
MISSING = Path("/nonexistent-tether-ocp-dir/file")


def _control():
    import control
    return control


ROWS = [
    Row("lqr", "system with Q only", lambda: lqr(LIN, I2), ParameterError, r"`R` is required"),
    Row("lqr", "system with four weights", lambda: lqr(LIN, I2, I1, np.zeros((2, 1)), np.zeros((2, 1))), ParameterError,
        r"takes three weights after the system"),
    Row("lqr", "system with Q of the wrong shape", lambda: lqr(LIN, np.eye(3), I1), ValueError, r"`Q` must have shape \(2, 2\)"),
    Row("lqr", "matrices without R", lambda: lqr(LIN.A, LIN.B, I2), ParameterError, r"`R` is required"),
    Row("LinearSystem.to_control", "unknown output name", lambda: LIN.to_control(outputs=["x"]), ParameterError,
        r"`outputs` must be distinct state names"),
    Row("LinearSystem.to_control", "outputs as one string", lambda: LIN.to_control(outputs="p"), ParameterError,
        r"`outputs` must be distinct state names"),
    Row("LinearSystem.to_control", "no outputs", lambda: LIN.to_control(outputs=[]), ParameterError, r"`outputs` must be"),
    Row("LinearSystem.from_control", "a matrix instead of a system", lambda: LinearSystem.from_control(np.eye(2)),
        ParameterError, r"`sys` must be a control.StateSpace"),
    Row("LinearSystem.from_control", "discrete-time system",
        lambda: LinearSystem.from_control(_control().ss([[0.5]], [[1.0]], [[1.0]], 0, dt=1.0)), ParameterError,
        r"`sys` must be continuous-time"),
    Row("LinearSystem.from_control", "x_eq of the wrong size",
        lambda: LinearSystem.from_control(LIN.to_control(), x_eq=np.zeros(3)), ValueError, r"`x_eq`"),
    Row("TetherModel.state", "unknown quantity", lambda: n1()[0].state(n1()[1], omega=1.0), ParameterError,
        r"`omega` is not a quantity of this model"),
    Row("TetherModel.state", "segment beyond n", lambda: n1()[0].state(n1()[1], theta_2_dot=1e-4), ParameterError,
        r"`theta_2_dot` is not a quantity of this model \(n_segments=1\)"),
    Row("TetherModel.state", "rate and velocity of one segment", lambda: n1()[0].state(n1()[1], phi_1_dot=1e-4, v2_1=1.0),
        ParameterError, r"both set the same segment velocity"),
    Row("TetherModel.state", "value as a string", lambda: n1()[0].state(q="0.01"), ParameterError, r"`q` must be a finite number"),
    Row("TetherModel.state", "infinite value", lambda: n1()[0].state(eps_1=np.inf), ParameterError, r"`eps_1` must be a finite"),
    Row("TetherModel.state", "base of the wrong size", lambda: n1()[0].state(np.zeros(11)), ParameterError,
        r"`x` must have shape \(12,\)"),
    Row("build_model", "unknown control word", lambda: build_model(paper_1994(), 1, "jets"), ParameterError,
        r"'reaction' is the same set as 'thrust'"),
    Row("build_model", "control as a list", lambda: build_model(paper_1994(), 1, ["aero"]), ParameterError, r"`control` must be one of"),
    Row("SystemParams.replace", "unknown nested field", lambda: paper_1994().replace(tether__stiffness=1.0), ParameterError,
        r"`SystemParams.tether.stiffness` is not a field"),
    Row("SystemParams.replace", "unknown top-level field", lambda: paper_1994().replace(mass=500.0), ParameterError,
        r"`SystemParams.mass` is not a field"),
    Row("SystemParams.replace", "nested change of a plain value", lambda: paper_1994().replace(name__x=1), ParameterError,
        r"`SystemParams.name` has no fields to change"),
    Row("SystemParams.replace", "value breaking a rule", lambda: paper_1994().replace(orbit__inclination=4.0), ParameterError,
        r"`OrbitParams.inclination` must lie in \[0, pi\]"),
    Row("SystemParams.replace", "boolean as a number", lambda: paper_1994().replace(vehicle__mass=True), ParameterError,
        r"`VehicleParams.mass` must be"),
    Row("Trajectory.to_npz", "path as a number", lambda: TRAJ.to_npz(1), ParameterError, r"`path` must be a non-empty str"),
    Row("Trajectory.to_csv", "path as None", lambda: TRAJ.to_csv(None), ParameterError, r"`path` must be a non-empty str"),
    Row("Trajectory.to_csv", "folder that does not exist", lambda: TRAJ.to_csv(MISSING), FileNotFoundError, r"nonexistent"),
    Row("Trajectory.from_npz", "missing file", lambda: Trajectory.from_npz(MISSING), FileNotFoundError, r"nonexistent"),
    Row("Trajectory.from_csv", "empty path", lambda: Trajectory.from_csv(""), ParameterError, r"`path` must be a non-empty str"),
    Row("cli.list_studies", "folder that does not exist", lambda: list_studies(MISSING), FileNotFoundError,
        r"`folder` must be a folder of study scripts"),
]
