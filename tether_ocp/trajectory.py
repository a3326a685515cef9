"""The one trajectory type: what every simulator and solver returns.

In: time samples, states and inputs (numpy, SI units, time on the first axis) with their names and
units. Out: a frozen :class:`Trajectory` with lookup by name (:meth:`Trajectory.state`,
:meth:`Trajectory.input`), concatenation (:meth:`Trajectory.then`) and the outputs computed along
it. :func:`tether_ocp.simulate`, the OCP (:attr:`tether_ocp.ocp.OCPResult.trajectory`) and the
linear simulators (:func:`tether_ocp.simulate_linear`,
:meth:`tether_ocp.FiniteHorizonLQ.simulate_linear`) all return one. This module imports no CasADi.

Export: :meth:`Trajectory.to_npz` / :meth:`Trajectory.from_npz` (everything, bit-exact; ``info`` as
JSON), :meth:`Trajectory.to_csv` / :meth:`Trajectory.from_csv` (t, states and applied inputs with a
header of names and units, 17 significant digits) and :meth:`Trajectory.to_dataframe` (pandas, when
installed; not a dependency). These write only the file they are given.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ParameterError, ShapeError

__all__ = ["Trajectory"]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """States and inputs on a time grid (SI units, time on the first axis).

    Attributes
    ----------
    t : ndarray, shape (n_t,)
        Sample times, s, increasing.
    x : ndarray, shape (n_t, nx)
        States at the samples (SI units of `state_units`).
    u : ndarray, shape (n_t, nu)
        Applied inputs at the samples (after any actuator limit). For piecewise-constant inputs
        (an OCP's or a sampled controller's), ``u[k]`` is the input held on ``[t[k], t[k+1])`` and
        the last row repeats the last interval's.
    state_names, input_names : tuple of str
        Names in the model's order (Eq. 9 for the tether model).
    state_units, input_units : tuple of str
        Units of each state and input (empty when the producer does not know them).
    u_commanded : ndarray, shape (n_t, nu)
        What the controller asked for, before the actuator limits (equal to `u` when unlimited).
    outputs : dict of str -> ndarray
        Model outputs along the trajectory, first axis time (e.g. ``"tensions"`` (n_t, n) in N,
        ``"alpha"`` (n_t,) in rad, ``"positions"`` (n_t, 3, n) in m).
    success : bool
        False if the producer stopped early (the samples then end where it stopped).
    message : str
        What the producer reports (never empty when `success` is False).
    wall_time : float
        Seconds the producer took.
    info : dict
        Producer-specific extras (e.g. ``{"kind": "sampled controller"}``).
    warnings : tuple of str
        What the producer found doubtful in a run it finished (e.g. :func:`~tether_ocp.simulate`:
        "alpha reached 63 deg at t = 812 s; the linear aerodynamics of Table 1 are credible to about
        20 deg"); empty when nothing was.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    state_units: tuple[str, ...] = ()
    input_units: tuple[str, ...] = ()
    u_commanded: np.ndarray | None = None
    outputs: dict[str, np.ndarray] = field(default_factory=dict)
    success: bool = True
    message: str = ""
    wall_time: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float).ravel()
        x = np.atleast_2d(np.asarray(self.x, dtype=float))
        u = np.asarray(self.u, dtype=float)
        if u.ndim == 1:
            u = u.reshape(t.size, -1)
        if x.shape[0] != t.size or u.shape[0] != t.size:
            raise ShapeError(f"`x` and `u` must have one row per time sample ({t.size}); got {x.shape} and {u.shape}.")
        if len(self.state_names) != x.shape[1] or len(self.input_names) != u.shape[1]:
            raise ShapeError(f"`state_names`/`input_names` must name the {x.shape[1]} states and {u.shape[1]} inputs; "
                             f"got {len(self.state_names)} and {len(self.input_names)} names.")
        uc = u if self.u_commanded is None else np.asarray(self.u_commanded, dtype=float).reshape(u.shape)
        for name, val in (("t", t), ("x", x), ("u", u), ("u_commanded", uc), ("state_names", tuple(self.state_names)),
                          ("input_names", tuple(self.input_names)), ("state_units", tuple(self.state_units)),
                          ("input_units", tuple(self.input_units)), ("warnings", _strings("warnings", self.warnings))):
            object.__setattr__(self, name, val)

    # -- sizes and aliases -------------------------------------------------------------------------
    @property
    def u_applied(self) -> np.ndarray:
        """The applied input (alias of :attr:`u`), shape (n_t, nu)."""
        return self.u

    @property
    def n_t(self) -> int:
        """Number of time samples."""
        return int(self.t.size)

    @property
    def nx(self) -> int:
        """Number of states."""
        return int(self.x.shape[1])

    @property
    def nu(self) -> int:
        """Number of inputs."""
        return int(self.u.shape[1])

    # -- lookup by name ------------------------------------------------------------------------------
    def state(self, name: str) -> np.ndarray:
        """History of one state by name, shape (n_t,), in its SI unit."""
        if name not in self.state_names:
            raise ParameterError(f"`name` must be one of the state names {self.state_names}; got {name!r}.")
        return self.x[:, self.state_names.index(name)]

    def input(self, name: str) -> np.ndarray:
        """History of one applied input by name, shape (n_t,), in its SI unit."""
        if name not in self.input_names:
            raise ParameterError(f"`name` must be one of the input names {self.input_names}; got {name!r}.")
        return self.u[:, self.input_names.index(name)]

    def unit(self, name: str) -> str:
        """The unit of a state or input (empty if unknown)."""
        for names, units in ((self.state_names, self.state_units), (self.input_names, self.input_units)):
            if name in names:
                return units[names.index(name)] if units else ""
        raise ParameterError(f"`name` must name a state or an input; got {name!r}.")

    # -- combination ---------------------------------------------------------------------------------
    def then(self, other: "Trajectory") -> "Trajectory":
        """This trajectory followed by `other`, which starts where this one ends.

        `other`'s time is shifted so that its first sample falls on this one's last (``other.t[0]``
        may be 0, as for a second :func:`~tether_ocp.simulate` run from ``self.x[-1]``), and that
        first sample is dropped. Outputs present in both are joined; success is the conjunction; the
        warnings are both's.

        Parameters
        ----------
        other : Trajectory
            The continuation, with the same state and input names.

        Returns
        -------
        Trajectory
        """
        if not isinstance(other, Trajectory):
            raise ParameterError(f"`other` must be a Trajectory; got {type(other).__name__}.")
        if other.state_names != self.state_names or other.input_names != self.input_names:
            raise ParameterError("`other` must have the same state and input names as this trajectory.")
        shift = self.t[-1] - other.t[0]
        outputs = {k: np.concatenate([v, other.outputs[k][1:]]) for k, v in self.outputs.items() if k in other.outputs}
        msg = f"{self.message}; then {other.message}" if other.message else self.message
        return replace(self, t=np.concatenate([self.t, other.t[1:] + shift]), x=np.vstack([self.x, other.x[1:]]),
                       u=np.vstack([self.u, other.u[1:]]), u_commanded=np.vstack([self.u_commanded, other.u_commanded[1:]]),
                       outputs=outputs, success=self.success and other.success, message=msg,
                       wall_time=self.wall_time + other.wall_time, info={**self.info, "then": other.info},
                       warnings=self.warnings + other.warnings)

    # -- export ------------------------------------------------------------------------------------
    def to_npz(self, path) -> Path:
        """Write everything to a NumPy ``.npz`` archive at `path` (exactly that name); :meth:`from_npz` reads it back.

        Arrays, names, units, outputs and warnings round-trip bit for bit; ``info`` is stored as JSON
        (numpy values become lists, anything else JSON cannot hold its ``repr``).

        Parameters
        ----------
        path : str or os.PathLike
            The file to write (its folder must exist; dimensionless path).

        Returns
        -------
        Path
        """
        path = _path(path)
        meta = {"format": _FORMAT, "success": bool(self.success), "message": self.message, "wall_time": float(self.wall_time),
                "info": self.info}
        arrays = {"t": self.t, "x": self.x, "u": self.u, "u_commanded": self.u_commanded,
                  **{k: np.array(getattr(self, k), dtype=str) for k in _NAME_FIELDS},
                  **{f"outputs/{k}": np.asarray(v) for k, v in self.outputs.items()},
                  "meta": np.array(json.dumps(meta, default=_jsonable))}
        with open(path, "wb") as fh:
            np.savez(fh, **arrays)
        return path

    @classmethod
    def from_npz(cls, path) -> "Trajectory":
        """Read a file written by :meth:`to_npz`.

        Parameters
        ----------
        path : str or os.PathLike
            The ``.npz`` file (dimensionless path).

        Returns
        -------
        Trajectory
        """
        with np.load(_path(path), allow_pickle=False) as data:
            if "meta" not in data.files or json.loads(str(data["meta"])).get("format") != _FORMAT:
                raise ParameterError(f"`path` must be a file written by Trajectory.to_npz; {str(path)!r} is not.")
            meta = json.loads(str(data["meta"]))
            names = {k: tuple(str(v) for v in data[k]) for k in _NAME_FIELDS}
            outputs = {k.removeprefix("outputs/"): data[k] for k in data.files if k.startswith("outputs/")}
            return cls(t=data["t"], x=data["x"], u=data["u"], u_commanded=data["u_commanded"], outputs=outputs,
                       success=meta["success"], message=meta["message"], wall_time=meta["wall_time"], info=meta["info"], **names)

    def to_csv(self, path) -> Path:
        """Write t, the states and the applied inputs as CSV, one row per sample (outputs are not written).

        Line 1 is a comment (``# tether_ocp Trajectory: ...``: the column counts, success, message);
        line 2 the header ``t [s],phi_1 [rad],...`` (name and unit); then the values with 17
        significant digits, so they read back exactly. Read it with :meth:`from_csv`,
        ``numpy.loadtxt(path, delimiter=",", skiprows=2)`` or ``pandas.read_csv(path, comment="#")``.

        Parameters
        ----------
        path : str or os.PathLike
            The file to write (its folder must exist; dimensionless path).

        Returns
        -------
        Path
        """
        path = _path(path)
        header = ",".join(["t [s]", *_labels(self.state_names, self.state_units), *_labels(self.input_names, self.input_units)])
        message = " ".join(self.message.split())
        comment = f"# tether_ocp Trajectory: 1 time; {self.nx} states; {self.nu} inputs; success={self.success}; message={message}"
        with open(path, "w", newline="", encoding="utf-8") as fh:
            np.savetxt(fh, np.column_stack([self.t, self.x, self.u]), fmt="%.17g", delimiter=",", header=f"{comment}\n{header}",
                       comments="")
        return path

    @classmethod
    def from_csv(cls, path) -> "Trajectory":
        """Read a file written by :meth:`to_csv` (t, states, applied inputs, names, units, success, message).

        Parameters
        ----------
        path : str or os.PathLike
            The ``.csv`` file (dimensionless path).

        Returns
        -------
        Trajectory
        """
        path = _path(path)
        try:
            with open(path, newline="", encoding="utf-8") as fh:
                comment, header = fh.readline().rstrip("\r\n"), fh.readline().rstrip("\r\n")
        except UnicodeDecodeError:
            comment = header = ""
        m = re.match(r"# tether_ocp Trajectory: 1 time; (\d+) states; (\d+) inputs; success=(True|False); message=(.*)$", comment)
        if m is None:
            raise ParameterError(f"`path` must be a file written by Trajectory.to_csv; {str(path)!r} is not.")
        nx, nu = int(m.group(1)), int(m.group(2))
        cols = [re.fullmatch(r"(.*?)(?: \[(.*)\])?", c).groups() for c in header.split(",")]
        data = np.loadtxt(path, delimiter=",", skiprows=2, ndmin=2).reshape(-1, 1 + nx + nu)
        names, units = [c[0] for c in cols[1:]], [c[1] or "" for c in cols[1:]]
        su, iu = tuple(units[:nx]), tuple(units[nx:])
        return cls(t=data[:, 0], x=data[:, 1:1 + nx], u=data[:, 1 + nx:], state_names=tuple(names[:nx]), input_names=tuple(names[nx:]),
                   state_units=su if any(su) else (), input_units=iu if any(iu) else (), success=m.group(3) == "True",
                   message=m.group(4))

    def to_dataframe(self):
        """t, the states and the applied inputs as a pandas ``DataFrame`` (needs pandas, not a dependency).

        Returns
        -------
        pandas.DataFrame
            Index ``t`` (s), one column per state and input (SI units); ``df.attrs["units"]`` maps each
            column (and ``"t"``) to its unit.
        """
        try:
            import pandas as pd
        except ImportError as exc:
            raise ImportError("Trajectory.to_dataframe needs pandas, which tether_ocp does not install: pip install pandas "
                              "(or use to_csv / to_npz).") from exc
        columns = [*self.state_names, *self.input_names]
        df = pd.DataFrame(np.column_stack([self.x, self.u]), index=pd.Index(self.t, name="t"), columns=columns)
        df.attrs["units"] = {"t": "s", **{n: self.unit(n) for n in columns}}
        return df

    def __repr__(self) -> str:
        span = f"{self.t[0]:g}..{self.t[-1]:g} s" if self.t.size else "empty"
        return (f"Trajectory(n_t={self.n_t}, t={span}, nx={self.nx}, nu={self.nu}, success={self.success}, "
                f"message={self.message!r})")


