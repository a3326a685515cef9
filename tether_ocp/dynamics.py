"""The physics of the tether–vehicle system, one named piece per law (No & Cochran 1994, Eqs. 1–13).

In: CasADi expressions (states, inputs, time; SX or MX) and numeric parameters in SI units. Out:
CasADi expressions of the physical quantities: segment frames and angular rates, node positions and
velocities, tether tensions, gravity and gravity-gradient loads, the relative wind and the
aerodynamic angles, coefficients and loads, the control loads (Eqs. 12–13 or body thrusts) and the
translational and rotational state derivatives. :func:`tether_ocp.model.build_model` composes them
into ``xdot = f(x, u, t)``; each piece can also be evaluated alone (wrap it in a ``casadi.Function``).

Frames and conventions are those of :mod:`tether_ocp.frames`: the local-vertical (LV) frame rotates
at ``Omega = (0, n, 0)`` (n the orbit rate, rad/s) about the Earth's centre; vectors are 3x1 LV
components unless a name ends in ``_b`` (body components).
"""

from __future__ import annotations

from typing import NamedTuple

import casadi as ca
import numpy as np

from .frames import segment_frame, wind_axes_in_body

__all__ = [
    "Segment",
    "segment_kinematics",
    "node_kinematics",
    "earth_rotation_lv",
    "air_relative_velocity",
    "altitude",
    "tension",
    "node_forces",
    "tether_drag",
    "gravity_gradient",
    "wind_angles",
    "aero_coefficients",
    "aero_loads",
    "aero_control_loads",
    "vehicle_loads",
    "node_accelerations",
    "segment_rates",
    "body_rate_derivative",
]


class Segment(NamedTuple):
    """Kinematics of one tether segment (from :func:`segment_kinematics`), LV components.

    Attributes
    ----------
    e1, e2, e3 : casadi expression (3x1)
        Segment frame; e3 points from m_{j+1} to m_j.
    r : casadi expression (3x1)
        Segment vector ``(sigma + eps) e3`` (m).
    v : casadi expression (3x1)
        Velocity of m_j relative to m_{j+1} seen in the LV frame (m/s).
    phi_dot, theta_dot : casadi expression
        Angular rates of the segment (rad/s).
    """

    e1: ca.SX
    e2: ca.SX
    e3: ca.SX
    r: ca.SX
    v: ca.SX
    phi_dot: ca.SX
    theta_dot: ca.SX


def segment_kinematics(phi, theta, eps, v, sigma, theta_kinematics: str = "consistent") -> Segment:
    """Frame, vector, relative velocity and angular rates of a segment (Eq. 5).

    ``theta_dot = v1 / ((sigma + eps) cos(phi))``, ``phi_dot = -v2 / (sigma + eps)``.

    Parameters
    ----------
    phi, theta : casadi expression
        Out-of-plane and in-plane segment angles (rad).
    eps : casadi expression
        Stretch of the segment (m).
    v : casadi expression (3x1)
        Segment-frame components (v1, v2, v3) of the relative velocity (m/s).
    sigma : float
        Unstretched segment length (m).
    theta_kinematics : {"consistent", "paper_eq5"}
        ``"paper_eq5"`` uses the cos(theta) printed in Eq. 5 instead of cos(phi) (kinematically wrong).

    Returns
    -------
    Segment
    """
    e1, e2, e3 = segment_frame(phi, theta)
    L = sigma + eps
    theta_dot = v[0] / (L * ca.cos(phi if theta_kinematics == "consistent" else theta))
    phi_dot = -v[1] / L
    return Segment(e1, e2, e3, L * e3, v[0] * e1 + v[1] * e2 + v[2] * e3, phi_dot, theta_dot)


