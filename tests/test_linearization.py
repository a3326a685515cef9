"""Exact linearization (vs finite differences), paper units, modes, controllability, linear vs nonlinear."""

import numpy as np
import pytest

from tether_ocp import (build_model, controllability, find_equilibrium, linearize, modal_analysis, paper_1994,
                        paper_1994_calibrated, simulate, simulate_linear)
from tether_ocp.linearization import LinearSystem
from tether_ocp.paper_data import TABLE2_EIGENVALUES

from conftest import model_and_equilibrium, paper_perturbation


@pytest.mark.parametrize("n, control", [(1, "aero"), (1, "thrust"), (3, "aero"), (3, "thrust")])
def test_exact_jacobians_match_central_differences(n, control):
    m, eq = model_and_equilibrium(n, control)
    lin = linearize(m, eq)
    x0, u0 = eq.x, eq.u
    # five-point central differences with h = 1e-3 of a typical size per unit (rad 1, m 1e3, m/s 1,
    # rad/s 1e-2): truncation ~h^4 is negligible. Round-off: at the equilibrium each acceleration is a sum
    # of gravitational and centrifugal terms of ~10 m/s^2 that cancel, so a column's noise is about
    # 1e-15 * 10 / h. Entries "above noise" (>= 1e6 x that) must agree to 1e-6 relative; the rest to 1e3 x noise.
    typ = np.array([{"rad": 1.0, "m": 1e3, "m/s": 1.0, "rad/s": 1e-2}[u] for u in m.state_units])

    def fd(fun, z0, steps):
        cols = []
        for i, h in enumerate(steps):
            e = np.zeros(z0.size)
            e[i] = h
            cols.append((-fun(z0 + 2 * e) + 8 * fun(z0 + e) - 8 * fun(z0 - e) + fun(z0 - 2 * e)) / (12 * h))
        return np.array(cols).T

    hx = 1e-3 * typ
    hu = np.full(m.nu, 1e-3 * (1e-2 if control == "aero" else 1.0))
    A_fd = fd(lambda z: m.rhs(z, u0), x0, hx)
    B_fd = fd(lambda z: m.rhs(x0, z), u0, hu)
    for exact, approx, h in ((lin.A, A_fd, hx), (lin.B, B_fd, hu)):
        noise = np.broadcast_to(1e-14 / h, exact.shape)
        above = np.abs(exact) >= 1e6 * noise
        assert above.sum() >= 0.5 * np.count_nonzero(exact)  # the check covers most of the structure
        rel = np.abs(exact - approx)[above] / np.abs(exact)[above]
        assert np.max(rel) <= 1e-6, np.max(rel)
        assert np.all(np.abs(exact - approx)[~above] <= 1e3 * noise[~above])


def test_paper_units_conversion():
    m, eq = model_and_equilibrium(1, "aero")
    A, B = linearize(m, eq).to_paper_units()
    L_km = (m.sigma[0] + eq.x[m.idx_eps(1)]) / 1e3
    # Table 2 row 1: phi_dot = -v2 / L with L in km and v2 in km/s
    assert A[0, m.idx_v(1, 2)] == pytest.approx(-1.0 / L_km, rel=1e-12)
    assert A[m.idx_eps(1), m.idx_v(1, 3)] == pytest.approx(1.0)
    # the axial stiffness EA/(sigma m) is unit-free in s^-2 whatever the length unit
    assert A[m.idx_v(1, 3), m.idx_eps(1)] == pytest.approx(linearize(m, eq).A[m.idx_v(1, 3), m.idx_eps(1)])
    assert linearize(m, eq).A[0, m.idx_v(1, 2)] == pytest.approx(-1.0 / (L_km * 1e3), rel=1e-12)


def _by_label(modes, label):
    return [md for md in modes if md.label == label]


