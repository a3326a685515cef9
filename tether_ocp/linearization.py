"""Exact linearization about an equilibrium, modal analysis and controllability.

In: a :class:`~tether_ocp.model.TetherModel` and an :class:`~tether_ocp.equilibrium.Equilibrium`.
Out: a :class:`LinearSystem` with ``A`` and ``B`` from CasADi derivatives (never finite
differences), in SI units with the model's names and units, :func:`modal_analysis` /
:func:`controllability` on it (in a documented normalization, :func:`normalization_scale`, in which
stretches and angles weigh alike), and :func:`simulate_linear`, its exact response as a
:class:`~tether_ocp.trajectory.Trajectory`. The conversion to the paper's units for reports lives
in :mod:`tether_ocp.paper_data`.

Mode labels come from participation factors ``p_ki = |v_ki w_ik|`` (right and left eigenvectors),
summed over state groups: tether in-plane (theta, v1), out-of-plane (phi, v2), longitudinal
(eps, v3), vehicle pitch (Theta, q) and vehicle lateral (Phi, Psi, p, r). For n > 1 the tether
groups are split further by the number of sign changes of the mode shape along the tether: zero
changes is the libration (or the fundamental longitudinal mode), k changes the k-th transverse
(or longitudinal) harmonic. :attr:`Mode.label` keeps these group labels (result files key on them);
:attr:`Mode.name` tells the lateral roots apart by their largest participation: the roll-rate root
("lateral roll subsidence"), the roll-angle root ("lateral roll drift") and the yaw pair ("lateral yaw
oscillation"); a name that would repeat gets a number.

python-control (an optional extra, ``pip install 'tether_ocp[control]'``, imported only by
:meth:`LinearSystem.to_control` and :meth:`LinearSystem.from_control`) exchanges systems with this
module as ``control.StateSpace`` objects in deviation coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .discretize import zoh
from .equilibrium import Equilibrium
from .errors import ParameterError
from .model import TetherModel
from .trajectory import Trajectory
from .validation import as_bool, as_float, as_state_space, as_vector

__all__ = ["LinearSystem", "linearize", "Mode", "modal_analysis", "controllability", "Controllability",
           "normalization_scale", "simulate_linear"]

#: Per-unit factor of :func:`normalization_scale`: lengths and speeds in km and km/s, everything else as is.
_NORMALIZATION = {"m": 1e-3, "m/s": 1e-3}


def normalization_scale(units) -> np.ndarray:
    """Diagonal T of the normalization x_n = T x in which stretches and angles weigh alike.

    Stretches (m) become km and segment velocities (m/s) km/s; angles (rad), rates (rad/s) and any
    other unit keep a factor 1. For the model's states this is the unit system of the paper's
    Table 2. :func:`modal_analysis` and :func:`controllability` work in these coordinates.

    Parameters
    ----------
    units : sequence of str
        The unit of each coordinate (e.g. ``TetherModel.state_units``); empty = no unit information
        (all factors 1).

    Returns
    -------
    ndarray (len(units),)
    """
    return np.array([_NORMALIZATION.get(unit, 1.0) for unit in units])


@dataclass(frozen=True, eq=False)
class LinearSystem:
    """xdot = A (x - x_eq) + B (u - u_eq), SI units, the model's state order.

    Attributes
    ----------
    A : ndarray (nx, nx)
        df/dx at the operating point (SI units: 1/s, or per-unit ratios of the state units per s).
    B : ndarray (nx, nu)
        df/du at the operating point (SI units).
    x_eq : ndarray (nx,)
        Operating state (SI units, rad).
    u_eq : ndarray (nu,)
        Operating input (rad, or N and N m).
    state_names, input_names : tuple of str
        Names of the states and inputs (those of the model).
    state_units, input_units : tuple of str
        Units of the states and inputs (those of the model; empty when unknown).
    control : str
        The model's control set (``"aero"`` or ``"thrust"``; empty when unknown).
    preset : str
        The name of the parameter set the model was built from (empty when unknown).
    """

    A: np.ndarray
    B: np.ndarray
    x_eq: np.ndarray
    u_eq: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    state_units: tuple[str, ...] = ()
    input_units: tuple[str, ...] = ()
    control: str = ""
    preset: str = ""

    def __post_init__(self) -> None:
        A, B = as_state_space(self.A, self.B)
        nx, nu = B.shape
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "x_eq", as_vector("x_eq", self.x_eq, nx))
        object.__setattr__(self, "u_eq", as_vector("u_eq", self.u_eq, nu))
        for name, seq, size in (("state_names", self.state_names, nx), ("input_names", self.input_names, nu),
                                ("state_units", self.state_units, nx), ("input_units", self.input_units, nu)):
            if len(seq) != size and not (name.endswith("units") and len(seq) == 0):
                raise ParameterError(f"`{name}` must have {size} entries; got {len(seq)}.")

    def __repr__(self) -> str:
        nx, nu = self.B.shape
        n = sum(1 for s in self.state_names if s.startswith("theta_"))
        preset = self.preset if len(self.preset) <= 48 else self.preset[:45] + "..."
        return (f"LinearSystem({f'n_segments={n}, ' if n else ''}{f'control={self.control!r}, ' if self.control else ''}"
                f"nx={nx}, nu={nu}{f', preset={preset!r}' if preset else ''}, inputs={', '.join(self.input_names)[:60]})")

    def to_control(self, outputs=None):
        """This system as a python-control ``StateSpace`` in deviation coordinates (needs python-control).

        ``d(dx)/dt = A dx + B du``, ``y = C dx + D du`` with ``dx = x - x_eq``, ``du = u - u_eq``;
        ``C`` is the identity (or the rows of the states named in `outputs`) and ``D = 0``. The
        states, inputs and outputs carry the model's names, so ``control.damp``, ``control.lqr``
        and the interconnection functions work on it directly.

        Parameters
        ----------
        outputs : sequence of str, optional
            State names to output, in that order (dimensionless names); all states by default.

        Returns
        -------
        control.StateSpace
            Continuous time, SI units (those of ``state_units`` and ``input_units``).
        """
        ct = _python_control()
        names = self.state_names if outputs is None else outputs
        if isinstance(names, str) or not all(isinstance(n, str) for n in names) or not len(names) \
                or len(set(names)) != len(names) or any(n not in self.state_names for n in names):
            raise ParameterError(f"`outputs` must be distinct state names from {self.state_names}; got {outputs!r}.")
        C = np.eye(self.A.shape[0])[[self.state_names.index(n) for n in names]]
        return ct.ss(self.A, self.B, C, np.zeros((len(names), self.B.shape[1])), states=list(self.state_names),
                     inputs=list(self.input_names), outputs=list(names), name=f"tether_ocp_{self.control or 'linear'}")

    @classmethod
    def from_control(cls, sys, x_eq=None, u_eq=None, *, state_units=(), input_units=()) -> "LinearSystem":
        """A :class:`LinearSystem` from a continuous-time python-control ``StateSpace`` (its A, B and names).

        The state equation is taken as the deviation model about (`x_eq`, `u_eq`); ``C`` and ``D``
        are not kept (a :class:`LinearSystem` has no outputs).

        Parameters
        ----------
        sys : control.StateSpace
            Continuous time (``dt`` 0 or None); its ``state_labels`` and ``input_labels`` become the names.
        x_eq, u_eq : array_like (nx,) and (nu,), optional
            Operating state and input (SI units); zeros by default.
        state_units, input_units : sequence of str
            Units of the states and inputs (e.g. ``model.state_units``); unknown (empty) by default.

        Returns
        -------
        LinearSystem
        """
        ct = _python_control()
        if not isinstance(sys, ct.StateSpace):
            raise ParameterError(f"`sys` must be a control.StateSpace (use control.ss(...) first); got {type(sys).__name__}.")
        if sys.dt not in (0, None):
            raise ParameterError(f"`sys` must be continuous-time (dt = 0); got dt = {sys.dt!r}.")
        A, B = np.array(sys.A, dtype=float), np.array(sys.B, dtype=float)
        return cls(A=A, B=B, x_eq=np.zeros(A.shape[0]) if x_eq is None else x_eq, u_eq=np.zeros(B.shape[1]) if u_eq is None else u_eq,
                   state_names=tuple(sys.state_labels), input_names=tuple(sys.input_labels),
                   state_units=tuple(state_units), input_units=tuple(input_units))

    @property
    def normalization(self) -> np.ndarray:
        """The diagonal T of :func:`normalization_scale` for the states (1 where units are unknown)."""
        return normalization_scale(self.state_units) if self.state_units else np.ones(self.A.shape[0])

    def normalized(self) -> tuple[np.ndarray, np.ndarray]:
        """(T A T^-1, T B) in the coordinates of :func:`normalization_scale` (stretches in km, speeds in km/s)."""
        T = self.normalization
        return T[:, None] * self.A / T[None, :], T[:, None] * self.B

    def to_paper_units(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) with eps in km and v in km/s (the paper's Table 2); the old name of :meth:`normalized`.

        For the model's states the normalization is the paper's unit system; reports should use
        :func:`tether_ocp.paper_data.to_paper_units`, which gives the same numbers.
        """
        return self.normalized()

    @cached_property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of A (1/s)."""
        return np.linalg.eigvals(self.A)


def linearize(model: TetherModel, equilibrium: Equilibrium | np.ndarray, u_eq: np.ndarray | None = None, t: float = 0.0,
              *, allow_unconverged: bool = False) -> LinearSystem:
    """Exact A = df/dx and B = df/du at the equilibrium, by CasADi automatic differentiation.

    Parameters
    ----------
    model : TetherModel
        The built model.
    equilibrium : Equilibrium or ndarray (nx,)
        The operating point (an :class:`Equilibrium`, or a state (SI units) with `u_eq`); it must
        be finite. An :class:`Equilibrium` whose ``success`` is False is refused unless
        `allow_unconverged`.
    u_eq : ndarray (nu,), optional
        Operating control when `equilibrium` is a bare state (zeros by default).
    t : float
        Time (s) for time-varying models.
    allow_unconverged : bool
        Accept a failed :class:`Equilibrium` (linearize at its last iterate, e.g. to study why it
        failed).

    Returns
    -------
    LinearSystem
    """
    if not isinstance(model, TetherModel):
        raise ParameterError(f"`model` must be a TetherModel; got {type(model).__name__}.")
    as_bool("allow_unconverged", allow_unconverged)
    as_float("t", t, unit="s")
    if isinstance(equilibrium, Equilibrium):
        if not equilibrium.success and not allow_unconverged:
            raise ParameterError(
                f"`equilibrium` did not succeed (status {equilibrium.status!r}: {equilibrium.message}); refusing to "
                "linearize there (pass allow_unconverged=True to linearize at its last iterate anyway)."
            )
        if u_eq is not None:
            raise ParameterError("`u_eq` is given with an Equilibrium, which carries its own control; pass one or the other.")
        x_eq, u0 = model.check_state(equilibrium.x), model.check_input(equilibrium.u)
    else:
        x_eq, u0 = model.check_state(equilibrium), model.check_input(u_eq)
    A, B = model.jacobians()(x_eq, u0, t)
    A, B = np.array(A), np.array(B)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ParameterError("the Jacobians at the operating point are not finite (`equilibrium` is outside the model's domain).")
    return LinearSystem(A=A, B=B, x_eq=x_eq.copy(), u_eq=u0.copy(),
                        state_names=model.state_names, input_names=model.input_names,
                        state_units=model.state_units, input_units=model.input_units, control=model.control,
                        preset=model.params.name)


def _python_control():
    """The python-control module, or an ImportError saying how to install it."""
    try:
        import control
    except ImportError as exc:
        raise ImportError("python-control is needed for LinearSystem.to_control/from_control: "
                          "pip install 'tether_ocp[control]' (or pip install control).") from exc
    return control


@dataclass(frozen=True)
class Mode:
    """One eigenvalue (or conjugate pair, listed once with im >= 0) and its label.

    Attributes
    ----------
    label : str
        Physical name of the mode (e.g. ``"in-plane libration"``).
    eigenvalue : complex
        Eigenvalue (1/s).
    eigenvector : ndarray (nx,)
        Right eigenvector in SI units.
    participation : dict of str -> float
        Share of each state group in the mode (sums to 1).
    name : str
        A name unique within the list of :func:`modal_analysis`: the label, except that the lateral
        roots are told apart (see the module docstring).
    """

    label: str
    eigenvalue: complex
    eigenvector: np.ndarray
    participation: dict[str, float]
    name: str = ""

    @property
    def frequency(self) -> float:
        """Damped frequency |Im(lambda)| (rad/s)."""
        return abs(self.eigenvalue.imag)

    @property
    def natural_frequency(self) -> float:
        """Natural frequency |lambda| (rad/s), as ``control.damp``'s ``wn``."""
        return abs(self.eigenvalue)

    @property
    def damping_ratio(self) -> float:
        """Damping ratio -Re(lambda)/|lambda| (dimensionless; < 0 if unstable, NaN at 0), as ``control.damp``."""
        return -self.eigenvalue.real / abs(self.eigenvalue) if self.eigenvalue != 0 else float("nan")

    @property
    def period(self) -> float:
        """Period 2 pi / |Im(lambda)| of the oscillation (s; inf for a real root)."""
        return 2.0 * np.pi / self.frequency if self.frequency > 0 else np.inf

    @property
    def time_constant(self) -> float:
        """-1/Re(lambda), s (negative for unstable modes, inf for Re = 0)."""
        re = self.eigenvalue.real
        return np.inf if re == 0 else -1.0 / re