def node_kinematics(segments: list[Segment], radius: float) -> tuple[list, list, list]:
    """Positions and LV velocities of m_1..m_n: each is the sum of the segments above it.

    Parameters
    ----------
    segments : list of Segment
        Segments 1..n (segment n attaches to the main satellite P).
    radius : float
        Orbit radius of P (m).

    Returns
    -------
    pos, vel, r_abs : lists of casadi expressions (3x1)
        Position relative to P (m), LV velocity (m/s) and position from the Earth's centre (m).
    """
    n = len(segments)
    pos, vel = [None] * n, [None] * n
    acc_r, acc_v = ca.SX.zeros(3), ca.SX.zeros(3)
    for j in reversed(range(n)):
        acc_r = acc_r + segments[j].r
        acc_v = acc_v + segments[j].v
        pos[j], vel[j] = acc_r, acc_v
    zhat = ca.DM([0.0, 0.0, 1.0])
    return pos, vel, [radius * zhat + pos[j] for j in range(n)]


def earth_rotation_lv(orbit, t, rotating: bool):
    """The Earth's rotation vector in LV components at time `t` (rad/s); zero when not `rotating`.

    Parameters
    ----------
    orbit : OrbitParams
        Orbit of P (inclination (rad), initial argument of latitude (rad), rates (rad/s)).
    t : casadi expression
        Time (s).
    rotating : bool
        Whether the atmosphere co-rotates with the Earth.

    Returns
    -------
    casadi expression or DM (3x1)
    """
    if not rotating:
        return ca.DM.zeros(3)
    ua = orbit.arg_latitude0 + orbit.mean_motion * t
    si, ci = np.sin(orbit.inclination), np.cos(orbit.inclination)
    return orbit.earth_rotation_rate * ca.vertcat(si * ca.cos(ua), ci, si * ca.sin(ua))


def air_relative_velocity(vel, r_abs, Omega, omega_earth):
    """Velocity relative to the air, ``vel + (Omega - omega_earth) x r_abs`` (m/s).

    Parameters
    ----------
    vel : casadi expression (3x1)
        LV velocity of the point (m/s).
    r_abs : casadi expression (3x1)
        Position from the Earth's centre (m).
    Omega : DM (3x1)
        LV frame rate (rad/s).
    omega_earth : casadi expression (3x1)
        Earth rotation rate, LV components (rad/s).
    """
    return vel + ca.cross(Omega - omega_earth, r_abs)


def altitude(r_abs, earth_radius: float):
    """Altitude above the spherical Earth (m).

    Parameters
    ----------
    r_abs : casadi expression (3x1)
        Position from the Earth's centre (m).
    earth_radius : float
        Radius of the spherical Earth (m).
    """
    return ca.norm_2(r_abs) - earth_radius


def tension(eps, EA: float, sigma: float, law: str = "exact", width: float = 1.0):
    """Segment tension (N): ``EA max(eps, 0) / sigma`` (a tether cannot push), or a softplus of it.

    Parameters
    ----------
    eps : casadi expression
        Stretch (m).
    EA : float
        Axial stiffness (N).
    sigma : float
        Unstretched length (m).
    law : {"exact", "smooth"}
        ``"smooth"`` replaces max(eps, 0) by ``width * log(1 + exp(eps / width))`` (stable form).
    width : float
        Softplus width (m).
    """
    stretch = ca.fmax(eps, 0.0)
    if law != "exact":
        stretch = stretch + width * ca.log1p(ca.exp(-ca.fabs(eps) / width))
    return EA / sigma * stretch


def node_forces(masses, r_abs: list, tensions: list, e3: list, mu: float) -> list:
    """Inverse-square gravity and segment tensions on each node (N, LV components).

    Node j is pulled up its own segment j (towards m_{j+1}) and down segment j-1 (towards m_{j-1}).

    Parameters
    ----------
    masses : sequence of float
        Node masses (kg).
    r_abs : list of casadi expressions (3x1)
        Node positions from the Earth's centre (m).
    tensions : list of casadi expressions
        Segment tensions (N).
    e3 : list of casadi expressions (3x1)
        Segment axes.
    mu : float
        Earth's gravitational parameter (m^3/s^2).
    """
    forces = []
    for j in range(len(masses)):
        F = -mu * masses[j] * r_abs[j] / ca.norm_2(r_abs[j]) ** 3 - tensions[j] * e3[j]
        if j > 0:
            F = F + tensions[j - 1] * e3[j - 1]
        forces.append(F)
    return forces


