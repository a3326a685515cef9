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

Dynamics: each point mass obeys Newton's law in the local-vertical frame, a frame that rotates
uniformly (rate n about y) about the Earth's centre, with exact inverse-square gravity, segment
tensions, aerodynamic forces and controls. Summing these per-mass equations over masses 1..i gives
the paper's Eq. 6, so the two are the same equations; the per-mass form costs O(n). The vehicle is a
rigid body attached at its centre of mass; its body rates (p, q, r) are relative to the
local-vertical frame (Eq. 8 with omega + Omega_p the inertial rate); its moments are aerodynamic
(Eq. 11), gravity-gradient (3 mu / r^5 r x I r, with the matching second-order force so that the
Jacobi integral is exact) and control (Eq. 13 or body torques).

Tether: segment tension ``EA * eps / sigma`` when ``eps > 0`` and zero otherwise (it cannot push);
``tension_law="smooth"`` replaces max(eps, 0) by a softplus of width ``smooth_width`` m for optimizers.
With ``tether_mass="lumped"`` the tether's mass and cross-flow drag are lumped at the nodes m_2..m_n
(each gets half of each adjacent segment) and the half segment next to the vehicle is added to m_1's
translational mass and drag; ``"none"`` is the paper's massless, drag-free tether. ``"auto"`` is
``"none"`` for n = 1 (the paper's case) and ``"lumped"`` for n > 1.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from .errors import ParameterError
from .frames import dcm_body_from_lv, euler_rates_matrix, segment_frame, wind_axes_in_body
from .params import SystemParams

__all__ = ["build_model", "TetherModel", "OUTPUT_NAMES"]

ControlKind = Literal["aero", "thrust"]
TensionLaw = Literal["exact", "smooth"]
TetherMass = Literal["auto", "none", "lumped"]

INPUTS = {
    "aero": (("delta_e", "rad"), ("delta_r", "rad"), ("delta_a", "rad")),
    "thrust": (("Tx", "N"), ("Ty", "N"), ("Tz", "N"), ("Tl", "N m"), ("Tm", "N m"), ("Tn", "N m")),
}

#: Outputs of :attr:`TetherModel.outputs`, each a function of (x, u, t).
OUTPUT_NAMES = (
    "positions",  # (3, n) position of m_1..m_n in the local-vertical frame, m (column j-1 is m_j)
    "tensions",  # (n,) segment tensions, N
    "altitude",  # vehicle altitude above the spherical Earth, m
    "density",  # air density at the vehicle, kg/m^3
    "airspeed",  # relative wind speed at the vehicle, m/s
    "dynamic_pressure",  # Pa
    "alpha",  # angle of attack, rad
    "beta",  # sideslip angle, rad
    "node_altitudes",  # (n,) altitude of m_1..m_n, m
    "aero_force",  # (3,) aerodynamic + aerodynamic-control force on the vehicle, local-vertical frame, N
)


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
    nx, nu, n_segments : int
    control : "aero" or "thrust"
    params : SystemParams
    masses : ndarray (n,)
        Translational mass of m_1..m_n, kg.
    sigma : ndarray (n,)
        Unstretched segment lengths, m.
    time_varying : bool
        True when the right-hand side depends on t (rotating atmosphere on an inclined orbit).
    """

    params: SystemParams
    n_segments: int
    control: str
    tension_law: str
    tether_mass: str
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

    @property
    def nx(self) -> int:
        return 6 * self.n_segments + 6

    @property
    def nu(self) -> int:
        return len(self.input_names)

    # -- index maps (0-based, into x) -------------------------------------------------------
    def idx_phi(self, j: int = 1) -> int:
        """Index of phi_j (j = 1..n)."""
        return 3 * (self._seg(j) - 1)

    def idx_theta(self, j: int = 1) -> int:
        return 3 * (self._seg(j) - 1) + 1

    def idx_eps(self, j: int = 1) -> int:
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
        return np.array([self.idx_eps(j) for j in range(1, self.n_segments + 1)])

    def _seg(self, j: int) -> int:
        if not (isinstance(j, (int, np.integer)) and 1 <= j <= self.n_segments):
            raise ParameterError(f"segment index `j` must be an integer in 1..{self.n_segments}; got {j!r}.")
        return int(j)

    # -- numeric helpers ------------------------------------------------------------------------
    def jacobians(self) -> ca.Function:
        """CasADi Function ``(x, u, t) -> (df/dx, df/du)``, built once per model and cached."""
        cached = self.__dict__.get("_jacobians")
        if cached is None:
            cached = ca.Function("AB", [self.x_sym, self.u_sym, self.t_sym],
                                 [ca.jacobian(self.xdot_expr, self.x_sym), ca.jacobian(self.xdot_expr, self.u_sym)],
                                 ["x", "u", "t"], ["A", "B"])
            object.__setattr__(self, "_jacobians", cached)
        return cached

    def rhs(self, x, u=None, t: float = 0.0) -> np.ndarray:
        """Numeric xdot (nx,) at state `x`, input `u` (zeros if None) and time `t`."""
        x, u = self.check_state(x), self.check_input(u)
        return np.array(self.f_t(x, u, t)).ravel()

    def evaluate_outputs(self, x, u=None, t: float = 0.0) -> dict[str, np.ndarray]:
        """All outputs at one point, as numpy arrays (positions shape (3, n))."""
        x, u = self.check_state(x), self.check_input(u)
        res = self.outputs(x=x, u=u, t=t)
        out = {k: np.array(v) for k, v in res.items()}
        return {k: (v if k == "positions" else v.ravel() if k in _VECTOR_OUTPUTS else v.item()) for k, v in out.items()}

    def check_state(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float).ravel()
        if x.shape != (self.nx,):
            raise ParameterError(f"`x` must have shape ({self.nx},) for n_segments={self.n_segments}; got {x.shape}.")
        return x

    def check_input(self, u) -> np.ndarray:
        if u is None:
            return np.zeros(self.nu)
        u = np.asarray(u, dtype=float).ravel()
        if u.shape != (self.nu,):
            raise ParameterError(f"`u` must have shape ({self.nu},) for control={self.control!r}; got {u.shape}.")
        return u


def _names(n: int, control: str):
    names, units = [], []
    for j in range(1, n + 1):
        names += [f"phi_{j}", f"theta_{j}", f"eps_{j}"]
        units += ["rad", "rad", "m"]
    names += ["Phi", "Theta", "Psi"]
    units += ["rad"] * 3
    for j in range(1, n + 1):
        names += [f"v1_{j}", f"v2_{j}", f"v3_{j}"]
        units += ["m/s"] * 3
    names += ["p", "q", "r"]
    units += ["rad/s"] * 3
    inputs = INPUTS[control]
    return tuple(names), tuple(units), tuple(a for a, _ in inputs), tuple(b for _, b in inputs)


def build_model(
    params: SystemParams,
    n_segments: int = 1,
    control: ControlKind = "aero",
    *,
    tension_law: TensionLaw = "exact",
    smooth_width: float = 1.0,
    tether_mass: TetherMass = "auto",
    theta_kinematics: Literal["consistent", "paper_eq5"] = "consistent",
) -> TetherModel:
    """Build the symbolic model.

    Parameters
    ----------
    params : SystemParams
        Physical data and environment switches (e.g. :func:`tether_ocp.paper_1994`).
    n_segments : int
        Number of tether segments n >= 1 (equal unstretched lengths).
    control : {"aero", "thrust"}
        ``"aero"``: u = (delta_e, delta_r, delta_a) in rad (Eqs. 12–13); ``"thrust"``:
        u = (Tx, Ty, Tz) N and (Tl, Tm, Tn) N m in body axes.
    tension_law : {"exact", "smooth"}
        ``"exact"`` (default, the simulation's law): T = EA max(eps, 0) / sigma. ``"smooth"``:
        max(eps, 0) replaced by ``w * log(1 + exp(eps / w))`` with w = `smooth_width` (m).
    smooth_width : float
        Width of the smooth tension law, m (> 0).
    tether_mass : {"auto", "none", "lumped"}
        See the module docstring.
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
    if isinstance(n_segments, bool) or not isinstance(n_segments, (int, np.integer)) or n_segments < 1:
        raise ParameterError(f"`n_segments` must be an integer >= 1; got {n_segments!r}.")
    n = int(n_segments)
    if control not in INPUTS:
        raise ParameterError(f"`control` must be one of {sorted(INPUTS)}; got {control!r}.")
    if tension_law not in ("exact", "smooth"):
        raise ParameterError(f"`tension_law` must be 'exact' or 'smooth'; got {tension_law!r}.")
    if not (np.isfinite(smooth_width) and smooth_width > 0):
        raise ParameterError(f"`smooth_width` must be positive (m); got {smooth_width!r}.")
    if tether_mass not in ("auto", "none", "lumped"):
        raise ParameterError(f"`tether_mass` must be 'auto', 'none' or 'lumped'; got {tether_mass!r}.")
    mass_mode = ("none" if n == 1 else "lumped") if tether_mass == "auto" else tether_mass
    if theta_kinematics not in ("consistent", "paper_eq5"):
        raise ParameterError(f"`theta_kinematics` must be 'consistent' or 'paper_eq5'; got {theta_kinematics!r}.")

    veh, aero, teth, orb = params.vehicle, params.aero, params.tether, params.orbit
    mu, R0, nrate = orb.mu, orb.radius, orb.mean_motion
    sigma = np.full(n, teth.length / n)
    lam = teth.linear_density if mass_mode == "lumped" else 0.0
    drag_d = teth.diameter * teth.drag_coefficient if mass_mode == "lumped" else 0.0
    # lumped tether: node j (j >= 2) carries half of segments j-1 and j; the vehicle node half of segment 1
    seg_len_at_node = np.array([0.5 * sigma[0]] + [0.5 * (sigma[j - 1] + sigma[j]) for j in range(1, n)])
    masses = lam * seg_len_at_node
    masses[0] += veh.mass
    if np.any(masses <= 0):
        raise ParameterError(
            f"`TetherParams.linear_density` must be > 0 when the tether mass is lumped (n={n}); got {teth.linear_density!r}."
        )

    x = ca.SX.sym("x", 6 * n + 6)
    u = ca.SX.sym("u", len(INPUTS[control]))
    t = ca.SX.sym("t")
    phi = [x[3 * j] for j in range(n)]
    theta = [x[3 * j + 1] for j in range(n)]
    eps = [x[3 * j + 2] for j in range(n)]
    Phi, Theta, Psi = x[3 * n], x[3 * n + 1], x[3 * n + 2]
    vcomp = [x[3 * n + 3 + 3 * j : 3 * n + 6 + 3 * j] for j in range(n)]
    w = x[6 * n + 3 : 6 * n + 6]  # (p, q, r) relative to the local-vertical frame

    Omega = ca.DM([0.0, nrate, 0.0])  # local-vertical frame rate, LV components (constant)
    zhat = ca.DM([0.0, 0.0, 1.0])

    # --- kinematics of the segments -----------------------------------------------------------
    frames, r_seg, v_seg, ang_rates = [], [], [], []
    for j in range(n):
        e1, e2, e3 = segment_frame(phi[j], theta[j])
        L = sigma[j] + eps[j]
        theta_dot = vcomp[j][0] / (L * ca.cos(phi[j] if theta_kinematics == "consistent" else theta[j]))
        phi_dot = -vcomp[j][1] / L
        frames.append((e1, e2, e3))
        r_seg.append(L * e3)
        v_seg.append(vcomp[j][0] * e1 + vcomp[j][1] * e2 + vcomp[j][2] * e3)
        ang_rates.append((phi_dot, theta_dot))

    # position and LV velocity of each mass: sum of the segments above it
    pos, vel = [None] * n, [None] * n
    acc_r, acc_v = ca.SX.zeros(3), ca.SX.zeros(3)
    for j in reversed(range(n)):
        acc_r = acc_r + r_seg[j]
        acc_v = acc_v + v_seg[j]
        pos[j], vel[j] = acc_r, acc_v
    r_abs = [R0 * zhat + pos[j] for j in range(n)]

    # --- environment ---------------------------------------------------------------------------
    time_varying = bool(params.rotating_atmosphere and params.aerodynamics and orb.inclination != 0.0)
    if params.rotating_atmosphere:
        ua = orb.arg_latitude0 + nrate * t
        si, ci = np.sin(orb.inclination), np.cos(orb.inclination)
        omega_earth = orb.earth_rotation_rate * ca.vertcat(si * ca.cos(ua), ci, si * ca.sin(ua))
    else:
        omega_earth = ca.DM.zeros(3)

    def air_relative_velocity(j):
        return vel[j] + ca.cross(Omega - omega_earth, r_abs[j])

    def altitude(j):
        return ca.norm_2(r_abs[j]) - orb.earth_radius

    # --- tensions ------------------------------------------------------------------------------
    tensions = []
    for j in range(n):
        if tension_law == "exact":
            stretch = ca.fmax(eps[j], 0.0)
        else:
            stretch = ca.fmax(eps[j], 0.0) + smooth_width * ca.log1p(ca.exp(-ca.fabs(eps[j]) / smooth_width))  # stable softplus
        tensions.append(teth.EA / sigma[j] * stretch)

    forces = []
    for j in range(n):
        rn = ca.norm_2(r_abs[j])
        F = -mu * masses[j] * r_abs[j] / rn**3 - tensions[j] * frames[j][2]
        if j > 0:
            F = F + tensions[j - 1] * frames[j - 1][2]
        forces.append(F)

    # tether cross-flow drag on the lumped nodes (and the vehicle's half segment)
    if params.aerodynamics and drag_d > 0:
        for j in range(n):
            tangent = frames[j][2] if j == 0 else frames[j - 1][2] + frames[j][2]
            tangent = tangent / ca.norm_2(tangent)
            vrel = air_relative_velocity(j)
            vn = vrel - ca.dot(vrel, tangent) * tangent
            rho_j = params.atmosphere.density(altitude(j))
            forces[j] = forces[j] - 0.5 * rho_j * drag_d * seg_len_at_node[j] * ca.norm_2(vn) * vn

    # --- the vehicle: aerodynamics, gravity gradient, control ------------------------------------
    C_bl = dcm_body_from_lv(Phi, Theta, Psi)
    I = ca.diag(ca.DM([veh.Ixx, veh.Iyy, veh.Izz]))
    vb = C_bl @ air_relative_velocity(0)
    V = ca.norm_2(vb)
    alpha = ca.atan2(vb[2], vb[0])
    beta = ca.asin(vb[1] / V)
    h1 = altitude(0)
    rho = params.atmosphere.density(h1)
    qbar = 0.5 * rho * V**2
    i_w, j_w, k_w = wind_axes_in_body(alpha, beta)
    p_, q_, r_ = w[0], w[1], w[2]
    Cy = aero.Cy_beta * beta + aero.Cy_p * p_ + aero.Cy_r * r_
    Cz = aero.Cz_alpha * alpha + aero.Cz_q * q_
    Cl = aero.Cl_beta * beta + aero.Cl_p * p_ + aero.Cl_r * r_
    Cm = aero.Cm_alpha * alpha + aero.Cm_q * q_
    Cn = aero.Cn_beta * beta + aero.Cn_p * p_ + aero.Cn_r * r_
    F_aero_b = qbar * veh.S * (-aero.CD * i_w + Cy * j_w + Cz * k_w)
    M_aero_b = qbar * veh.S * ca.vertcat(Cl * veh.b / 2, Cm * veh.c / 2, Cn * veh.b / 2)
    if control == "aero":
        de, dr, da = u[0], u[1], u[2]
        F_ctrl_b = qbar * veh.S * (aero.Cy_delta_r * dr * j_w + aero.Cz_delta_e * de * k_w)
        M_ctrl_b = qbar * veh.S * ca.vertcat(veh.b * aero.Cl_delta_a * da, veh.c * aero.Cm_delta_e * de, veh.b * aero.Cn_delta_r * dr)
        F_aero_total_b = F_aero_b + F_ctrl_b
        if not params.aerodynamics:
            F_aero_total_b, M_ctrl_b, M_aero_b = ca.SX.zeros(3), ca.SX.zeros(3), ca.SX.zeros(3)
        F_vehicle_b, M_vehicle_b = F_aero_total_b, M_aero_b + M_ctrl_b
    else:
        F_aero_total_b = F_aero_b if params.aerodynamics else ca.SX.zeros(3)
        M_aero_b = M_aero_b if params.aerodynamics else ca.SX.zeros(3)
        F_vehicle_b = F_aero_total_b + u[0:3]
        M_vehicle_b = M_aero_b + u[3:6]

    # gravity gradient (MacCullagh): torque 3 mu/r^5 r x I r and the matching force on the centre of mass
    rb = C_bl @ r_abs[0]
    rn = ca.norm_2(rb)
    Irb = I @ rb
    trI = veh.Ixx + veh.Iyy + veh.Izz
    M_gg = 3 * mu / rn**5 * ca.cross(rb, Irb)
    F_gg_b = 0.5 * mu * (-3 * trI * rb / rn**5 - 6 * Irb / rn**5 + 15 * ca.dot(rb, Irb) * rb / rn**7)
    forces[0] = forces[0] + C_bl.T @ (F_vehicle_b + F_gg_b)

    # --- translational dynamics in the rotating local-vertical frame -----------------------------------
    acc = [forces[j] / masses[j] - 2 * ca.cross(Omega, vel[j]) - ca.cross(Omega, ca.cross(Omega, r_abs[j])) for j in range(n)]
    xdot_pos, xdot_v = [], []
    for j in range(n):
        e1, e2, e3 = frames[j]
        phi_dot, theta_dot = ang_rates[j]
        a_rel = acc[j] - (acc[j + 1] if j + 1 < n else 0)
        # dv/dt|LV = sum vdot_k e_k + sum v_k de_k/dt  ->  vdot_p = e_p . (a_rel - sum_k v_k de_k/dt)
        ang = ca.vertcat(theta[j], phi[j])
        rates = ca.vertcat(theta_dot, phi_dot)
        dframe = sum(vcomp[j][k] * (ca.jacobian(fr, ang) @ rates) for k, fr in enumerate((e1, e2, e3)))
        rhs = a_rel - dframe
        xdot_pos += [phi_dot, theta_dot, vcomp[j][2]]
        xdot_v += [ca.dot(e1, rhs), ca.dot(e2, rhs), ca.dot(e3, rhs)]

    # --- rotational dynamics: body rates relative to the local-vertical frame --------------------------
    Omega_b = C_bl @ Omega
    w_abs = w + Omega_b
    M_total = M_vehicle_b + M_gg
    wdot = ca.solve(I, M_total - ca.cross(w_abs, I @ w_abs)) + ca.cross(w, Omega_b)
    euler_dot = euler_rates_matrix(Phi, Theta) @ w

    xdot = ca.vertcat(*xdot_pos, euler_dot, *xdot_v, wdot)
    xdot = ca.cse(xdot)

    f_t = ca.Function("f", [x, u, t], [xdot], ["x", "u", "t"], ["xdot"])
    f = f_t if time_varying else ca.Function("f", [x, u], [xdot], ["x", "u"], ["xdot"])
    out_exprs = [
        ca.horzcat(*pos),
        ca.vertcat(*tensions),
        h1,
        rho,
        V,
        qbar,
        alpha,
        beta,
        ca.vertcat(*[altitude(j) for j in range(n)]),
        C_bl.T @ F_aero_total_b,
    ]
    outputs = ca.Function("outputs", [x, u, t], out_exprs, ["x", "u", "t"], list(OUTPUT_NAMES))
    sn, su, iname, iunit = _names(n, control)
    return TetherModel(
        params=params,
        n_segments=n,
        control=control,
        tension_law=tension_law,
        tether_mass=mass_mode,
        f=f,
        f_t=f_t,
        outputs=outputs,
        state_names=sn,
        state_units=su,
        input_names=iname,
        input_units=iunit,
        masses=masses,
        sigma=sigma,
        time_varying=time_varying,
        x_sym=x,
        u_sym=u,
        t_sym=t,
        xdot_expr=xdot,
    )
