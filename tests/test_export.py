"""Results that travel (issue 16): Trajectory to and from .npz (bit-exact), CSV (names and units in the header,
values back to 1e-12, also through numpy alone) and a pandas DataFrame (or a clear error without pandas)."""

from __future__ import annotations

import builtins
import csv

import numpy as np
import pytest

from conftest import model_and_equilibrium
from tether_ocp import ParameterError, Trajectory, simulate


@pytest.fixture(scope="module")
def traj():
    """A short nonlinear run from the paper's impulse, with outputs, info and a second leg joined by then()."""
    m, eq = model_and_equilibrium(1, "aero")
    first = simulate(m, m.state(eq, theta_1_dot=1e-4, phi_1_dot=1e-4, q=0.01, r=0.01), 60.0, dt_output=5.0)
    return first.then(simulate(m, first.x[-1], 30.0, dt_output=5.0))


def _same(a: Trajectory, b: Trajectory) -> None:
    for field in ("t", "x", "u", "u_commanded"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    for field in ("state_names", "input_names", "state_units", "input_units", "success", "message", "warnings"):
        assert getattr(a, field) == getattr(b, field), field


def test_npz_round_trip_is_exact(traj, tmp_path):
    path = traj.to_npz(tmp_path / "run.npz")
    assert path == tmp_path / "run.npz" and path.is_file()
    back = Trajectory.from_npz(path)
    _same(back, traj)
    assert set(back.outputs) == set(traj.outputs) and len(traj.outputs) == 10
    for k, v in traj.outputs.items():
        np.testing.assert_array_equal(back.outputs[k], v)
        assert back.outputs[k].shape == v.shape  # positions keep (n_t, 3, n)
    assert back.info == traj.info and back.wall_time == traj.wall_time


def test_npz_keeps_warnings_failure_and_numpy_info(tmp_path):
    t = np.linspace(0.0, 1.0, 4)
    tr = Trajectory(t=t, x=np.column_stack([t, t**2]), u=np.zeros((4, 1)), state_names=("a", "b"), input_names=("f",),
                    success=False, message="stopped: x left the domain", warnings=("alpha reached 63 deg",),
                    info={"kind": "test", "gain": np.array([1.5, 2.0]), "n": np.int64(3)})
    back = Trajectory.from_npz(tr.to_npz(tmp_path / "f.npz"))
    _same(back, tr)
    assert back.state_units == () and back.info == {"kind": "test", "gain": [1.5, 2.0], "n": 3}  # numpy info as JSON


def test_csv_header_and_round_trip(traj, tmp_path):
    path = traj.to_csv(tmp_path / "run.csv")
    with open(path, newline="") as fh:
        first, rows = fh.readline(), [[], *csv.reader(fh)]
    assert first.startswith("# tether_ocp Trajectory: 1 time; 12 states; 3 inputs; success=True; message=integrated")
    assert rows[1][:4] == ["t [s]", "phi_1 [rad]", "theta_1 [rad]", "eps_1 [m]"]
    assert rows[1][-3:] == ["delta_e [rad]", "delta_r [rad]", "delta_a [rad]"] and "v1_1 [m/s]" in rows[1]
    assert len(rows) == 2 + traj.n_t
    back = Trajectory.from_csv(path)
    for field in ("t", "x", "u"):
        np.testing.assert_allclose(getattr(back, field), getattr(traj, field), rtol=1e-12, atol=0)
    assert (back.state_names, back.state_units, back.input_units) == (traj.state_names, traj.state_units, traj.input_units)
    assert back.message == traj.message and back.success
    # numpy alone reads it too (17 significant digits: exact)
    data = np.loadtxt(path, delimiter=",", skiprows=2)
    np.testing.assert_array_equal(data, np.column_stack([traj.t, traj.x, traj.u]))


def test_csv_without_units(tmp_path):
    tr = Trajectory(t=[0.0, 0.5], x=[[1.0 / 3.0], [np.pi]], u=[[0.0], [1e-300]], state_names=("s",), input_names=("f",))
    back = Trajectory.from_csv(tr.to_csv(tmp_path / "bare.csv"))
    assert back.state_units == () and back.input_units == ()
    np.testing.assert_array_equal(back.x, tr.x)
    np.testing.assert_array_equal(back.u, tr.u)


@pytest.mark.parametrize("call, error, match", [
    (lambda tr, d: tr.to_npz(3), ParameterError, r"`path` must be a non-empty str or os.PathLike; got 3"),
    (lambda tr, d: tr.to_csv(""), ParameterError, r"`path` must be a non-empty str"),
    (lambda tr, d: Trajectory.from_npz(d / "missing.npz"), FileNotFoundError, r"missing.npz"),
    (lambda tr, d: Trajectory.from_csv(tr.to_npz(d / "x.csv")), ParameterError, r"written by Trajectory.to_csv"),
])
def test_export_bad_paths(traj, tmp_path, call, error, match):
    with pytest.raises(error, match=match):
        call(traj, tmp_path)


def test_from_files_refuse_foreign_files(tmp_path):
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(ParameterError, match=r"written by Trajectory.to_npz"):
        Trajectory.from_npz(tmp_path / "other.npz")
    (tmp_path / "other.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ParameterError, match=r"written by Trajectory.to_csv"):
        Trajectory.from_csv(tmp_path / "other.csv")


def test_to_dataframe(traj):
    pd = pytest.importorskip("pandas")  # not a dependency; the error without it is tested below
    df = traj.to_dataframe()
    assert isinstance(df, pd.DataFrame) and df.index.name == "t"
    assert list(df.columns) == [*traj.state_names, *traj.input_names]
    np.testing.assert_array_equal(df["theta_1"].to_numpy(), traj.state("theta_1"))
    assert df.attrs["units"]["eps_1"] == "m" and df.attrs["units"]["t"] == "s"


def test_to_dataframe_without_pandas_says_so(traj, monkeypatch):
    real_import = builtins.__import__

    def no_pandas(name, *args, **kwargs):
        if name == "pandas" or name.startswith("pandas."):
            raise ModuleNotFoundError("No module named 'pandas'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    with pytest.raises(ImportError, match=r"needs pandas, which tether_ocp does not install: pip install pandas"):
        traj.to_dataframe()