def test_table2_eigenvalues_faithful_within_stated_tolerances():
    # No & Cochran (1994) Table 2. Tolerances: the atmosphere is unspecified, so the drag-driven parts
    # (real parts, lateral pair) are compared loosely; the frequencies set by gravity gradient and EA tightly.
    m, eq = model_and_equilibrium(1, "aero")
    modes = modal_analysis(linearize(m, eq))
    oop = _by_label(modes, "out-of-plane libration")[0].eigenvalue
    inp = _by_label(modes, "in-plane libration")[0].eigenvalue
    lon = _by_label(modes, "tether longitudinal")[0].eigenvalue
    assert oop.imag == pytest.approx(TABLE2_EIGENVALUES[1].imag, rel=1e-4)
    assert oop.real == pytest.approx(TABLE2_EIGENVALUES[1].real, rel=0.1)
    assert lon.imag == pytest.approx(TABLE2_EIGENVALUES[3].imag, rel=1e-3)
    assert lon.real == pytest.approx(TABLE2_EIGENVALUES[3].real, rel=0.01)
    assert inp.imag == pytest.approx(TABLE2_EIGENVALUES[5].imag, rel=0.02)
    assert inp.real == pytest.approx(TABLE2_EIGENVALUES[5].real, rel=0.05)  # unstable: drag's density gradient
    # the pitch mode is the documented contradiction between Table 1 and Table 2 (factor sqrt(12) in frequency)
    pitch = _by_label(modes, "pitch")[0].eigenvalue
    assert pitch.imag / TABLE2_EIGENVALUES[2].imag == pytest.approx(3.47, rel=0.01)


def test_table2_eigenvalues_calibrated():
    m = build_model(paper_1994_calibrated(), 1, tether_mass="none")  # Table 2's massless, drag-free tether
    modes = modal_analysis(linearize(m, find_equilibrium(m)))
    ours = np.array([md.eigenvalue for md in modes])
    # every printed tether and pitch eigenvalue has one of ours within 0.5 % (|lambda| relative); the lateral
    # pair within 2 % and the printed real root (1.6366e-5, lateral) within 10 %: the fit leaves 1.2 % and 6.7 %
    # there (one density cannot match the trailing distance and the lateral damping exactly; see table2.md)
    for lp in TABLE2_EIGENVALUES:
        tol = 0.10 if lp.imag == 0 else 0.02 if abs(lp) > 0.12 else 0.005
        assert np.min(np.abs(ours - lp) / abs(lp)) < tol, lp


def test_mode_labels_n1_cover_every_mode_once():
    m, eq = model_and_equilibrium(1, "aero")
    modes = modal_analysis(linearize(m, eq))
    labels = [md.label for md in modes]
    assert sum(1 if md.eigenvalue.imag == 0 else 2 for md in modes) == 12
    for want in ("in-plane libration", "out-of-plane libration", "tether longitudinal", "pitch", "lateral (roll-yaw)"):
        assert want in labels
    # longitudinal/lateral decoupling (paper: "uncoupled in the linear sense"): each mode lives in one group
    for md in modes:
        assert max(md.participation.values()) > 0.95


def test_mode_labels_from_eigenvectors_not_order():
    # a synthetic system whose eigenvalue order differs from the physical order: labels follow the vectors
    names = ("phi_1", "theta_1", "eps_1", "Phi", "Theta", "Psi", "v1_1", "v2_1", "v3_1", "p", "q", "r")
    A = np.zeros((12, 12))
    freq = {"theta_1": 5.0, "phi_1": 0.1, "eps_1": 1.0, "Theta": 0.01}  # in-plane is the FASTEST here
    vel = {"theta_1": "v1_1", "phi_1": "v2_1", "eps_1": "v3_1", "Theta": "q"}
    for s, w in freq.items():
        i, j = names.index(s), names.index(vel[s])
        A[i, j], A[j, i] = 1.0, -w**2
    for s, rate in (("Phi", "p"), ("Psi", "r")):
        i, j = names.index(s), names.index(rate)
        A[i, j], A[j, j] = 1.0, -3.0
    lin = LinearSystem(A=A, B=np.zeros((12, 1)), x_eq=np.zeros(12), u_eq=np.zeros(1), state_names=names, input_names=("u",))
    by_freq = {round(md.frequency, 6): md.label for md in modal_analysis(lin) if md.frequency > 0}
    assert by_freq[5.0] == "in-plane libration" and by_freq[0.1] == "out-of-plane libration"
    assert by_freq[1.0] == "tether longitudinal" and by_freq[0.01] == "pitch"


