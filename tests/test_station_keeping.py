"""Station keeping: the LQR closed loop on the linear and nonlinear models, perturbations, metrics."""

import math

import numpy as np
import pytest

from tether_ocp import ParameterError, StateFeedback, build_model, linearize, paper_1994, simulate
from tether_ocp.lqr import bryson, lqr
from tether_ocp.metrics import control_effort, libration_decay, settling_time, time_constants
from tether_ocp.perturbations import PAPER_STATION_KEEPING, Perturbations
from tether_ocp.simulation import Trajectory
from tether_ocp.weights import max_control_vector, max_state_vector, tether_weighted

from conftest import model_and_equilibrium, paper_perturbation


def _design(m, eq, tether_weight=4.0):
    Q, R = bryson(max_state_vector(m, eq.x, tether_weighted(tether_weight)), max_control_vector(m))
    lin = linearize(m, eq)
    return lin, lqr(lin.A, lin.B, Q, R)


@pytest.mark.parametrize("control", ["aero", "thrust"])
def test_linear_closed_loop_is_stable(control):
    m, eq = model_and_equilibrium(1, control)
    lin, res = _design(m, eq)
    E = np.linalg.eigvals(lin.A - lin.B @ res.K)  # independently of the returned E
    assert np.max(E.real) < 0
    assert np.allclose(np.sort_complex(E), np.sort_complex(res.E), rtol=1e-8, atol=1e-12)
    assert np.max(np.linalg.eigvals(lin.A).real) > 0  # and the open loop is not (paper: Table 2)


@pytest.mark.parametrize("control, factor", [("thrust", 1e-3), ("aero", 0.35)])
def test_nonlinear_design_conditions_return_to_equilibrium(control, factor):
    # no perturbations: from the paper's initial-rate perturbation the state returns to the equilibrium.
    # factor: the bound on the tether-angle deviation in the last quarter of two orbits relative to the first
    # orbit's peak; aerodynamic control is slow (slowest closed-loop time constant 4400 s here), reaction fast (530 s).
    m, eq = model_and_equilibrium(1, control)
    lin, res = _design(m, eq)
    x0 = paper_perturbation(m, eq.x)
    T = 2 * m.params.orbit.period
    tr = simulate(m, x0, T, StateFeedback(res.K, eq.x, eq.u), dt_output=20.0)
    assert tr.success
    dev = np.abs(tr.x - eq.x)
    first = tr.t <= m.params.orbit.period
    last = tr.t >= 0.75 * T
    for name in ("theta_1", "phi_1"):
        i = m.state_names.index(name)
        assert dev[last, i].max() <= factor * dev[first, i].max(), name
    assert dev[-1].max() < dev[0].max() * 5  # nothing runs away


def test_perturbations_apply():
    p = PAPER_STATION_KEEPING.apply(paper_1994())
    assert p.rotating_atmosphere and p.orbit.inclination == pytest.approx(math.radians(23.5))
    assert build_model(p, 1).time_varying
    d = Perturbations(density_scale=1.2).apply(paper_1994())
    assert d.atmosphere.density(100e3) == pytest.approx(1.2 * paper_1994().atmosphere.density(100e3))
    with pytest.raises(ParameterError, match="density_scale"):
        Perturbations(density_scale=-1.0)
    with pytest.raises(ParameterError, match="inclination"):
        Perturbations(inclination=7.0)


def test_perturbed_truth_model_differs_from_design():
    m, eq = model_and_equilibrium(1, "aero")
    truth = build_model(PAPER_STATION_KEEPING.apply(paper_1994()), 1, tether_mass="none")  # the study's truth model
    # the Earth's rotation changes the wind by omega_E x r: ~0.43 km/s at cos(23.5 deg) along track, plus a cross wind
    assert abs(m.evaluate_outputs(eq.x)["airspeed"] - truth.evaluate_outputs(eq.x, t=0.0)["airspeed"]) > 300.0
    assert abs(truth.evaluate_outputs(eq.x, t=0.0)["beta"]) > 1e-3


def _traj(t, x, u, names=("theta_1", "phi_1"), inputs=("u",)):
    return Trajectory(t=t, x=x, u=u, state_names=names, input_names=inputs)


def test_metrics_closed_forms():
    t = np.linspace(0.0, 100.0, 1001)
    u = np.full((t.size, 1), 2.0)
    x = np.zeros((t.size, 2))
    assert control_effort(_traj(t, x, u)) == pytest.approx(4.0 * 100.0)  # integral of u^2 dt
    y = np.exp(-t / 10.0)
    assert settling_time(t, y, 0.1) == pytest.approx(10.0 * np.log(10.0), abs=0.1)
    assert settling_time(t, np.ones_like(t), 0.5) == math.inf
    # a decaying sinusoid: first-period p2p vs last-quarter p2p
    x = np.stack([np.radians(np.exp(-t / 50.0) * np.sin(t)), np.zeros_like(t)], axis=1)
    d = libration_decay(_traj(t, x, u), period=25.0)
    # extremes near t = pi/2 and 3 pi/2: p2p = exp(-pi/100) + exp(-3 pi/100)
    assert d["theta_1_p2p_first_orbit_deg"] == pytest.approx(np.exp(-np.pi / 100) + np.exp(-3 * np.pi / 100), rel=0.01)
    assert d["theta_1_ratio"] < np.exp(-75.0 / 50.0) * 1.1
    tc = time_constants(np.array([-0.01 + 1j, -0.01 - 1j, -2.0]))
    assert tc["slowest_s"] == pytest.approx(100.0) and tc["fastest_s"] == pytest.approx(0.5)
    with pytest.raises(ParameterError, match="band"):
        settling_time(t, y, 0.0)