def _check_linear_system(lin) -> None:
    if not isinstance(lin, LinearSystem):
        raise ParameterError(f"`lin` must be a LinearSystem from linearize(); got {type(lin).__name__}.")


def _groups(names: tuple[str, ...]) -> dict[str, list[int]]:
    groups: dict[str, list[int]] = {"in-plane": [], "out-of-plane": [], "longitudinal": [], "pitch": [], "lateral": []}
    for i, name in enumerate(names):
        base = name.split("_")[0]
        if base in ("theta", "v1"):
            groups["in-plane"].append(i)
        elif base in ("phi", "v2"):
            groups["out-of-plane"].append(i)
        elif base in ("eps", "v3"):
            groups["longitudinal"].append(i)
        elif base in ("Theta", "q"):
            groups["pitch"].append(i)
        else:
            groups["lateral"].append(i)
    return groups


def _lateral_name(lam: complex, share: dict[str, float]) -> str:
    """Name of a lateral root from its participation by state: roll or yaw, angle or rate, oscillation or not."""
    def get(*keys):
        return sum(share.get(k, 0.0) for k in keys)
    if lam.imag != 0:
        return "lateral yaw oscillation" if get("Psi", "r") >= get("Phi", "p") else "lateral roll oscillation"
    if get("Phi", "Psi") >= get("p", "r"):
        return "lateral roll drift" if get("Phi") >= get("Psi") else "lateral heading drift"
    return "lateral roll subsidence" if get("p") >= get("r") else "lateral yaw subsidence"