def test_transverse_modes_labelled_for_n_greater_than_1():
    m, eq = model_and_equilibrium(5, "aero")
    labels = [md.label for md in modal_analysis(linearize(m, eq))]
    assert "in-plane libration" in labels and "out-of-plane libration" in labels
    for k in (1, 2, 3):
        assert f"in-plane transverse {k}" in labels and f"out-of-plane transverse {k}" in labels
    assert "tether longitudinal" in labels and "tether longitudinal 2" in labels


@pytest.mark.parametrize("control", ["aero", "thrust"])
def test_controllability_per_control_set(control):
    m, eq = model_and_equilibrium(1, control)
    c = controllability(linearize(m, eq))
    assert c.controllable and c.rank == 12 and not c.weak
    worst = min(c.measures, key=lambda t: t[2])
    # the least controllable mode is a slow tether mode (the vehicle's forces are small against its inertia)
    assert worst[0] in ("in-plane libration", "out-of-plane libration", "tether longitudinal", "lateral (roll-yaw)")


def test_controllability_names_an_uncontrollable_mode():
    m, eq = model_and_equilibrium(1, "aero")
    lin = linearize(m, eq)
    B = lin.B.copy()
    B[:, 2] = 0.0  # no ailerons ...
    B[m.idx_v(1, 2), :] = 0.0  # ... and no side force: out-of-plane / lateral lose authority partially
    B[m.idx_rates.start + 2, :] = 0.0
    B[m.idx_rates.start, :] = 0.0
    c = controllability(LinearSystem(lin.A, B, lin.x_eq, lin.u_eq, lin.state_names, lin.input_names, lin.state_units, lin.input_units))
    assert not c.controllable and c.weak
    assert any(lbl in ("out-of-plane libration", "lateral (roll-yaw)") for lbl in c.weak)


def test_linear_response_matches_nonlinear_and_the_gap_is_second_order():
    # paper Figs. 3-5: linear and nonlinear runs from the paper's perturbation agree; the difference is
    # O(amplitude^2), so at 1/10 of the perturbation the relative gap must shrink about 10x
    m, eq = model_and_equilibrium(1, "aero")
    lin = linearize(m, eq)
    t = np.arange(0.0, m.params.orbit.period + 1e-9, 5.0)
    gaps = []
    for scale in (1.0, 0.1):
        x0 = eq.x + scale * (paper_perturbation(m, eq.x) - eq.x)
        nl = simulate(m, x0, t[-1], t_eval=t).x
        li = simulate_linear(lin, x0 - eq.x, t).x
        exc = np.max(np.abs(nl - eq.x), axis=0)
        gaps.append(np.max(np.abs(nl - li), axis=0) / exc)
    assert np.max(gaps[0]) < 0.3  # one orbit at the paper's amplitude (pitch is the most nonlinear: 24 %)
    assert np.max(gaps[1]) < 0.2 * np.max(gaps[0]), (np.max(gaps[0]), np.max(gaps[1]))


