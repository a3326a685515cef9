"""The model agrees with an independent Cartesian formulation of the same physics.

`reference_cartesian.CartesianReference` writes Newton's law for each lumped mass and Euler's
equations for the vehicle in inertial axes, with an inertial quaternion; it shares with
:func:`tether_ocp.model.build_model` only the parameters (and the lumped masses, segment lengths
and whether the tether's drag is on: build_model's default massive, drag-carrying tether at n = 1
and 3, and the paper's massless one at n = 1). Two checks:

* instantaneous: at perturbed near-equilibrium states, the inertial accelerations, quaternion rate
  and angular acceleration implied by the model's ``f_t(x, u, t)`` (the state map
  ``from_lv_state`` differentiated along ``(xdot, 1)`` by complex step, so exactly) equal the
  reference's right-hand side to 1e-9 (seen: <= 7e-13). The same state maps to the same
  inertial velocities on both sides, so a difference of LV-seen accelerations is the inertial
  difference rotated by C_li: one number measures both;
* trajectories over one orbit of P with aerodynamics on: both integrated by DOP853 at rtol 1e-12,
  the LV positions of every mass and the attitude matrix C_bl agree to 1e-6 of their excursion
  (seen: <= 1e-11). The constant aileron (and the thrust case's roll torque) spins the vehicle
  slowly in roll, since nothing but Cl_beta * beta resists a steady roll moment, so the attitude
  excursion is the full range of C_bl (~2): the runs exercise the nonlinear attitude model.

The reference's own state maps, gravity-gradient loads and Jacobi integral are checked at the end,
against the physics alone, so that agreement cannot come from a shared mistake in the maps.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from reference_cartesian import CartesianReference, quat_to_dcm
from tether_ocp.model import build_model
from tether_ocp.params import SystemParams, paper_1994

# Small constant controls (rad; N and N m): enough to break the symmetry of every axis.
U_AERO = np.array([0.01, 0.005, -0.004])
U_THRUST = np.array([0.5, 0.2, -0.3, 0.01, -0.02, 0.015])
COMPLEX_STEP = 1e-30


def _control(control: str) -> np.ndarray:
    return U_AERO if control == "aero" else U_THRUST


@functools.cache
def _pair(params: SystemParams, n: int, control: str, tether_mass: str = "lumped"):
    """The model (build_model's default tether unless `tether_mass` says) and the reference with the same lumping and drag."""
    model = build_model(params, n_segments=n, control=control, tether_mass=tether_mass)
    ref = CartesianReference(params, n, control, masses=model.masses, sigma=model.sigma, tether_drag=model.tether_drag)
    return model, ref


def _guess(model) -> np.ndarray:
    """Positional states near the trailing equilibrium (velocities and rates zero)."""
    n = model.n_segments
    x = np.zeros(model.nx)
    if n == 1:
        x[1], x[2] = 0.23, 1737.0
    else:
        # Tension at the bottom of segment j carries the masses below it against the tidal 3 n^2 z.
        depth = np.cumsum(model.sigma[::-1])[::-1]
        below = np.cumsum(model.masses)
        T = 3.0 * model.params.orbit.mean_motion**2 * below * depth
        x[1 : 3 * n : 3] = 0.2
        x[2 : 3 * n : 3] = T * model.sigma / model.params.tether.EA
    x[3 * n + 1] = -0.0036
    return x


@functools.cache
def _equilibrium(params: SystemParams, n: int, control: str) -> np.ndarray:
    """Newton on the model at u = 0: positional states free, velocities and rates zero, xdot = 0.

    At u = 0 the trim is symmetric (phi = Phi = Psi = 0). With the test's deflections it is not
    needed (an exact equilibrium is not the point), and it is ill-conditioned: nothing but the
    gravity gradient and Cl_beta * beta resists a steady roll moment.
    """
    model, _ = _pair(params, n, control)
    u = np.zeros(model.nu)
    k = 3 * n + 3
    z = ca.MX.sym("z", k)
    xdot = model.f_t(ca.vertcat(z, ca.DM.zeros(model.nx - k)), u, 0.0)[k:]
    newton = ca.Function("newton", [z], [xdot, ca.jacobian(xdot, z)])
    z_k = _guess(model)[:k]
    for _ in range(30):
        r, J = (np.array(a) for a in newton(z_k))
        step = np.linalg.solve(J, -r.ravel())
        z_k = z_k + step
        if np.abs(step).max() < 1e-10 * (1 + np.abs(z_k).max()):
            break
    return np.concatenate([z_k, np.zeros(model.nx - k)])


def _perturb(model, x_eq: np.ndarray) -> np.ndarray:
    """theta_1' = phi_1' = 1e-4 rad/s (v_11 = L cos(phi) theta', v_21 = -L phi'), q = r = 0.01 rad/s."""
    n = model.n_segments
    x = x_eq.copy()
    L = model.sigma[0] + x[2]
    x[3 * n + 3] = L * math.cos(x[0]) * 1e-4
    x[3 * n + 4] = -L * 1e-4
    x[6 * n + 4] = x[6 * n + 5] = 0.01
    return x


def _C_bl(euler: np.ndarray) -> np.ndarray:
    """R1(Phi) R2(Theta) R3(Psi): LV components to body components."""
    (cf, ct, cp), (sf, st, sp) = np.cos(euler), np.sin(euler)
    R1 = np.array([[1, 0, 0], [0, cf, sf], [0, -sf, cf]])
    R2 = np.array([[ct, 0, -st], [0, 1, 0], [st, 0, ct]])
    R3 = np.array([[cp, sp, 0], [-sp, cp, 0], [0, 0, 1]])
    return R1 @ R2 @ R3


def _fast_rhs(model, u: np.ndarray):
    """``f_t`` bound to numpy buffers (CasADi's buffer API: ~6 us a call instead of ~80 us)."""
    buf, trigger = model.f_t.buffer()
    x_b, u_b, t_b, out = np.zeros(model.nx), np.array(u, dtype=float), np.zeros(1), np.zeros(model.nx)
    for i, a in enumerate((x_b, u_b, t_b)):
        buf.set_arg(i, memoryview(a))
    buf.set_res(0, memoryview(out))

    def rhs(t, x):
        x_b[:] = x
        t_b[0] = t
        trigger()
        return out.copy()

    rhs.keep_alive = (buf, x_b, u_b, t_b, out)
    return rhs


# ---------------------------------------------------------------- instantaneous agreement
ENVIRONMENTS = {
    "still air": {},
    "rotating air": {"rotating_atmosphere": True},
    "rotating air, inclined orbit": {"rotating_atmosphere": True, "inclination": math.radians(23.5), "arg_latitude0": 0.7},
    "aerodynamics off": {"aerodynamics": False},
    # The second-order gravity-gradient force is ~1e-12 of the vehicle's acceleration with Table 1's
    # inertias, invisible at 1e-9; with 1e9 kg m^2 it is ~1e-5 of it, so the check sees it.
    "large inertia": {"vehicle": {"Ixx": 1.0e9, "Iyy": 2.0e9, "Izz": 2.5e9}},
}


def _params(env: str) -> SystemParams:
    opts = dict(ENVIRONMENTS[env])
    orbit = {k: opts.pop(k) for k in ("inclination", "arg_latitude0") if k in opts}
    p = paper_1994()
    vehicle = dataclasses.replace(p.vehicle, **opts.pop("vehicle", {}))
    return dataclasses.replace(p, orbit=dataclasses.replace(p.orbit, **orbit), vehicle=vehicle, **opts)


@pytest.mark.parametrize("env", list(ENVIRONMENTS))
@pytest.mark.parametrize("control", ["aero", "thrust"])
@pytest.mark.parametrize("n, tether_mass", [(1, "lumped"), (1, "none"), (3, "lumped")])  # "none": the paper's n = 1 tether
def test_rates_agree_with_cartesian_reference(n: int, tether_mass: str, control: str, env: str) -> None:
    params = _params(env)
    model, ref = _pair(params, n, control, tether_mass)
    u = _control(control)
    x_eq = _equilibrium(paper_1994(), n, control)
    rng = np.random.default_rng(n + 10 * len(env))
    for k in range(4):
        x = _perturb(model, x_eq)
        if k:  # random perturbations of every state on top of the prescribed one
            scale = np.concatenate(
                [np.tile([0.02, 0.02, 50.0], n), [0.05, 0.05, 0.05], np.tile([5.0, 5.0, 0.5], n), [0.02] * 3]
            )
            x = x + scale * rng.standard_normal(model.nx)
        t = 1000.0 * k
        xdot = np.array(model.f_t(x, u, t)).ravel()
        y = ref.from_lv_state(x, t)
        ydot_model = ref.from_lv_state(x + 1j * COMPLEX_STEP * xdot, t + 1j * COMPLEX_STEP).imag / COMPLEX_STEP
        ydot_ref = ref.rhs(t, y, u)
        # Each block against its own scale: accelerations are O(0.1-1) m/s^2 and free of the
        # 9 m/s^2 of gravity (positions are measured from P), so 1e-9 leaves ~1e4 x roundoff.
        blocks = {
            "velocity": slice(0, 3 * n),
            "acceleration": slice(3 * n, 6 * n),
            "quaternion rate": slice(6 * n, 6 * n + 4),
            "angular acceleration": slice(6 * n + 4, 6 * n + 7),
        }
        for name, s in blocks.items():
            err = np.abs(ydot_model[s] - ydot_ref[s]).max()
            assert err <= 1e-9 * np.abs(ydot_ref[s]).max(), f"{name} at sample {k}: error {err:.3e}"


# ---------------------------------------------------------------- trajectories over one orbit
def _trajectories(n: int, control: str, t_final: float, n_out: int = 801):
    params = paper_1994()
    model, ref = _pair(params, n, control)
    u = _control(control)
    x0 = _perturb(model, _equilibrium(params, n, control))
    t = np.linspace(0.0, t_final, n_out)
    atol = np.concatenate(
        [np.tile([1e-14, 1e-14, 1e-9], n), [1e-14] * 3, np.tile([1e-12, 1e-12, 1e-12], n), [1e-15] * 3]
    )
    lead = solve_ivp(_fast_rhs(model, u), (0.0, t_final), x0, method="DOP853", t_eval=t, rtol=1e-12, atol=atol)
    mine = ref.simulate(ref.from_lv_state(x0, 0.0), u, t)
    assert lead.success and mine.success, (lead.message, mine.message)
    pos_lead = np.stack([np.array(model.evaluate_outputs(lead.y[:, k], u, tk)["positions"]) for k, tk in enumerate(t)])
    C_lead = np.stack([_C_bl(lead.y[3 * n : 3 * n + 3, k]) for k in range(len(t))])
    lv = [ref.to_lv(mine.y[:, k], tk) for k, tk in enumerate(t)]
    pos_ref = np.stack([o["positions"] for o in lv])
    C_ref = np.stack([o["C_bl"] for o in lv])
    return pos_lead, pos_ref, C_lead, C_ref


def _relative_deviations(pos_lead, pos_ref, C_lead, C_ref) -> dict[str, float]:
    """max_t |model - reference| / max_t |reference - reference(0)| for each mass and the attitude."""
    out = {}
    for j in range(pos_ref.shape[2]):
        dev = np.linalg.norm(pos_lead[:, :, j] - pos_ref[:, :, j], axis=1).max()
        exc = np.linalg.norm(pos_ref[:, :, j] - pos_ref[0, :, j], axis=1).max()
        out[f"m_{j + 1} position"] = dev / exc
    dev = np.abs(C_lead - C_ref).max(axis=(1, 2)).max()
    exc = np.abs(C_ref - C_ref[0]).max(axis=(1, 2)).max()
    out["attitude C_bl"] = dev / exc
    return out


ORBIT = paper_1994().orbit.period


@pytest.mark.parametrize("n, control", [(1, "aero"), (1, "thrust"), (3, "aero"), (3, "thrust")])
def test_one_orbit_agrees_with_cartesian_reference(n: int, control: str) -> None:
    rel = _relative_deviations(*_trajectories(n, control, ORBIT))
    # 1e-6 of the excursion: both integrations run at rtol 1e-12, the model's on ~100 km LV numbers,
    # the reference's on inertial offsets from P of the same size; seen 5e-13 (n = 1) to 1e-11.
    assert max(rel.values()) <= 1e-6, rel


# ---------------------------------------------------------------- the reference checks itself
# Agreement proves little if the reference's own maps are wrong in the same way; these checks use
# only the physics spec (no model).
def test_reference_state_maps_invert_and_match_the_lv_definitions() -> None:
    params = dataclasses.replace(paper_1994(), orbit=dataclasses.replace(paper_1994().orbit, inclination=0.4, arg_latitude0=0.3))
    n = 3
    ref = CartesianReference(params, n, "aero", masses=[420.0, 30.0, 30.0], sigma=[3e4, 3e4, 4e4])
    x = np.random.default_rng(7).standard_normal(6 * n + 6) * 0.2
    x[2 : 3 * n : 3] = [500.0, 400.0, 300.0]
    t = 1234.5
    lv = ref.to_lv(ref.from_lv_state(x, t), t)
    phi, theta, eps = x[0 : 3 * n : 3], x[1 : 3 * n : 3], x[2 : 3 * n : 3]
    e3 = np.stack([-np.cos(phi) * np.sin(theta), -np.sin(phi), -np.cos(phi) * np.cos(theta)])
    expected = np.cumsum(((ref.sigma + eps) * e3)[:, ::-1], axis=1)[:, ::-1]
    np.testing.assert_allclose(lv["positions"], expected, rtol=0, atol=1e-8)  # m; roundoff of 1e5 m
    np.testing.assert_allclose(lv["C_bl"], _C_bl(x[3 * n : 3 * n + 3]), rtol=0, atol=1e-14)
    np.testing.assert_allclose(lv["pqr"], x[6 * n + 3 :], rtol=0, atol=1e-15)
    # The closed-form LV axes equal the quaternion used by `from_lv_state`, and satisfy their definitions.
    C = ref.lv_to_inertial(t)
    np.testing.assert_allclose(C, quat_to_dcm(ref._lv_quat(t)), atol=1e-15)
    P, Pdot, _ = ref.satellite_state(t)
    np.testing.assert_allclose(C[:, 2], P / np.linalg.norm(P), atol=1e-15)
    np.testing.assert_allclose(C[:, 0], Pdot / np.linalg.norm(Pdot), atol=1e-15)
    np.testing.assert_allclose(C[:, 1], np.cross(C[:, 2], C[:, 0]), atol=1e-15)


def test_reference_gravity_gradient_is_minus_grad_of_maccullagh_potential() -> None:
    # A massless, slack-tethered vehicle in vacuum: its acceleration minus point-mass gravity is
    # the gravity-gradient force over the mass; its angular acceleration (at rest) is M / I.
    params = dataclasses.replace(paper_1994(), aerodynamics=False)
    mass = 1e-20
    ref = CartesianReference(params, 1, "thrust", masses=[mass], sigma=[1e9])
    I, mu = ref.inertia, params.orbit.mu
    rng = np.random.default_rng(3)
    q = rng.standard_normal(4)
    q /= np.linalg.norm(q)
    R = np.array([6.4e6, 1.2e6, -0.9e6])
    P, Pdot, Pddot = ref.satellite_state(0.0)
    y = np.concatenate([R - P, -Pdot, q, np.zeros(3)])
    ydot = ref.rhs(0.0, y, np.zeros(6))
    C = quat_to_dcm(q)

    def V2(r, C_ib):
        rb = C_ib.T @ r
        s = np.sqrt(rb @ rb)
        return -mu / (2 * s**3) * (I.sum() - 3 * rb @ (I * rb) / s**2)

    h = COMPLEX_STEP
    grad = np.array([V2(R + 1j * h * e, C).imag / h for e in np.eye(3)])
    skew = lambda a: np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])  # noqa: E731
    dV_dangle = np.array([V2(R, C @ (np.eye(3) + 1j * h * skew(e))).imag / h for e in np.eye(3)])
    point_mass = -mu * R / np.linalg.norm(R) ** 3 - Pddot
    force = (ydot[3:6] - point_mass) * mass
    # F / m ~ 1e9 m/s^2 dwarfs the 9 m/s^2 of point-mass gravity subtracted: only roundoff remains.
    np.testing.assert_allclose(force, -grad, rtol=1e-12)
    np.testing.assert_allclose(ydot[10:13] * I, -dV_dangle, rtol=1e-12)