_FORMAT = "tether_ocp.Trajectory/1"
_NAME_FIELDS = ("state_names", "input_names", "state_units", "input_units", "warnings")


def _path(path) -> Path:
    """`path` as a Path, or a ParameterError for anything that is not a str or os.PathLike."""
    if not isinstance(path, (str, os.PathLike)) or not str(path):
        raise ParameterError(f"`path` must be a non-empty str or os.PathLike; got {path!r}.")
    return Path(path)


def _labels(names: tuple[str, ...], units: tuple[str, ...]) -> list[str]:
    """CSV column labels ``name [unit]`` (the bare name when the units are unknown)."""
    return [f"{n} [{units[i]}]" if units else n for i, n in enumerate(names)]


def _jsonable(v: Any) -> Any:
    """JSON fallback for ``info``: numpy values as Python lists and numbers, anything else as its repr."""
    return v.tolist() if isinstance(v, (np.ndarray, np.generic)) else repr(v)


def _strings(name: str, v: Any) -> tuple[str, ...]:
    """`v` as a tuple of strings (a single string is one warning, not its characters)."""
    items = (v,) if isinstance(v, str) else tuple(v)
    if not all(isinstance(w, str) for w in items):
        raise ParameterError(f"`{name}` must be a tuple of strings; got {v!r}.")
    return items