def test_simulate_linear_returns_a_trajectory_with_the_held_input():
    from tether_ocp import Trajectory

    m, eq = model_and_equilibrium(1, "aero")
    lin = linearize(m, eq)
    t = np.arange(0.0, 100.0 + 1e-9, 10.0)
    du = np.array([1e-3, 0.0, -2e-3])
    tr = simulate_linear(lin, np.zeros(m.nx), t, du)
    assert isinstance(tr, Trajectory) and tr.x.shape == (t.size, m.nx) and tr.u.shape == (t.size, m.nu)
    assert np.array_equal(tr.x[0], eq.x) and np.allclose(tr.u, eq.u + du, rtol=0, atol=0)
    assert tr.state_names == m.state_names and tr.state_units == m.state_units and tr.input_units == m.input_units
    # a constant input moves the state at rate B du at first
    from tether_ocp.discretize import discretize_zoh

    Ad, Bd = discretize_zoh(lin.A, lin.B, 10.0)
    assert np.allclose(tr.x[2] - eq.x, Ad @ (Bd @ du) + Bd @ du, rtol=1e-12, atol=1e-15)


def test_paper_units_and_repr():
    from tether_ocp import paper_data

    m, eq = model_and_equilibrium(1, "aero")
    lin = linearize(m, eq)
    A1, B1 = paper_data.to_paper_units(lin)
    A2, B2 = lin.to_paper_units()
    assert np.array_equal(A1, A2) and np.array_equal(B1, B2)
    T = paper_data.paper_units_scale(m.state_units)
    assert T[m.idx_eps(1)] == 1e-3 and T[m.idx_v(1, 3)] == 1e-3 and T[m.idx_theta(1)] == 1.0
    assert np.array_equal(lin.normalization, T)
    text = repr(lin)
    assert "nx=12" in text and "nu=3" in text and len(text) < 200


def _failed_equilibrium():
    m, _ = model_and_equilibrium(1, "aero")
    bad = find_equilibrium(m, max_iter=1, x0=np.r_[0.0, 0.5, 10.0, np.zeros(9)])
    assert not bad.success
    return m, bad


def test_linearize_refuses_a_failed_equilibrium():
    from tether_ocp import ParameterError

    m, bad = _failed_equilibrium()
    with pytest.raises(ParameterError, match=r"`equilibrium` did not succeed \(status 'max_iterations': no convergence.*allow_unconverged=True"):
        linearize(m, bad)
    lin = linearize(m, bad, allow_unconverged=True)
    assert np.array_equal(lin.x_eq, bad.x)
    lin_state = linearize(m, bad.x, bad.u)  # a plain operating point stays allowed
    assert np.array_equal(lin_state.A, lin.A)


@pytest.mark.parametrize("call, match", [
    (lambda m, eq: linearize(m, np.full(m.nx, np.nan)), r"`x` must be finite; state `phi_1`"),
    (lambda m, eq: linearize(m, eq.x, [np.inf, 0.0, 0.0]), r"`u` must be finite; input `delta_e`"),
    (lambda m, eq: linearize(m, "eq"), r"`x` must be a real array"),
    (lambda m, eq: linearize(m, eq, t=np.nan), "`t` must be a finite number"),
    (lambda m, eq: linearize(m, eq, allow_unconverged=1), "`allow_unconverged` must be a bool"),
    (lambda m, eq: linearize(m, eq, np.zeros(3)), "`u_eq` is given with an Equilibrium"),
    (lambda m, eq: modal_analysis((m, eq)), "`lin` must be a LinearSystem"),
    (lambda m, eq: controllability(linearize(m, eq), weak_tol=-1.0), "`weak_tol` must be a positive"),
    (lambda m, eq: LinearSystem(np.full((12, 12), np.nan), np.zeros((12, 3)), eq.x, eq.u, m.state_names, m.input_names),
     r"`A` must be finite"),
    (lambda m, eq: LinearSystem(np.zeros((12, 12)), np.zeros((11, 3)), eq.x, eq.u, m.state_names, m.input_names),
     r"`B` must have shape \(12, 3\)"),
])
def test_bad_operating_points_and_systems_are_named(call, match):
    from tether_ocp import ParameterError

    m, eq = model_and_equilibrium(1, "aero")
    with pytest.raises(ParameterError, match=match):
        call(m, eq)