def tether_drag(vrel, tangent, rho, drag_diameter: float, length: float):
    """Cross-flow drag magnitude-times-direction ``0.5 rho d l |v_n| v_n`` (N); subtract it from the force.

    Parameters
    ----------
    vrel : casadi expression (3x1)
        Air-relative velocity of the node (m/s).
    tangent : casadi expression (3x1)
        Tether direction at the node (any length; normalized here).
    rho : casadi expression
        Air density (kg/m^3).
    drag_diameter : float
        Diameter times drag coefficient (m).
    length : float
        Tether length lumped at the node (m).
    """
    tangent = tangent / ca.norm_2(tangent)
    vn = vrel - ca.dot(vrel, tangent) * tangent
    return 0.5 * rho * drag_diameter * length * ca.norm_2(vn) * vn


def gravity_gradient(mu: float, inertia: tuple[float, float, float], rb):
    """Gravity-gradient torque and the matching second-order force (MacCullagh), body components.

    Torque ``3 mu / r^5 r x I r`` (N m); force
    ``mu/2 (-3 tr(I) r / r^5 - 6 I r / r^5 + 15 (r . I r) r / r^7)`` (N), so the Jacobi integral is exact.

    Parameters
    ----------
    mu : float
        Gravitational parameter (m^3/s^2).
    inertia : (Ixx, Iyy, Izz)
        Principal moments of inertia (kg m^2).
    rb : casadi expression (3x1)
        Position of the body from the Earth's centre, body components (m).

    Returns
    -------
    M_gg, F_gg : casadi expressions (3x1)
    """
    I = ca.diag(ca.DM(list(inertia)))
    rn = ca.norm_2(rb)
    Irb = I @ rb
    trI = inertia[0] + inertia[1] + inertia[2]
    M_gg = 3 * mu / rn**5 * ca.cross(rb, Irb)
    F_gg = 0.5 * mu * (-3 * trI * rb / rn**5 - 6 * Irb / rn**5 + 15 * ca.dot(rb, Irb) * rb / rn**7)
    return M_gg, F_gg


def wind_angles(vb):
    """Airspeed V (m/s), angle of attack alpha = atan2(w, u) and sideslip beta = asin(v / V) (rad).

    Parameters
    ----------
    vb : casadi expression (3x1)
        Air-relative velocity in body components (m/s).
    """
    V = ca.norm_2(vb)
    return V, ca.atan2(vb[2], vb[0]), ca.asin(vb[1] / V)


def aero_coefficients(aero, alpha, beta, rates):
    """Linear force and moment coefficients (Cy, Cz, Cl, Cm, Cn), dimensionless (Eq. 10).

    Parameters
    ----------
    aero : AeroCoefficients
        Stability derivatives (1/rad; rate derivatives in s/rad).
    alpha, beta : casadi expression
        Aerodynamic angles (rad).
    rates : casadi expression (3x1)
        Body rates (p, q, r) relative to the LV frame (rad/s).
    """
    p_, q_, r_ = rates[0], rates[1], rates[2]
    Cy = aero.Cy_beta * beta + aero.Cy_p * p_ + aero.Cy_r * r_
    Cz = aero.Cz_alpha * alpha + aero.Cz_q * q_
    Cl = aero.Cl_beta * beta + aero.Cl_p * p_ + aero.Cl_r * r_
    Cm = aero.Cm_alpha * alpha + aero.Cm_q * q_
    Cn = aero.Cn_beta * beta + aero.Cn_p * p_ + aero.Cn_r * r_
    return Cy, Cz, Cl, Cm, Cn


