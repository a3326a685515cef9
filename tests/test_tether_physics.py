"""The tether's mass and drag (issue 16): one default physics at every n, each switch doing exactly what it says.

``build_model``'s default tether is massive (``linear_density``) and drag-carrying (``diameter`` x
``drag_coefficient``) at every n, lumped at the nodes (the vehicle m_1 and P half a segment each);
``tether_mass="none"`` is the paper's massless, drag-free n = 1 tether; ``tether_drag`` switches the drag
alone. The drag is checked against its closed form 0.5 rho d C_D l |v_n| v_n, written here in numpy from the
frame definitions of :mod:`tether_ocp.frames`, not from the model's pieces.
"""

from __future__ import annotations

import numpy as np
import pytest

from tether_ocp import build_model, find_equilibrium, paper_1994

P = paper_1994()


def _random_state(m, seed: int) -> np.ndarray:
    """A state near the trailing equilibrium with every velocity and rate nonzero (cross-flow at every node)."""
    rng = np.random.default_rng(seed)
    x = np.zeros(m.nx)
    n = m.n_segments
    x[1:3 * n:3] = 0.3 + 0.05 * rng.standard_normal(n)  # theta_j, rad
    x[0:3 * n:3] = 0.05 * rng.standard_normal(n)  # phi_j, rad
    x[2:3 * n:3] = 1500.0 / n + 20.0 * rng.standard_normal(n)  # eps_j, m
    x[3 * n:3 * n + 3] = 0.05 * rng.standard_normal(3)  # Phi, Theta, Psi, rad
    x[3 * n + 3:6 * n + 3] = 5.0 * rng.standard_normal(3 * n)  # v, m/s
    x[6 * n + 3:] = 0.01 * rng.standard_normal(3)  # p, q, r, rad/s
    return x


def _frames(phi: float, theta: float) -> np.ndarray:
    """Rows e1, e2, e3 of a segment's frame in local-vertical components (tether_ocp.frames' convention)."""
    cp, sp, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    return np.array([[-ct, 0.0, st], [-sp * st, cp, -sp * ct], [-cp * st, -sp, -cp * ct]])


def _drag_accelerations(m, x: np.ndarray) -> np.ndarray:
    """(n, 3) closed-form tether-drag accelerations 0.5 rho d C_D l |v_n| v_n / m_j of the nodes, LV frame (m/s^2)."""
    n, orb, teth = m.n_segments, m.params.orbit, m.params.tether
    E = [_frames(x[3 * j], x[3 * j + 1]) for j in range(n)]
    seg_r = [(m.sigma[j] + x[3 * j + 2]) * E[j][2] for j in range(n)]
    seg_v = [x[3 * n + 3 + 3 * j:3 * n + 6 + 3 * j] @ E[j] for j in range(n)]
    sigma = m.sigma
    length = np.r_[0.5 * sigma[0], 0.5 * (sigma[:-1] + sigma[1:])]  # the tether each node carries: half of each adjacent segment
    out = np.zeros((n, 3))
    for j in range(n):
        r_abs = np.array([0.0, 0.0, orb.radius]) + sum(seg_r[j:])
        v_air = sum(seg_v[j:]) + np.cross([0.0, orb.mean_motion, 0.0], r_abs)  # still air, inertially at rest
        tangent = E[0][2] if j == 0 else E[j - 1][2] + E[j][2]
        tangent = tangent / np.linalg.norm(tangent)
        v_n = v_air - (v_air @ tangent) * tangent
        rho = m.params.atmosphere.density(np.linalg.norm(r_abs) - orb.earth_radius)
        out[j] = 0.5 * rho * teth.diameter * teth.drag_coefficient * length[j] * np.linalg.norm(v_n) * v_n / m.masses[j]
    return out


@pytest.mark.parametrize("n", [1, 2, 5])
def test_the_default_tether_has_its_mass_at_every_n(n):
    m = build_model(P, n)
    assert (m.tether_mass, m.tether_drag) == ("lumped", True)
    lam, L, sigma = P.tether.linear_density, P.tether.length, P.tether.length / n
    # m_1 = vehicle + half of segment 1, m_2..m_n one segment each, P the other half of segment n:
    # the model's masses plus P's half are the vehicle plus the whole tether (100 kg), to roundoff
    assert m.masses[0] == pytest.approx(P.vehicle.mass + 0.5 * lam * sigma, rel=1e-15)
    assert np.allclose(m.masses[1:], lam * sigma, rtol=1e-15, atol=0.0)
    total = np.sum(m.masses) + 0.5 * lam * sigma
    assert total == pytest.approx(P.vehicle.mass + lam * L, rel=1e-12)
    if n > 1:  # the old "auto" at n > 1 is the default, bit for bit
        x = _random_state(m, n)
        assert np.array_equal(m.rhs(x), build_model(P, n, tether_mass="auto").rhs(x))


