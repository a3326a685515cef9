"""Symbolic CasADi model of the tether–vehicle system (No & Cochran 1994, Eqs. 1–13).

In: a :class:`~tether_ocp.params.SystemParams`, the number of tether segments n and the control
kind. Out: a frozen :class:`TetherModel` whose ``f`` is a CasADi ``Function`` ``(x, u) -> xdot``
(``(x, u, t) -> xdot`` when the environment is time-varying; ``f_t`` always takes ``t``), in SI
units and the paper's state order (Eq. 9), with names, units and output functions.

State (nx = 6n + 6), the paper's order::

    phi_1 theta_1 eps_1 ... phi_n theta_n eps_n  Phi Theta Psi  v1_1 v2_1 v3_1 ... v1_n v2_n v3_n  p q r

Index 1 is the vehicle end, segment n attaches to the main satellite P. ``v_j`` is the velocity of
m_j relative to m_{j+1} seen in the local-vertical frame, in segment j's frame (e1, e2, e3) (see
:mod:`tether_ocp.frames`). Its kinematics follow from r_j = (sigma_j + eps_j) e3_j::

    theta_dot = v1 / ((sigma + eps) cos(phi)),  phi_dot = -v2 / (sigma + eps),  eps_dot = v3.

The paper's Eq. 5 prints cos(theta) in the first; only cos(phi) is consistent with its own
phi_dot and e1 = (de3/dtheta)/cos(phi), so this model uses cos(phi).

The physics is composed from the named pieces of :mod:`tether_ocp.dynamics` (segment kinematics,
tension law, gravity and gravity gradient, aerodynamics, controls, translational and rotational
dynamics); this module validates the options, assembles them and compiles the CasADi functions.

Dynamics: each point mass obeys Newton's law in the local-vertical frame (rotating at rate n about
y about the Earth's centre) with exact inverse-square gravity, segment tensions, aerodynamic forces
and controls; summed over masses 1..i these are the paper's Eq. 6 (the per-mass form costs O(n)).
The vehicle is a rigid body attached at its centre of mass; its body rates (p, q, r) are relative to
the local-vertical frame (Eq. 8 with omega + Omega_p the inertial rate); its moments are aerodynamic
(Eq. 11), gravity-gradient (3 mu / r^5 r x I r, with the matching second-order force so that the
Jacobi integral is exact) and control (Eq. 13 or body torques).

Tether: segment tension ``EA * eps / sigma`` when ``eps > 0`` and zero otherwise (it cannot push);
``tension_law="smooth"`` replaces max(eps, 0) by a softplus of width ``smooth_width`` m for optimizers.
By default (``tether_mass="lumped"``, the same at every n) the tether's mass (``linear_density``) and
cross-flow drag (``diameter`` x ``drag_coefficient``) are lumped at the nodes: m_2..m_n each get half of
each adjacent segment, the vehicle m_1 half of segment 1 (translational mass and drag), the main satellite
P the other half of segment n (:mod:`tether_ocp._tether_nodes`); at n = 1 half the tether rides on the
vehicle. ``tether_mass="none"`` (n = 1 only) is the paper's massless, drag-free tether (Table 2);
``tether_drag`` switches the drag alone. ``"auto"`` (the old default, for old scripts) is ``"none"`` at n = 1
and ``"lumped"`` at n > 1.

Outputs (:data:`OUTPUT_NAMES`, SI units): ``positions`` (3, n) of m_1..m_n in the local-vertical
frame, m (column j-1 is m_j); ``tensions`` (n,) segment tensions, N; ``altitude`` of the vehicle
above the spherical Earth, m; ``density`` at the vehicle, kg/m^3; ``airspeed`` (relative wind), m/s;
``dynamic_pressure``, Pa; ``alpha`` (angle of attack) and ``beta`` (sideslip), rad;
``node_altitudes`` (n,) of m_1..m_n, m; ``aero_force`` (3,) aerodynamic plus aerodynamic-control
force on the vehicle in the local-vertical frame, N.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Literal, NamedTuple

import casadi as ca
import numpy as np

from . import _tether_nodes, dynamics as dyn
from .errors import ParameterError
from .frames import dcm_body_from_lv, euler_rates_matrix
from .params import SystemParams
from .validation import as_bool, as_float, as_int, check_choice

__all__ = ["build_model", "TetherModel", "OUTPUT_NAMES"]

ControlKind = Literal["aero", "reaction", "thrust"]
TensionLaw = Literal["exact", "smooth"]
TetherMass = Literal["lumped", "none", "auto"]

INPUTS = {
    "aero": (("delta_e", "rad"), ("delta_r", "rad"), ("delta_a", "rad")),
    "thrust": (("Tx", "N"), ("Ty", "N"), ("Tz", "N"), ("Tl", "N m"), ("Tm", "N m"), ("Tn", "N m")),
}

#: Outputs of :attr:`TetherModel.outputs`, each a function of (x, u, t); shapes and SI units in the
#: module docstring and in :meth:`TetherModel.evaluate_outputs`.
OUTPUT_NAMES = ("positions", "tensions", "altitude", "density", "airspeed", "dynamic_pressure", "alpha", "beta",
                "node_altitudes", "aero_force")

_VECTOR_OUTPUTS = ("tensions", "node_altitudes", "aero_force")


@dataclass(frozen=True, eq=False)
class TetherModel:
    """A built model: CasADi functions, names, units and index maps (SI units, radians).

    Attributes
    ----------
    f : casadi.Function
        ``(x, u) -> xdot``, or ``(x, u, t) -> xdot`` when ``time_varying``.
    f_t : casadi.Function
        ``(x, u, t) -> xdot`` always.
    outputs : casadi.Function
        ``(x, u, t) ->`` the named outputs of :data:`OUTPUT_NAMES` (call with keywords or use
        :meth:`evaluate_outputs`).
    state_names, state_units, input_names, input_units : tuple of str
        Names and SI units of the states (Eq. 9 order) and inputs.
    n_segments : int
        Number of tether segments n (nx = 6 n + 6; nu = 3 or 6 are properties).
    control : "aero" or "thrust"
        The control set (``"thrust"`` is the stored name of the reaction set, whichever name built it).
    tension_law : "exact" or "smooth"
        The tension law used.
    tether_mass : "none" or "lumped"
        The tether mass model used ("auto" resolved).
    tether_drag : bool
        Whether the tether's cross-flow drag acts on the nodes (resolved from ``tether_drag=None``).
    params : SystemParams
        The physical data the model was built from.
    masses : ndarray (n,)
        Translational mass of m_1..m_n, kg.
    sigma : ndarray (n,)
        Unstretched segment lengths, m.
    time_varying : bool
        True when the right-hand side depends on t (rotating atmosphere on an inclined orbit).
    x_sym, u_sym, t_sym : casadi.SX
        The symbols of the state, input and time (s).
    xdot_expr : casadi.SX
        The right-hand side as an expression of those symbols.
    theta_kinematics : "consistent" or "paper_eq5"
        The theta_dot kinematics used (see :func:`build_model`).
    """

    params: SystemParams
    n_segments: int
    control: str
    tension_law: str
    tether_mass: str
    tether_drag: bool
    f: ca.Function
    f_t: ca.Function
    outputs: ca.Function
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    masses: np.ndarray
    sigma: np.ndarray
    time_varying: bool
    x_sym: ca.SX
    u_sym: ca.SX
    t_sym: ca.SX
    xdot_expr: ca.SX
    theta_kinematics: str = "consistent"

    def __repr__(self) -> str:
        preset = self.params.name if len(self.params.name) <= 48 else self.params.name[:45] + "..."
        return (f"TetherModel(n_segments={self.n_segments}, control={self.control!r}, nx={self.nx}, nu={self.nu}, "
                f"tension_law={self.tension_law!r}, tether_mass={self.tether_mass!r}, tether_drag={self.tether_drag}, "
                f"time_varying={self.time_varying}"
                + (f", params={preset!r}" if preset else "") + ")")

    @property
    def nx(self) -> int:
        """Number of states, 6 n + 6."""
        return 6 * self.n_segments + 6

    @property
    def nu(self) -> int:
        """Number of inputs (3 for "aero", 6 for "reaction")."""
        return len(self.input_names)

    # -- index maps (0-based, into x) -------------------------------------------------------
    def idx_phi(self, j: int = 1) -> int:
        """Index of phi_j (j = 1..n)."""
        return 3 * (self._seg(j) - 1)

    def idx_theta(self, j: int = 1) -> int:
        """Index of theta_j (j = 1..n)."""
        return 3 * (self._seg(j) - 1) + 1

    def idx_eps(self, j: int = 1) -> int:
        """Index of eps_j (j = 1..n)."""
        return 3 * (self._seg(j) - 1) + 2

    def idx_v(self, j: int = 1, k: int = 1) -> int:
        """Index of v_{k j} (component k = 1, 2, 3 of segment j's velocity)."""
        if k not in (1, 2, 3):
            raise ParameterError(f"`k` must be 1, 2 or 3; got {k!r}.")
        return 3 * self.n_segments + 3 + 3 * (self._seg(j) - 1) + (k - 1)

    @property
    def idx_euler(self) -> slice:
        """Slice of (Phi, Theta, Psi)."""
        return slice(3 * self.n_segments, 3 * self.n_segments + 3)

    @property
    def idx_rates(self) -> slice:
        """Slice of (p, q, r)."""
        return slice(6 * self.n_segments + 3, 6 * self.n_segments + 6)

    @property
    def idx_eps_all(self) -> np.ndarray:
        """Indices of eps_1..eps_n."""
        return np.array([self.idx_eps(j) for j in range(1, self.n_segments + 1)])

    def _seg(self, j: int) -> int:
        if not (isinstance(j, (int, np.integer)) and 1 <= j <= self.n_segments):
            raise ParameterError(f"segment index `j` must be an integer in 1..{self.n_segments}; got {j!r}.")
        return int(j)

    # -- numeric helpers ------------------------------------------------------------------------
    @cached_property
    def _jacobian_function(self) -> ca.Function:
        return ca.Function("AB", [self.x_sym, self.u_sym, self.t_sym],
                           [ca.jacobian(self.xdot_expr, self.x_sym), ca.jacobian(self.xdot_expr, self.u_sym)],
                           ["x", "u", "t"], ["A", "B"])

    def jacobians(self) -> ca.Function:
        """CasADi Function ``(x, u, t) -> (df/dx, df/du)``, built on first use and cached."""
        return self._jacobian_function

    def rhs(self, x, u=None, t: float = 0.0) -> np.ndarray:
        """Numeric xdot (nx,) in SI units.

        Parameters
        ----------
        x : array_like (nx,)
            State (SI units, rad).
        u : array_like (nu,), optional
            Input (rad, or N and N m); zeros if None.
        t : float
            Time (s), used by time-varying models.
        """
        x, u = self.check_state(x), self.check_input(u)
        return np.array(self.f_t(x, u, t)).ravel()

    def evaluate_outputs(self, x, u=None, t: float = 0.0) -> dict[str, np.ndarray]:
        """All outputs of :data:`OUTPUT_NAMES` at one point, as numpy arrays and floats (SI units).

        Parameters
        ----------
        x : array_like (nx,)
            State (SI units, rad).
        u : array_like (nu,), optional
            Input; zeros if None.
        t : float
            Time (s).

        Returns
        -------
        dict
            ``positions`` (3, n), m; ``tensions`` (n,), N; ``altitude``, m; ``density``, kg/m^3;
            ``airspeed``, m/s; ``dynamic_pressure``, Pa; ``alpha``, ``beta``, rad; ``node_altitudes``
            (n,), m; ``aero_force`` (3,), N (local-vertical frame). Details in the module docstring.
        """
        x, u = self.check_state(x), self.check_input(u)
        res = self.outputs(x=x, u=u, t=t)
        out = {k: np.array(v) for k, v in res.items()}
        return {k: (v if k == "positions" else v.ravel() if k in _VECTOR_OUTPUTS else v.item()) for k, v in out.items()}

    def state(self, base=None, **quantities: float) -> np.ndarray:
        """A full state (nx,) from named physical quantities, each added to its value in `base`.

        A quantity is a state name (``phi_j``, ``theta_j``, ``Phi``, ``Theta``, ``Psi`` in rad;
        ``eps_j`` in m; ``v1_j``, ``v2_j``, ``v3_j`` in m/s; ``p``, ``q``, ``r`` in rad/s) or a segment
        rate ``theta_j_dot``, ``phi_j_dot`` (rad/s) or ``eps_j_dot`` (m/s). A rate is added to the
        base's rate and sets the segment velocity through the kinematics of the module docstring at
        the new angles and stretch: ``v1 = (sigma + eps) cos(phi) theta_dot``,
        ``v2 = -(sigma + eps) phi_dot``, ``v3 = eps_dot``. Without `base` the values are absolute.

        Parameters
        ----------
        base : array_like (nx,) or Equilibrium, optional
            The state to start from (SI units, rad), e.g. ``find_equilibrium(model)``; zeros if None.
        **quantities : float
            The changes by name (SI units: rad, rad/s, m, m/s); the paper's impulses about the
            equilibrium ``eq`` are ``model.state(eq, theta_1_dot=1e-4, phi_1_dot=1e-4, q=0.01, r=0.01)``.

        Returns
        -------
        ndarray (nx,)
            The state (SI units), checked by :meth:`check_state`.
        """
        xb = np.zeros(self.nx) if base is None else self.check_state(getattr(base, "x", base))
        x, names, rates = xb.copy(), self.state_names, {}
        for key, value in quantities.items():
            head, _, j = key.removesuffix("_dot").rpartition("_")
            if key.endswith("_dot") and head in ("phi", "theta", "eps") and f"{head}_{j}" in names:
                k = {"theta": 1, "phi": 2, "eps": 3}[head]
                if f"v{k}_{j}" in quantities:
                    raise ParameterError(f"`{key}` and `v{k}_{j}` both set the same segment velocity; give one of them.")
                rates[(int(j), k)] = as_float(key, value, unit="m/s" if k == 3 else "rad/s")
            elif key in names:
                x[names.index(key)] += as_float(key, value, unit=self.state_units[names.index(key)])
            else:
                raise ParameterError(f"`{key}` is not a quantity of this model (n_segments={self.n_segments}): give a "
                                     f"state name ({', '.join(names[:3])}, ..., p, q, r) or phi_j_dot, theta_j_dot, eps_j_dot.")
        def gain(z, j, k):  # v_kj = gain * (theta_j_dot, phi_j_dot, eps_j_dot)[k - 1] at the state z
            length = self.sigma[j - 1] + z[self.idx_eps(j)]
            ang = z[self.idx_theta(j) if self.theta_kinematics == "paper_eq5" else self.idx_phi(j)]
            return 1.0 if k == 3 else -length if k == 2 else length * np.cos(ang)
        for (j, k), value in rates.items():  # the base's rate kept, `value` added
            x[self.idx_v(j, k)] = gain(x, j, k) * (xb[self.idx_v(j, k)] / gain(xb, j, k) + value)
        return self.check_state(x)

    def check_state(self, x) -> np.ndarray:
        """`x` as a finite float array of shape (nx,), or a ParameterError naming the rule (and the state).

        Parameters
        ----------
        x : array_like
            State (SI units, rad); a column (nx, 1) is accepted too.
        """
        return _finite_point("x", _as_point("x", x, self.nx, f"n_segments={self.n_segments}"), "state", self.state_names)

    def check_input(self, u) -> np.ndarray:
        """`u` as a finite float array of shape (nu,) (zeros if None), or a ParameterError.

        Parameters
        ----------
        u : array_like or None
            Input (rad, or N and N m).
        """
        if u is None:
            return np.zeros(self.nu)
        return _finite_point("u", _as_point("u", u, self.nu, f"control={self.control!r}"), "input", self.input_names)


def _finite_point(name: str, v: np.ndarray, what: str, names: tuple[str, ...]) -> np.ndarray:
    """`v` if it is finite, else a ParameterError naming the first non-finite entry."""
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        i = int(bad[0])
        raise ParameterError(f"`{name}` must be finite; {what} `{names[i]}` (index {i}) is {float(v[i])!r}.")
    return v


def _as_point(name: str, v, size: int, context: str) -> np.ndarray:
    """`v` flattened to a float array of shape (size,): strings, None, booleans and non-numbers refused."""
    if v is None or isinstance(v, (str, bytes)):
        raise ParameterError(f"`{name}` must be a real array of shape ({size},) for {context}; got {v!r}.")
    if np.asarray(v).dtype == bool:
        raise ParameterError(f"`{name}` must be a real array of shape ({size},) for {context}; got a boolean array.")
    if np.iscomplexobj(v):
        if np.any(np.imag(v) != 0):
            raise ParameterError(f"`{name}` must be real; got a complex array with nonzero imaginary parts.")
        v = np.real(v)
    try:
        arr = np.asarray(v, dtype=float).ravel()
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"`{name}` must be a real array of shape ({size},) for {context}; got {type(v).__name__} "
                             f"{v!r:.60}.") from exc
    if arr.shape != (size,):
        raise ParameterError(f"`{name}` must have shape ({size},) for {context}; got {arr.shape}.")
    return arr


