"""The model agrees with an independent Cartesian formulation of the same physics.

`reference_cartesian.CartesianReference` writes Newton's law for each lumped mass and Euler's
equations for the vehicle in inertial axes, with an inertial quaternion; it shares with
:func:`tether_ocp.model.build_model` only the parameters (and the lumped masses and segment
lengths). Two checks:

* instantaneous: at perturbed near-equilibrium states, the inertial accelerations, quaternion rate
  and angular acceleration implied by the model's ``f_t(x, u, t)`` (the state map
  ``from_lv_state`` differentiated along ``(xdot, 1)`` by complex step, so exactly) equal the
  reference's right-hand side;
* trajectories over one orbit of P with aerodynamics on: both integrated by DOP853 at rtol 1e-12,
  the LV positions of every mass and the attitude matrix C_bl agree to 1e-6 of their excursion.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from reference_cartesian import CartesianReference
from tether_ocp.model import build_model
from tether_ocp.params import SystemParams, paper_1994

# Small constant controls (rad; N and N m): enough to break the symmetry of every axis.
U_AERO = np.array([0.01, 0.005, -0.004])
U_THRUST = np.array([0.5, 0.2, -0.3, 0.01, -0.02, 0.015])
COMPLEX_STEP = 1e-30


def _control(control: str) -> np.ndarray:
    return U_AERO if control == "aero" else U_THRUST


@functools.cache
def _pair(params: SystemParams, n: int, control: str):
    model = build_model(params, n_segments=n, control=control)
    ref = CartesianReference(params, n, control, masses=model.masses, sigma=model.sigma)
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
}


def _params(env: str) -> SystemParams:
    opts = dict(ENVIRONMENTS[env])
    orbit = {k: opts.pop(k) for k in ("inclination", "arg_latitude0") if k in opts}
    p = paper_1994()
    return dataclasses.replace(p, orbit=dataclasses.replace(p.orbit, **orbit), **opts)


@pytest.mark.parametrize("env", list(ENVIRONMENTS))
@pytest.mark.parametrize("control", ["aero", "thrust"])
@pytest.mark.parametrize("n", [1, 3])
def test_rates_agree_with_cartesian_reference(n: int, control: str, env: str) -> None:
    params = _params(env)
    model, ref = _pair(params, n, control)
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


@pytest.mark.parametrize(
    "n, control",
    [
        (1, "aero"),
        (1, "thrust"),
        pytest.param(3, "aero", marks=pytest.mark.slow),
        pytest.param(3, "thrust", marks=pytest.mark.slow),
    ],
)
def test_one_orbit_agrees_with_cartesian_reference(n: int, control: str) -> None:
    rel = _relative_deviations(*_trajectories(n, control, ORBIT))
    # 1e-6 of the excursion: both integrations run at rtol 1e-12, the model's on ~100 km LV numbers,
    # the reference's on inertial offsets from P of the same size.
    assert max(rel.values()) <= 1e-6, rel