def test_none_at_n1_is_the_papers_tether_bit_for_bit():
    none, auto = build_model(P, 1, tether_mass="none"), build_model(P, 1, tether_mass="auto")
    explicit = build_model(P, 1, tether_mass="none", tether_drag=False)
    assert (none.tether_mass, none.tether_drag) == ("none", False) and none.masses.tolist() == [P.vehicle.mass]
    x, u = _random_state(none, 7), np.array([0.01, -0.02, 0.005])
    ref = np.array(auto.f(x, u)).ravel()
    assert np.array_equal(np.array(none.f(x, u)).ravel(), ref) and np.array_equal(np.array(explicit.f(x, u)).ravel(), ref)
    # and the default differs from it (the mass and drag change the right-hand side)
    assert not np.allclose(build_model(P, 1).rhs(x, u), ref, rtol=1e-6, atol=0.0)


@pytest.mark.parametrize("n, mass", [(1, "lumped"), (2, "lumped"), (1, "none")])
def test_tether_drag_switch_removes_exactly_the_cross_flow_drag(n, mass):
    on = build_model(P, n, tether_mass=mass, tether_drag=True)
    off = build_model(P, n, tether_mass=mass, tether_drag=False)
    assert on.tether_drag and not off.tether_drag and np.array_equal(on.masses, off.masses)
    x = _random_state(on, 10 * n)
    d = on.rhs(x) - off.rhs(x)
    # angles, stretches, attitude and body rates do not feel the drag: bit for bit the same
    v = slice(3 * n + 3, 6 * n + 3)
    assert np.all(np.delete(d, np.arange(v.start, v.stop)) == 0.0)
    # segment frame components of the relative accelerations back to node accelerations (LV):
    # a_j = sum_{k >= j} a_rel_k, a_rel_k = E_k^T vdot_k
    E = [_frames(x[3 * j], x[3 * j + 1]) for j in range(n)]
    a_rel = np.array([d[v][3 * j:3 * j + 3] @ E[j] for j in range(n)])
    a_nodes = np.cumsum(a_rel[::-1], axis=0)[::-1]
    expected = -_drag_accelerations(on, x)
    assert np.max(np.abs(expected)) > 1e-6  # a real cross-flow drag (m/s^2), not a vacuous comparison
    assert np.allclose(a_nodes, expected, rtol=1e-9, atol=1e-12 * np.max(np.abs(expected)))


def test_default_n1_equilibrium_balances_the_tether_drag_and_mass_on_the_vehicle():
    paper = find_equilibrium(build_model(P, 1, tether_mass="none"))
    m = build_model(P, 1)
    eq = find_equilibrium(m)
    assert eq.success and paper.success, (eq.message, paper.message)
    th_paper, th = np.degrees(paper.x[1]), np.degrees(eq.x[1])
    print(f"theta_1 at equilibrium, n = 1: massless, drag-free {th_paper:.3f} deg; default (lumped mass + drag) {th:.3f} deg")
    assert th_paper == pytest.approx(13.25, abs=0.05)  # the faithful Table 1 value (paper: 13.97 deg)
    assert th > th_paper + 10.0  # the drag of half the tether at the vehicle's density trails it much further
    # the forces on m_1 at rest in the LV frame, each written independently: tension along -e3, the vehicle's
    # aerodynamic force (model output), the tether's drag (closed form), exact gravity and the centrifugal force
    out, orb = m.evaluate_outputs(eq.x, eq.u), P.orbit
    e3 = _frames(eq.x[0], eq.x[1])[2]
    r_abs = np.array([0.0, 0.0, orb.radius]) + out["positions"][:, 0]
    W = np.array([0.0, orb.mean_motion, 0.0])
    mass = m.masses[0]
    drag = _drag_accelerations(m, eq.x)[0] * mass
    forces = -out["tensions"][0] * e3 + out["aero_force"] - drag - mass * orb.mu * r_abs / np.linalg.norm(r_abs) ** 3 \
        - mass * np.cross(W, np.cross(W, r_abs))
    # residual against the tension (135 N; 17 N with the massless tether); the gravity-gradient force on the body is ~1e-11 N
    assert np.linalg.norm(forces) <= 1e-8 * out["tensions"][0], forces
    assert np.linalg.norm(drag) > np.linalg.norm(out["aero_force"])  # 88 N of tether drag against the vehicle's 3.3 N


def test_repr_and_attributes_say_the_tether_physics():
    m = build_model(P, 1, tether_mass="lumped", tether_drag=False)
    assert "tether_mass='lumped'" in repr(m) and "tether_drag=False" in repr(m)
    assert build_model(P, 1, tether_mass="none", tether_drag=True).tether_drag
