"""An independent Cartesian formulation of the tether–vehicle dynamics, for cross-checking the model.

In: a :class:`~tether_ocp.params.SystemParams`, the number of tether segments, the control kind, and
the lumped masses and unstretched segment lengths (taken from the model under test, so that both
formulations lump the tether the same way). Out: a plain-numpy right-hand side ``rhs(t, y, u)`` in
non-rotating inertial axes, the map ``from_lv_state`` from the model's state (tether angles,
stretches, Euler angles, segment velocities, body rates) to this state, and the map ``to_lv`` back
to local-vertical (LV) positions and attitude.

Nothing here uses the LV-frame equations of motion: each mass obeys Newton's law in inertial axes
(point-mass gravity, segment tensions, tether cross-flow drag, and on the vehicle aerodynamics,
controls and the second-order gravity-gradient force), and the vehicle's attitude is an inertial
quaternion driven by Euler's equations in body axes. The LV frame appears only in the two state
maps and in the body rates relative to LV that the aerodynamic damping derivatives multiply.

State ``y`` (length ``6n + 7``)
-------------------------------
``y[0:3n]``   positions of m_1..m_n, inertial axes, m (row j of ``reshape(n, 3)`` is m_{j+1})
``y[3n:6n]``  their inertial velocities, m/s
``y[6n:6n+4]`` quaternion (scalar first, Hamilton product) of the body-to-inertial rotation
``y[6n+4:]``  inertial angular velocity of the vehicle in body axes, rad/s

Positions and velocities are measured from the Earth's centre (``origin="earth"``) or, by default,
from the main satellite P (``origin="satellite"``), whose inertial motion is known in closed form:
the axes are inertial either way, but the second choice keeps the 6578 km offset out of the
integrated numbers, so that ``rtol=1e-12`` bounds the error of the ~100 km quantities compared.

Orbit of P: circular, radius ``R0``, rate ``n = sqrt(mu / R0^3)``, argument of latitude
``u = u0 + n t``, inclination ``i`` about the inertial X axis (the ascending node; its longitude is
immaterial for a spherical Earth with an axisymmetric atmosphere).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from scipy.integrate import solve_ivp

from tether_ocp.params import SystemParams

__all__ = ["CartesianReference", "quat_to_dcm"]


# ---------------------------------------------------------------- rotations (complex-step safe)
def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product, scalar first."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return np.array(
        [
            a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
        ]
    )


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (numpy's cross is slow for 3-vectors)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _add(a, b) -> tuple:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _sub(a, b) -> tuple:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _scale(c, a) -> tuple:
    return (c * a[0], c * a[1], c * a[2])


def _crs(a, b) -> tuple:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _axis_quat(axis: int, angle) -> np.ndarray:
    """Quaternion of an active rotation by `angle` about coordinate axis `axis` (0, 1, 2)."""
    q = [np.cos(angle / 2) + 0 * angle, 0 * angle, 0 * angle, 0 * angle]
    q[1 + axis] = np.sin(angle / 2)
    return np.array(q)


def quat_to_dcm(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of the unit quaternion `q` (scalar first): v_inertial = C @ v_body."""
    q0, q1, q2, q3 = q
    return np.array(
        [
            [q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
            [2 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 - q0 * q1)],
            [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3],
        ]
    )


# LV axes at u = 0, i = 0 are (x, y, z)_LV = (Y, Z, X)_inertial: a cyclic permutation, i.e. a
# rotation by 120 degrees about (1, 1, 1)/sqrt(3).
_Q_LV0 = np.array([0.5, 0.5, 0.5, 0.5])


def _fast_density(atmosphere, n: int):
    """``atmosphere.density`` of n altitudes, evaluated through CasADi's buffer API (~5 us a call)."""
    import casadi as ca

    h = ca.MX.sym("h", n)
    fun = ca.Function("density", [h], [atmosphere.density_expr(h)])
    buf, trigger = fun.buffer()
    h_buf, out = np.zeros(n), np.zeros(n)
    buf.set_arg(0, memoryview(h_buf))
    buf.set_res(0, memoryview(out))

    def density(altitude: np.ndarray) -> np.ndarray:
        h_buf[:] = altitude
        trigger()
        return out.copy()

    density.keep_alive = (fun, buf, h_buf, out)
    return density


