"""The one trajectory type: what every simulator and solver returns.

In: time samples, states and inputs (numpy, SI units, time on the first axis) with their names and
units. Out: a frozen :class:`Trajectory` with lookup by name (:meth:`Trajectory.state`,
:meth:`Trajectory.input`), concatenation (:meth:`Trajectory.then`) and the outputs computed along
it. :func:`tether_ocp.simulate`, the OCP (:attr:`tether_ocp.ocp.OCPResult.trajectory`) and the
linear simulators (:func:`tether_ocp.simulate_linear`,
:meth:`tether_ocp.FiniteHorizonLQ.simulate_linear`) all return one. This module imports no CasADi.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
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

    def __repr__(self) -> str:
        span = f"{self.t[0]:g}..{self.t[-1]:g} s" if self.t.size else "empty"
        return (f"Trajectory(n_t={self.n_t}, t={span}, nx={self.nx}, nu={self.nu}, success={self.success}, "
                f"message={self.message!r})")


def _strings(name: str, v: Any) -> tuple[str, ...]:
    """`v` as a tuple of strings (a single string is one warning, not its characters)."""
    items = (v,) if isinstance(v, str) else tuple(v)
    if not all(isinstance(w, str) for w in items):
        raise ParameterError(f"`{name}` must be a tuple of strings; got {v!r}.")
    return items