def _names(n: int, control: str):
    segs = [(f"{a}_{j}", unit) for j in range(1, n + 1) for a, unit in (("phi", "rad"), ("theta", "rad"), ("eps", "m"))]
    vels = [(f"v{k}_{j}", "m/s") for j in range(1, n + 1) for k in (1, 2, 3)]
    states = segs + [("Phi", "rad"), ("Theta", "rad"), ("Psi", "rad")] + vels + [(w, "rad/s") for w in ("p", "q", "r")]
    pairs = (states, INPUTS[control])
    return tuple(tuple(item[i] for item in group) for group in pairs for i in (0, 1))


def build_model(
    params: SystemParams,
    n_segments: int = 1,
    control: ControlKind = "aero",
    *,
    tension_law: TensionLaw = "exact",
    smooth_width: float = 1.0,
    tether_mass: TetherMass = "lumped",
    tether_drag: bool | None = None,
    theta_kinematics: Literal["consistent", "paper_eq5"] = "consistent",
) -> TetherModel:
    """Build the symbolic model from the physics pieces of :mod:`tether_ocp.dynamics`.

    By default the tether has mass and cross-flow drag at every n, lumped at the nodes (at n = 1 half
    of it on the vehicle, see `tether_mass`); ``tether_mass="none"`` (n = 1) is the paper's massless,
    drag-free tether, the one of Table 2.

    Parameters
    ----------
    params : SystemParams
        Physical data and environment switches (e.g. :func:`tether_ocp.paper_1994`).
    n_segments : int
        Number of tether segments n >= 1 (equal unstretched lengths).
    control : {"aero", "reaction"}
        ``"aero"``: u = (delta_e, delta_r, delta_a) (rad) (Eqs. 12–13); ``"reaction"`` (also
        spelled ``"thrust"``, the name stored in ``TetherModel.control`` and in result keys):
        u = (Tx, Ty, Tz) (N) and (Tl, Tm, Tn) (N m) in body axes.
    tension_law : {"exact", "smooth"}
        ``"exact"`` (default, the simulation's law): T = EA max(eps, 0) / sigma. ``"smooth"``:
        max(eps, 0) replaced by ``w * log(1 + exp(eps / w))`` with w = `smooth_width`.
    smooth_width : float
        Width w of the smooth tension law (m, > 0).
    tether_mass : {"lumped", "none", "auto"}
        ``"lumped"`` (default, every n): the tether's mass (``linear_density`` x length, kg) lumped at the
        nodes: m_2..m_n each half of both adjacent segments, the vehicle m_1 half of segment 1 (the half
        next to P goes to P), so m_1 = vehicle + half the tether at n = 1. ``"none"`` (n = 1 only):
        massless, the paper's tether. ``"auto"``: the old default, ``"none"`` at n = 1 and ``"lumped"`` at
        n > 1 (the physics changes with n; kept for old scripts only).
    tether_drag : bool or None
        Cross-flow drag 0.5 rho d C_D l |v_n| v_n (N) on each node's lumped tether length l (the same
        halves as the mass; v_n the air-relative velocity normal to the tether, d and C_D from
        ``TetherParams``; dimensionless switch, off when ``params.aerodynamics`` is False). None
        (default): drag exactly when the tether has mass. True or False overrides that, e.g. a massive,
        drag-free tether, or drag on the massless n = 1 tether (lumped on m_1).
    theta_kinematics : {"consistent", "paper_eq5"}
        ``"consistent"`` (default): theta_dot = v1 / ((sigma + eps) cos(phi)). ``"paper_eq5"``: the
        cos(theta) printed in Eq. 5, kept only to show its effect in the reproduction report; it is
        kinematically wrong (the position it integrates is not the one whose velocity v describes).

    Returns
    -------
    TetherModel
    """
    if not isinstance(params, SystemParams):
        raise ParameterError(f"`params` must be a SystemParams (e.g. paper_1994()); got {type(params).__name__}.")
    n = as_int("n_segments", n_segments, minimum=1)
    if not isinstance(control, str) or control not in ("aero", "reaction", "thrust"):
        raise ParameterError(f"`control` must be one of 'aero', 'thrust'; got {control!r} ('reaction' is the same set as 'thrust').")
    control = "thrust" if control == "reaction" else control
    check_choice("tension_law", tension_law, ("exact", "smooth"))
    smooth_width = as_float("smooth_width", smooth_width, positive=True, unit="m")
    check_choice("tether_mass", tether_mass, ("lumped", "none", "auto"))
    mass_mode, drag = _tether_nodes.resolve(n, tether_mass, None if tether_drag is None else as_bool("tether_drag", tether_drag))
    check_choice("theta_kinematics", theta_kinematics, ("consistent", "paper_eq5"))
    sigma, masses, node_length = _tether_nodes.node_masses(params, n, mass_mode)
    opts = _Options(control, tension_law, smooth_width, drag, theta_kinematics)

    x = ca.SX.sym("x", 6 * n + 6)
    u = ca.SX.sym("u", len(INPUTS[control]))
    t = ca.SX.sym("t")
    xdot, out_exprs = _equations(params, opts, sigma, masses, node_length, x, u, t)
    xdot = ca.cse(xdot)

    time_varying = bool(params.rotating_atmosphere and params.aerodynamics and params.orbit.inclination != 0.0)
    f_t = ca.Function("f", [x, u, t], [xdot], ["x", "u", "t"], ["xdot"])
    f = f_t if time_varying else ca.Function("f", [x, u], [xdot], ["x", "u"], ["xdot"])
    outputs = ca.Function("outputs", [x, u, t], out_exprs, ["x", "u", "t"], list(OUTPUT_NAMES))
    sn, su, iname, iunit = _names(n, control)
    return TetherModel(params=params, n_segments=n, control=control, tension_law=tension_law, tether_mass=mass_mode,
                       tether_drag=drag, f=f, f_t=f_t, outputs=outputs, state_names=sn, state_units=su, input_names=iname,
                       input_units=iunit, masses=masses, sigma=sigma, time_varying=time_varying,
                       x_sym=x, u_sym=u, t_sym=t, xdot_expr=xdot, theta_kinematics=theta_kinematics)