class CartesianReference:
    """Newton–Euler dynamics of the lumped tether and the rigid vehicle in inertial axes.

    Parameters
    ----------
    params : SystemParams
        The system; ``params.orbit``, ``params.vehicle``, ``params.aero``, ``params.tether``,
        ``params.atmosphere`` and the switches ``aerodynamics`` and ``rotating_atmosphere`` are read.
    n_segments : int
        Number of tether segments n (masses m_1 = vehicle .. m_n; segment n ends at P).
    control : {"aero", "thrust"}
        ``"aero"``: u = (δe, δr, δa), rad. ``"thrust"``: u = (Tx, Ty, Tz, Tl, Tm, Tn), body-axis
        force (N) and torque (N m) on the vehicle.
    masses : array_like, shape (n,)
        Translational masses of m_1..m_n, kg.
    sigma : array_like, shape (n,)
        Unstretched lengths of segments 1..n, m.
    vehicle_tether_drag : bool
        With the tether's drag on, whether the vehicle node also carries the cross-flow drag of half
        of segment 1 (tangent e3_1). Nodes 2..n always do (tangent normalize(e3_{j-1} + e3_j)).
    tether_drag : bool or None
        Whether the tether's cross-flow drag acts at all; None: for n > 1 only (a massless n = 1 tether).
    origin : {"satellite", "earth"}
        Where positions and velocities in ``y`` are measured from (the axes are inertial either way).
    """

    def __init__(
        self,
        params: SystemParams,
        n_segments: int,
        control: Literal["aero", "thrust"],
        *,
        masses,
        sigma,
        vehicle_tether_drag: bool = True,
        tether_drag: bool | None = None,
        origin: Literal["satellite", "earth"] = "satellite",
    ) -> None:
        if control not in ("aero", "thrust"):
            raise ValueError(f"`control` must be 'aero' or 'thrust'; got {control!r}.")
        if origin not in ("satellite", "earth"):
            raise ValueError(f"`origin` must be 'satellite' or 'earth'; got {origin!r}.")
        masses = np.asarray(masses, dtype=float).ravel()
        sigma = np.asarray(sigma, dtype=float).ravel()
        if masses.shape != (n_segments,) or sigma.shape != (n_segments,):
            raise ValueError(
                f"`masses` and `sigma` must have shape ({n_segments},); got {masses.shape} and {sigma.shape}."
            )
        self.params = params
        self.n = n_segments
        self.control = control
        self.masses = masses
        self.sigma = sigma
        self.origin = origin
        self.nu = 3 if control == "aero" else 6
        self.ny = 6 * n_segments + 7
        orb = params.orbit
        self.mu = orb.mu
        self.R0 = orb.radius
        self.mean_motion = np.sqrt(orb.mu / orb.radius**3)
        self.inertia = np.array([params.vehicle.Ixx, params.vehicle.Iyy, params.vehicle.Izz])
        self._density = _fast_density(params.atmosphere, n_segments)
        self._sigma_list, self._mass_list = sigma.tolist(), masses.tolist()  # Python floats for `rhs`
        # Tether cross-flow drag lumped on the nodes (by default only when n > 1, i.e. when the tether has mass).
        self.drag_length = np.zeros(n_segments)
        if n_segments > 1 if tether_drag is None else tether_drag:
            self.drag_length[1:] = 0.5 * (sigma[:-1] + sigma[1:])
            if vehicle_tether_drag:
                self.drag_length[0] = 0.5 * sigma[0]

    # ------------------------------------------------------------ the LV frame and P
    def _lv_quat(self, t) -> np.ndarray:
        """Quaternion of the LV-to-inertial rotation at time `t` (complex-step safe)."""
        u = self.params.orbit.arg_latitude0 + self.mean_motion * t
        q = _quat_mul(_axis_quat(2, u), _Q_LV0 + 0 * u)
        return _quat_mul(_axis_quat(0, self.params.orbit.inclination + 0 * u), q)

    def lv_to_inertial(self, t) -> np.ndarray:
        """C_il(t), shape (3, 3): inertial components of a vector given in LV components.

        Columns: x_LV (flight direction), y_LV (orbit normal), z_LV (radial); equal to the
        rotation of the quaternion ``_lv_quat(t)`` (written out for speed; a test checks).
        """
        u = self.params.orbit.arg_latitude0 + self.mean_motion * t
        i = self.params.orbit.inclination
        cu, su, ci, si = np.cos(u), np.sin(u), np.cos(i), np.sin(i)
        return np.array([[-su, 0.0 * cu, cu], [ci * cu, -si + 0.0 * cu, ci * su], [si * cu, ci + 0.0 * cu, si * su]])

    def satellite_state(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Inertial position, velocity and acceleration of P at time `t`."""
        C = self.lv_to_inertial(t)
        n, R0 = self.mean_motion, self.R0
        return C[:, 2] * R0, C[:, 0] * (n * R0), -C[:, 2] * (self.mu / R0**2)

    # ------------------------------------------------------------ state maps
    def from_lv_state(self, x, t) -> np.ndarray:
        """Map the model's LV state `x` (6n + 6) at time `t` to ``y`` (6n + 7). Complex-step safe."""
        n = self.n
        x = np.asarray(x)
        phi, theta, eps = x[0 : 3 * n : 3], x[1 : 3 * n : 3], x[2 : 3 * n : 3]
        Phi, Theta, Psi = x[3 * n : 3 * n + 3]
        vseg = x[3 * n + 3 : 6 * n + 3].reshape(n, 3)
        pqr = x[6 * n + 3 : 6 * n + 6]
        cf, sf, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
        e1 = np.stack([-ct, 0 * ct, st], axis=1)
        e2 = np.stack([-sf * st, cf, -sf * ct], axis=1)
        e3 = np.stack([-cf * st, -sf, -cf * ct], axis=1)
        r_seg = (self.sigma + eps)[:, None] * e3
        v_seg = vseg[:, 0:1] * e1 + vseg[:, 1:2] * e2 + vseg[:, 2:3] * e3
        # LV position / LV-seen velocity of m_j relative to P: sums over the segments above it.
        rho = np.cumsum(r_seg[::-1], axis=0)[::-1]
        vel = np.cumsum(v_seg[::-1], axis=0)[::-1]
        Omega = np.array([0.0, self.mean_motion, 0.0])
        C_il = self.lv_to_inertial(t)
        pos_rel = rho @ C_il.T
        vel_rel = (vel + _cross(Omega, rho)) @ C_il.T
        if self.origin == "earth":
            P, Pdot, _ = self.satellite_state(t)
            pos_rel, vel_rel = pos_rel + P, vel_rel + Pdot
        # Body attitude: C_lb = C_bl^T = Rz(Psi) Ry(Theta) Rx(Phi) as active rotations.
        q_lb = _quat_mul(_axis_quat(2, Psi), _quat_mul(_axis_quat(1, Theta), _axis_quat(0, Phi)))
        q_ib = _quat_mul(self._lv_quat(t), q_lb)
        C_bl = quat_to_dcm(q_lb).T
        omega = pqr + C_bl @ Omega
        return np.concatenate([pos_rel.ravel(), vel_rel.ravel(), q_ib, omega])

    def to_lv(self, y, t) -> dict[str, np.ndarray]:
        """LV positions of the masses, body attitude and rates relative to LV from ``y`` at `t`.

        Returns
        -------
        dict with ``"positions"`` (3, n) m, ``"velocities"`` (3, n) LV-seen m/s, ``"C_bl"`` (3, 3)
        (LV components to body components), ``"pqr"`` (3,) rad/s relative to LV, body axes.
        """
        n = self.n
        y = np.asarray(y, dtype=float)
        pos = y[: 3 * n].reshape(n, 3)
        vel = y[3 * n : 6 * n].reshape(n, 3)
        if self.origin == "earth":
            P, Pdot, _ = self.satellite_state(t)
            pos, vel = pos - P, vel - Pdot
        C_il = self.lv_to_inertial(t)
        Omega = np.array([0.0, self.mean_motion, 0.0])
        rho = pos @ C_il
        v_lv = vel @ C_il - _cross(Omega, rho)
        q = y[6 * n : 6 * n + 4]
        C_ib = quat_to_dcm(q / np.linalg.norm(q))
        C_bl = C_ib.T @ C_il
        pqr = y[6 * n + 4 :] - C_bl @ Omega
        return {"positions": rho.T, "velocities": v_lv.T, "C_bl": C_bl, "pqr": pqr}

    # ------------------------------------------------------------ right-hand side
    # Written on Python floats, 3-vectors as tuples: for a handful of masses this is ~10x faster
    # than numpy's per-call overhead, and the one-orbit runs call it ~10^5 times.
    def rhs(self, t: float, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """dy/dt at time `t` (s) for state `y` (6n + 7) and constant control `u` (3 or 6)."""
        n, mu, R0, nm = self.n, self.mu, self.R0, self.mean_motion
        p = self.params
        y = np.asarray(y, dtype=float).tolist()
        u = np.asarray(u, dtype=float).ravel().tolist()
        if len(u) != self.nu:
            raise ValueError(f"`u` must have length {self.nu} for control={self.control!r}; got {len(u)}.")
        pos = [tuple(y[3 * j : 3 * j + 3]) for j in range(n)]
        vel = [tuple(y[3 * n + 3 * j : 3 * n + 3 * j + 3]) for j in range(n)]
        q = y[6 * n : 6 * n + 4]
        omega = tuple(y[6 * n + 4 : 6 * n + 7])

        # P on its circular orbit; LV axes x (flight direction), y (orbit normal), z (radial).
        arg = p.orbit.arg_latitude0 + nm * t
        cu, su = math.cos(arg), math.sin(arg)
        ci, si = math.cos(p.orbit.inclination), math.sin(p.orbit.inclination)
        z_lv = (cu, ci * su, si * su)
        y_lv = (0.0, -si, ci)
        P = _scale(R0, z_lv)
        Pdot = _scale(nm * R0, (-su, ci * cu, si * cu))
        g_P = _scale(-mu / R0**2, z_lv)  # P's acceleration = gravity at P
        if self.origin == "satellite":
            R = [_add(r, P) for r in pos]
            V = [_add(v, Pdot) for v in vel]
            top, frame_acc = (0.0, 0.0, 0.0), g_P
        else:
            R, V, top, frame_acc = pos, vel, P, (0.0, 0.0, 0.0)

        # Point-mass gravity on every mass.
        acc = []
        for Rj in R:
            r2 = _dot(Rj, Rj)
            acc.append(_sub(_scale(-mu / (r2 * math.sqrt(r2)), Rj), frame_acc))
        force = [[0.0, 0.0, 0.0] for _ in range(n)]

        # Segment tensions: segment j joins m_j to m_{j+1}; m_{n+1} = P (prescribed motion).
        e3 = []  # unit vectors from m_{j+1} to m_j
        for j in range(n):
            d = _sub(pos[j + 1] if j + 1 < n else top, pos[j])
            L = math.sqrt(_dot(d, d))
            e3.append(_scale(-1.0 / L, d))
            T = p.tether.EA * max(L - self._sigma_list[j], 0.0) / self._sigma_list[j]
            for k in range(3):
                force[j][k] += T * d[k] / L
                if j + 1 < n:
                    force[j + 1][k] -= T * d[k] / L

        # Air-relative velocities and densities.
        if p.aerodynamics:
            wE = p.orbit.earth_rotation_rate if p.rotating_atmosphere else 0.0
            V_air = [(Vj[0] + wE * Rj[1], Vj[1] - wE * Rj[0], Vj[2]) for Rj, Vj in zip(R, V)]
            density = self._density(np.array([math.sqrt(_dot(Rj, Rj)) for Rj in R]) - p.orbit.earth_radius).tolist()

        # Cross-flow drag of the lumped tether on the nodes: -1/2 rho C_D d l |V_n| V_n.
        if p.aerodynamics and self.drag_length.any():
            tp = p.tether
            for j in range(n):
                ell = float(self.drag_length[j])
                if ell == 0.0:
                    continue
                tang = e3[0] if j == 0 else _add(e3[j - 1], e3[j])
                tang = _scale(1.0 / math.sqrt(_dot(tang, tang)), tang)
                Vn = _sub(V_air[j], _scale(_dot(V_air[j], tang), tang))
                c = 0.5 * density[j] * tp.drag_coefficient * tp.diameter * ell * math.sqrt(_dot(Vn, Vn))
                for k in range(3):
                    force[j][k] -= c * Vn[k]

        # Vehicle: C_ib from the quaternion; body components by C_ib^T.
        C = quat_to_dcm(q).tolist()
        to_body = lambda v: (  # noqa: E731
            C[0][0] * v[0] + C[1][0] * v[1] + C[2][0] * v[2],
            C[0][1] * v[0] + C[1][1] * v[1] + C[2][1] * v[2],
            C[0][2] * v[0] + C[1][2] * v[1] + C[2][2] * v[2],
        )
        Ix, Iy, Iz = self.inertia.tolist()
        # Second-order gravity gradient: F = -grad V2, M = 3 mu / r^5 r x (I r), body axes.
        rb = to_body(R[0])
        s2 = _dot(rb, rb)
        s5 = s2 * s2 * math.sqrt(s2)
        Ir = (Ix * rb[0], Iy * rb[1], Iz * rb[2])
        k5 = 5.0 * _dot(rb, Ir) / s2
        F_b = _scale(-1.5 * mu / s5, tuple((Ix + Iy + Iz - k5) * rb[k] + 2.0 * Ir[k] for k in range(3)))
        M_b = _scale(3.0 * mu / s5, _crs(rb, Ir))
        if p.aerodynamics:
            a, S, c, b = p.aero, p.vehicle.S, p.vehicle.c, p.vehicle.b
            ub, vb, wb = to_body(V_air[0])
            Vm = math.sqrt(ub * ub + vb * vb + wb * wb)
            alpha, beta = math.atan2(wb, ub), math.asin(vb / Vm)
            qS = 0.5 * density[0] * Vm * Vm * S
            ca_, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
            # Body rates relative to the LV frame, which turns at n about y_LV.
            yb = to_body(y_lv)
            pr, qr, rr = (omega[k] - nm * yb[k] for k in range(3))
            Cx = -a.CD
            Cy = a.Cy_beta * beta + a.Cy_p * pr + a.Cy_r * rr
            Cz = a.Cz_alpha * alpha + a.Cz_q * qr
            Cl = (a.Cl_beta * beta + a.Cl_p * pr + a.Cl_r * rr) * b / 2
            Cm = (a.Cm_alpha * alpha + a.Cm_q * qr) * c / 2
            Cn = (a.Cn_beta * beta + a.Cn_p * pr + a.Cn_r * rr) * b / 2
            if self.control == "aero":
                de, dr, da = u
                Cy += a.Cy_delta_r * dr
                Cz += a.Cz_delta_e * de
                Cl += b * a.Cl_delta_a * da
                Cm += c * a.Cm_delta_e * de
                Cn += b * a.Cn_delta_r * dr
            # Wind axes in body components: i_w, j_w, k_w.
            F_b = _add(
                F_b,
                _scale(qS, (Cx * ca_ * cb - Cy * ca_ * sb - Cz * sa, Cx * sb + Cy * cb, Cx * sa * cb - Cy * sa * sb + Cz * ca_)),
            )
            M_b = _add(M_b, _scale(qS, (Cl, Cm, Cn)))
        if self.control == "thrust":
            F_b = _add(F_b, tuple(u[:3]))
            M_b = _add(M_b, tuple(u[3:]))
        F_i = (
            C[0][0] * F_b[0] + C[0][1] * F_b[1] + C[0][2] * F_b[2],
            C[1][0] * F_b[0] + C[1][1] * F_b[1] + C[1][2] * F_b[2],
            C[2][0] * F_b[0] + C[2][1] * F_b[1] + C[2][2] * F_b[2],
        )
        for k in range(3):
            force[0][k] += F_i[k]

        # Newton for the masses, Euler for the vehicle, quaternion kinematics q' = q (0, w) / 2.
        out = [c for v in vel for c in v]
        for j in range(n):
            out.extend(acc[j][k] + force[j][k] / self._mass_list[j] for k in range(3))
        out.extend(_quat_mul(q, (0.0,) + omega) * 0.5)
        gyro = _crs(omega, (Ix * omega[0], Iy * omega[1], Iz * omega[2]))
        out.extend(((M_b[0] - gyro[0]) / Ix, (M_b[1] - gyro[1]) / Iy, (M_b[2] - gyro[2]) / Iz))
        return np.array(out)

    # ------------------------------------------------------------ integration
    def simulate(self, y0, u, t_eval, *, rtol: float = 1e-12):
        """Integrate from ``y0`` at ``t_eval[0]`` with constant `u` by DOP853; returns the solve_ivp result."""
        t_eval = np.asarray(t_eval, dtype=float)
        n = self.n
        scale = np.concatenate(
            [
                np.full(3 * n, 1e-7 if self.origin == "satellite" else 1e-6),  # m
                np.full(3 * n, 1e-10),  # m/s
                np.full(4, 1e-15),
                np.full(3, 1e-15),  # rad/s
            ]
        )
        return solve_ivp(
            self.rhs,
            (t_eval[0], t_eval[-1]),
            np.asarray(y0, dtype=float),
            method="DOP853",
            t_eval=t_eval,
            args=(np.asarray(u, dtype=float),),
            rtol=rtol,
            atol=scale,
        )