def _sign_changes(values: np.ndarray) -> int:
    v = values[np.abs(values) > 1e-3 * np.max(np.abs(values))] if np.any(values) else values
    return int(np.sum(np.diff(np.sign(v)) != 0))


def modal_analysis(lin: LinearSystem) -> list[Mode]:
    """Eigenvalues, eigenvectors and labels of the linear system, slowest (smallest |lambda|) first.

    The eigenvectors are taken in the coordinates of :func:`normalization_scale` (so that stretches
    and angles weigh alike) and the labels from participation factors, as described in the module
    docstring.

    Parameters
    ----------
    lin : LinearSystem
        The linear system (its ``state_units`` give the normalization).

    Returns
    -------
    list of Mode
    """
    _check_linear_system(lin)
    T = lin.normalization
    A, _ = lin.normalized()
    lam, V = np.linalg.eig(A)
    W = np.linalg.inv(V)  # rows: left eigenvectors, normalized so that W V = I
    part = np.abs(V * W.T)
    groups = _groups(lin.state_names)
    n_seg = sum(1 for s in lin.state_names if s.startswith("theta_"))
    modes = []
    for k in np.argsort(np.abs(lam)):
        if lam[k].imag < -1e-14 * max(1.0, abs(lam[k])):
            continue
        share = {g: float(part[idx, k].sum()) for g, idx in groups.items()}
        tot = sum(share.values()) or 1.0
        share = {g: s / tot for g, s in share.items()}
        group = max(share, key=share.get)
        label = {"in-plane": "in-plane libration", "out-of-plane": "out-of-plane libration",
                 "longitudinal": "tether longitudinal", "pitch": "pitch", "lateral": "lateral (roll-yaw)"}[group]
        if n_seg > 1 and group in ("in-plane", "out-of-plane", "longitudinal"):
            ang = {"in-plane": "theta_", "out-of-plane": "phi_", "longitudinal": "eps_"}[group]
            # mode shape: the displacement of each node along the tether, from the segment coordinates
            seg = np.array([V[i, k] for i, s in enumerate(lin.state_names) if s.startswith(ang)])
            shape = np.real(seg * np.exp(-1j * np.angle(seg[np.argmax(np.abs(seg))])))
            changes = _sign_changes(shape)
            if group == "longitudinal":
                label = "tether longitudinal" if changes == 0 else f"tether longitudinal {changes + 1}"
            elif changes > 0:
                label = f"{group} transverse {changes}"
        name = label
        if group == "lateral":
            name = _lateral_name(complex(lam[k]), {lin.state_names[i]: float(part[i, k]) for i in groups["lateral"]})
        seen = sum(1 for md in modes if md.name == name or md.name.startswith(name + " #"))
        name = f"{name} #{seen + 1}" if seen else name
        modes.append(Mode(label=label, eigenvalue=complex(lam[k]), eigenvector=V[:, k] / T, participation=share, name=name))
    return modes