def aero_loads(qbar, vehicle, aero, wind_axes, alpha, beta, rates):
    """Aerodynamic force (N) and moment (N m) on the vehicle, body components (Eqs. 10–11).

    Parameters
    ----------
    qbar : casadi expression
        Dynamic pressure (Pa).
    vehicle : VehicleParams
        Reference area S (m^2), span b (m) and chord c (m).
    aero : AeroCoefficients
        Drag coefficient and stability derivatives.
    wind_axes : (i_w, j_w, k_w)
        Wind axes in body components (:func:`tether_ocp.frames.wind_axes_in_body`).
    alpha, beta : casadi expression
        Aerodynamic angles (rad).
    rates : casadi expression (3x1)
        Body rates relative to the LV frame (rad/s).

    Returns
    -------
    F_b, M_b : casadi expressions (3x1)
    """
    i_w, j_w, k_w = wind_axes
    Cy, Cz, Cl, Cm, Cn = aero_coefficients(aero, alpha, beta, rates)
    F_b = qbar * vehicle.S * (-aero.CD * i_w + Cy * j_w + Cz * k_w)
    M_b = qbar * vehicle.S * ca.vertcat(Cl * vehicle.b / 2, Cm * vehicle.c / 2, Cn * vehicle.b / 2)
    return F_b, M_b


def aero_control_loads(qbar, vehicle, aero, u, wind_axes):
    """Force (N) and moment (N m) of the control surfaces, body components (Eqs. 12–13).

    Parameters
    ----------
    qbar : casadi expression
        Dynamic pressure (Pa).
    vehicle : VehicleParams
        Reference area S (m^2), span b (m) and chord c (m).
    aero : AeroCoefficients
        Control derivatives (1/rad).
    u : casadi expression (3x1)
        Deflections (delta_e, delta_r, delta_a) (rad).
    wind_axes : (i_w, j_w, k_w)
        Wind axes in body components (:func:`tether_ocp.frames.wind_axes_in_body`).
    """
    _, j_w, k_w = wind_axes
    de, dr, da = u[0], u[1], u[2]
    F_b = qbar * vehicle.S * (aero.Cy_delta_r * dr * j_w + aero.Cz_delta_e * de * k_w)
    M_b = qbar * vehicle.S * ca.vertcat(vehicle.b * aero.Cl_delta_a * da, vehicle.c * aero.Cm_delta_e * de,
                                        vehicle.b * aero.Cn_delta_r * dr)
    return F_b, M_b


def vehicle_loads(control: str, aerodynamics: bool, qbar, vehicle, aero, u, alpha, beta, rates):
    """Total non-gravitational force (N) and moment (N m) on the vehicle, body components.

    Parameters
    ----------
    control : {"aero", "thrust"}
        ``"aero"``: `u` are deflections (rad); ``"thrust"``: `u` = (Tx, Ty, Tz) (N), (Tl, Tm, Tn) (N m).
    aerodynamics : bool
        False switches every aerodynamic load (and the aerodynamic controls) off.
    qbar : casadi expression
        Dynamic pressure (Pa).
    vehicle : VehicleParams
        Reference area S (m^2), span b (m) and chord c (m).
    aero : AeroCoefficients
        Aerodynamic and control derivatives.
    u : casadi expression (3x1 or 6x1)
        Control input (rad, or N and N m).
    alpha, beta : casadi expression
        Aerodynamic angles (rad).
    rates : casadi expression (3x1)
        Body rates relative to the LV frame (rad/s).

    Returns
    -------
    F_b, M_b, F_aero_b : casadi expressions (3x1)
        Total force, total moment, and the aerodynamic part of the force (an output of the model).
    """
    axes = wind_axes_in_body(alpha, beta)
    F_aero_b, M_aero_b = aero_loads(qbar, vehicle, aero, axes, alpha, beta, rates)
    if control == "aero":
        F_ctrl_b, M_ctrl_b = aero_control_loads(qbar, vehicle, aero, u, axes)
        F_aero_total_b = F_aero_b + F_ctrl_b
        if not aerodynamics:
            F_aero_total_b, M_ctrl_b, M_aero_b = ca.SX.zeros(3), ca.SX.zeros(3), ca.SX.zeros(3)
        return F_aero_total_b, M_aero_b + M_ctrl_b, F_aero_total_b
    F_aero_total_b = F_aero_b if aerodynamics else ca.SX.zeros(3)
    M_aero_b = M_aero_b if aerodynamics else ca.SX.zeros(3)
    return F_aero_total_b + u[0:3], M_aero_b + u[3:6], F_aero_total_b