def test_reference_conserves_jacobi_integral_without_air() -> None:
    # No air: the forces are conservative and time-invariant in the frame turning with P about the
    # orbit normal at n, and P is fixed in it, so E - n . H (inertial energy minus n times angular
    # momentum about the orbit normal) is constant. Written relative to P to keep it well conditioned.
    params = dataclasses.replace(paper_1994(), aerodynamics=False)
    n = 3
    masses, sigma = np.array([420.0, 30.0, 30.0]), np.full(3, 1e5 / 3)
    ref = CartesianReference(params, n, "aero", masses=masses, sigma=sigma)
    mu, R0, nm, I, EA = params.orbit.mu, params.orbit.radius, ref.mean_motion, ref.inertia, params.tether.EA
    def jacobi(y, t):
        lv = ref.to_lv(y, t)
        rho, v = lv["positions"].T, lv["velocities"].T
        dR2 = 2 * R0 * rho[:, 2] + np.sum(rho**2, axis=1)  # |R|^2 - R0^2
        Rn = np.sqrt(R0**2 + dR2)
        # -mu/|R| - n^2 |R x y_lv|^2 / 2, minus its value at P (stationary there)
        U = mu * dR2 / ((Rn + R0) * Rn * R0) - 0.5 * nm**2 * (dR2 - rho[:, 1] ** 2)
        stretch = np.maximum(np.linalg.norm(np.vstack([rho[1:], np.zeros(3)]) - rho, axis=1) - sigma, 0.0)
        w = y[6 * n + 4 :]
        rb = quat_to_dcm(y[6 * n : 6 * n + 4]).T @ (y[:3] + ref.satellite_state(t)[0])
        s = np.linalg.norm(rb)
        return (
            np.sum(masses * (0.5 * np.sum(v**2, axis=1) + U))
            + np.sum(0.5 * EA * stretch**2 / sigma)
            + 0.5 * w @ (I * w)
            - nm * w @ (I * lv["C_bl"][:, 1])
            - mu / (2 * s**3) * (I.sum() - 3 * rb @ (I * rb) / s**2)
        )

    x0 = np.zeros(6 * n + 6)
    x0[1 : 3 * n : 3], x0[2 : 3 * n : 3] = 0.1, 500.0
    x0[3 * n], x0[3 * n + 3], x0[6 * n + 4 :] = 0.1, 3.0, [0.01, 0.02]
    sol = ref.simulate(ref.from_lv_state(x0, 0.0), np.zeros(3), np.linspace(0.0, 1500.0, 4))
    J = np.array([jacobi(sol.y[:, k], tk) for k, tk in enumerate(sol.t)])
    # ~1e-14 seen; the energy terms are ~1e7 J and cancel first-order terms of ~1e9 J.
    assert np.ptp(J) <= 1e-11 * np.abs(J).max(), J