@dataclass(frozen=True)
class Controllability:
    """PBH controllability per mode.

    Attributes
    ----------
    rank : int
        Numerical rank of the controllability matrix's PBH test (nx when every mode is controllable).
    measures : list of (label, eigenvalue, measure)
        measure = smallest singular value of [A - lambda I, B] relative to the largest, in the
        coordinates of :func:`normalization_scale` (eigenvalue in 1/s).
    weak : list of str
        Labels of modes whose measure is below `weak_tol`.
    controllable : bool
        True when no mode is weak.
    """

    rank: int
    measures: list[tuple[str, complex, float]]
    weak: list[str]
    controllable: bool


def controllability(lin: LinearSystem, weak_tol: float = 1e-6) -> Controllability:
    """PBH test per mode of (A, B), with the weakly controllable modes named.

    Works in the coordinates of :func:`normalization_scale`, each input column scaled to unit norm
    (so the measure does not depend on the input units).

    Parameters
    ----------
    lin : LinearSystem
        The linear system.
    weak_tol : float
        A mode whose measure is below this is weak (uncontrollable for practical purposes).

    Returns
    -------
    Controllability
    """
    _check_linear_system(lin)
    as_float("weak_tol", weak_tol, positive=True, unit="dimensionless")
    A, B = lin.normalized()
    B = B / np.maximum(np.linalg.norm(B, axis=0), 1e-300)  # per-input scaling: measure is independent of input units
    nx = A.shape[0]
    measures, weak, rank = [], [], nx
    for mode in modal_analysis(lin):
        M = np.hstack([A - mode.eigenvalue * np.eye(nx), B])
        s = np.linalg.svd(M, compute_uv=False)
        measure = float(s[-1] / s[0])
        measures.append((mode.label, mode.eigenvalue, measure))
        if measure < weak_tol:
            weak.append(mode.label)
            rank -= 1 if abs(mode.eigenvalue.imag) == 0 else 2
    return Controllability(rank=rank, measures=measures, weak=weak, controllable=not weak)