class _Options(NamedTuple):
    control: str
    tension_law: str
    smooth_width: float
    tether_drag: bool
    theta_kinematics: str


def _equations(params, opts, sigma, masses, node_length, x, u, t):
    """xdot (in the paper's state order, before ``cse``) and the output expressions of :data:`OUTPUT_NAMES`."""
    n = sigma.size
    orb, teth = params.orbit, params.tether
    phi = [x[3 * j] for j in range(n)]
    theta = [x[3 * j + 1] for j in range(n)]
    vcomp = [x[3 * n + 3 + 3 * j : 3 * n + 6 + 3 * j] for j in range(n)]
    segs = [dyn.segment_kinematics(phi[j], theta[j], x[3 * j + 2], vcomp[j], sigma[j], opts.theta_kinematics)
            for j in range(n)]
    pos, vel, r_abs = dyn.node_kinematics(segs, orb.radius)
    Omega = ca.DM([0.0, orb.mean_motion, 0.0])  # local-vertical frame rate, LV components (constant)
    omega_earth = dyn.earth_rotation_lv(orb, t, params.rotating_atmosphere)
    tensions = [dyn.tension(x[3 * j + 2], teth.EA, sigma[j], opts.tension_law, opts.smooth_width) for j in range(n)]
    forces = dyn.node_forces(masses, r_abs, tensions, [s.e3 for s in segs], orb.mu)
    drag_d = teth.diameter * teth.drag_coefficient if opts.tether_drag else 0.0
    if params.aerodynamics and drag_d > 0:  # tether cross-flow drag on the nodes m_2..m_n and the vehicle's half segment
        for j in range(n):
            tangent = segs[j].e3 if j == 0 else segs[j - 1].e3 + segs[j].e3
            vrel = dyn.air_relative_velocity(vel[j], r_abs[j], Omega, omega_earth)
            rho_j = params.atmosphere.density_expr(dyn.altitude(r_abs[j], orb.earth_radius))
            forces[j] = forces[j] - dyn.tether_drag(vrel, tangent, rho_j, drag_d, node_length[j])

    Phi, Theta, Psi = x[3 * n], x[3 * n + 1], x[3 * n + 2]
    w = x[6 * n + 3 : 6 * n + 6]  # (p, q, r) relative to the local-vertical frame
    veh = params.vehicle
    inertia = (veh.Ixx, veh.Iyy, veh.Izz)
    C_bl = dcm_body_from_lv(Phi, Theta, Psi)
    V, alpha, beta = dyn.wind_angles(C_bl @ dyn.air_relative_velocity(vel[0], r_abs[0], Omega, omega_earth))
    h1 = dyn.altitude(r_abs[0], orb.earth_radius)
    rho = params.atmosphere.density_expr(h1)
    qbar = 0.5 * rho * V**2
    F_vehicle_b, M_vehicle_b, F_aero_b = dyn.vehicle_loads(opts.control, params.aerodynamics, qbar, veh, params.aero,
                                                           u, alpha, beta, w)
    M_gg, F_gg_b = dyn.gravity_gradient(orb.mu, inertia, C_bl @ r_abs[0])
    forces[0] = forces[0] + C_bl.T @ (F_vehicle_b + F_gg_b)

    acc = dyn.node_accelerations(forces, masses, vel, r_abs, Omega)
    xdot_pos, xdot_v = [], []
    for j in range(n):
        a_rel = acc[j] - (acc[j + 1] if j + 1 < n else 0)
        pos_dot, v_dot = dyn.segment_rates(phi[j], theta[j], vcomp[j], segs[j], a_rel)
        xdot_pos += pos_dot
        xdot_v += v_dot
    wdot = dyn.body_rate_derivative(inertia, w, C_bl @ Omega, M_vehicle_b + M_gg)
    euler_dot = euler_rates_matrix(Phi, Theta) @ w
    xdot = ca.vertcat(*xdot_pos, euler_dot, *xdot_v, wdot)
    node_alt = ca.vertcat(*[dyn.altitude(r_abs[j], orb.earth_radius) for j in range(n)])
    outs = [ca.horzcat(*pos), ca.vertcat(*tensions), h1, rho, V, qbar, alpha, beta, node_alt, C_bl.T @ F_aero_b]
    return xdot, outs