def node_accelerations(forces: list, masses, vel: list, r_abs: list, Omega) -> list:
    """Acceleration of each node seen in the rotating LV frame (m/s^2): F/m - Coriolis - centrifugal.

    Parameters
    ----------
    forces : list of casadi expressions (3x1)
        Total force on each node (N).
    masses : sequence of float
        Node masses (kg).
    vel : list of casadi expressions (3x1)
        LV velocities (m/s).
    r_abs : list of casadi expressions (3x1)
        Positions from the Earth's centre (m).
    Omega : DM (3x1)
        LV frame rate (rad/s).
    """
    return [forces[j] / masses[j] - 2 * ca.cross(Omega, vel[j]) - ca.cross(Omega, ca.cross(Omega, r_abs[j]))
            for j in range(len(masses))]


def segment_rates(phi, theta, v, segment: Segment, a_rel):
    """State derivatives of one segment: (phi_dot, theta_dot, eps_dot) and (v1_dot, v2_dot, v3_dot).

    ``dv/dt|LV = sum vdot_k e_k + sum v_k de_k/dt``, so ``vdot_p = e_p . (a_rel - sum_k v_k de_k/dt)``.

    Parameters
    ----------
    phi, theta : casadi symbols
        The segment's angles (rad); symbols, since the frame is differentiated with respect to them.
    v : casadi expression (3x1)
        Segment-frame velocity components (m/s).
    segment : Segment
        From :func:`segment_kinematics`.
    a_rel : casadi expression (3x1)
        Acceleration of m_j relative to m_{j+1} in the LV frame (m/s^2).

    Returns
    -------
    pos_dot, v_dot : lists of 3 casadi expressions
    """
    ang = ca.vertcat(theta, phi)
    rates = ca.vertcat(segment.theta_dot, segment.phi_dot)
    frame = (segment.e1, segment.e2, segment.e3)
    dframe = sum(v[k] * (ca.jacobian(fr, ang) @ rates) for k, fr in enumerate(frame))
    rhs = a_rel - dframe
    return [segment.phi_dot, segment.theta_dot, v[2]], [ca.dot(e, rhs) for e in frame]


def body_rate_derivative(inertia: tuple[float, float, float], w, Omega_b, moment):
    """d(p, q, r)/dt of rates relative to the LV frame (rad/s^2), Euler's equations (Eq. 8).

    ``wdot = I^-1 (M - w_abs x I w_abs) + w x Omega_b`` with ``w_abs = w + Omega_b``.

    Parameters
    ----------
    inertia : (Ixx, Iyy, Izz)
        Principal moments of inertia (kg m^2).
    w : casadi expression (3x1)
        Body rates relative to the LV frame (rad/s).
    Omega_b : casadi expression (3x1)
        LV frame rate in body components (rad/s).
    moment : casadi expression (3x1)
        Total moment, body components (N m).
    """
    I = ca.diag(ca.DM(list(inertia)))
    w_abs = w + Omega_b
    return ca.solve(I, moment - ca.cross(w_abs, I @ w_abs)) + ca.cross(w, Omega_b)