def simulate_linear(lin: LinearSystem, dx0: np.ndarray, t: np.ndarray, du: np.ndarray | None = None) -> Trajectory:
    """Exact response of the linear model, x(t) = x_eq + e^{A t} dx0 (+ constant input `du`), on a uniform grid.

    Parameters
    ----------
    lin : LinearSystem
        The linear model.
    dx0 : ndarray (nx,)
        Initial deviation from ``lin.x_eq`` (SI units).
    t : ndarray (n_t,)
        Uniformly spaced times starting at 0 (s).
    du : ndarray (nu,), optional
        Constant input deviation from ``lin.u_eq`` (zeros by default).

    Returns
    -------
    Trajectory
        ``x`` the absolute states (n_t, nx), ``u = u_eq + du`` on every sample (n_t, nu), names and
        units from `lin`.
    """
    _check_linear_system(lin)
    t = as_vector("t", t, complex_ok=False)
    dt = np.diff(t)
    if t.size < 2 or t[0] != 0.0 or np.any(np.abs(dt - dt[0]) > 1e-9 * max(1.0, abs(dt[0]))) or dt[0] <= 0:
        raise ParameterError("`t` must be a uniform increasing grid starting at 0.")
    nx, nu = lin.B.shape
    du = np.zeros(nu) if du is None else as_vector("du", du, nu)
    Phi, Gam = zoh(lin.A, lin.B, dt[0])
    out = np.empty((t.size, nx))
    x = as_vector("dx0", dx0, nx).copy()
    for k in range(t.size):
        out[k] = x
        x = Phi @ x + Gam @ du
    return Trajectory(t=t, x=out + lin.x_eq, u=np.tile(lin.u_eq + du, (t.size, 1)), state_names=lin.state_names,
                      input_names=lin.input_names, state_units=lin.state_units, input_units=lin.input_units,
                      message="exact zero-order-hold response of the linear model")
