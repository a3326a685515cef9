"""The simulator: default accuracy over two orbits, controller kinds, saturation, errors."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tether_ocp import ActuatorLimits, ParameterError, StateFeedback, linearize, lqr, simulate

from tether_ocp.weights import TERMINAL_LIMITS, maneuver_weights

from conftest import model_and_equilibrium, paper_perturbation


def test_default_tolerances_meet_1e6_of_the_excursion_over_two_orbits():
    m, eq = model_and_equilibrium(1, "aero")
    x0 = paper_perturbation(m, eq.x)
    T = 2 * m.params.orbit.period
    tr = simulate(m, x0, T, dt_output=100.0)
    # reference: an independent integrator (scipy DOP853, explicit 8th order) at rtol 1e-13 on the same f
    f = m.f
    ref = solve_ivp(lambda t, x: np.array(f(x, np.zeros(3))).ravel(), (0, T), x0, method="DOP853",
                    t_eval=tr.t, rtol=1e-13, atol=1e-13 * np.maximum(np.abs(x0), 1e-3))
    assert ref.success
    excursion = np.max(np.abs(ref.y.T - eq.x), axis=0)
    err = np.max(np.abs(tr.x - ref.y.T), axis=0) / excursion
    assert np.max(err) <= 1e-6, dict(zip(m.state_names, err))


def test_sampled_constant_controller_equals_constant_control():
    m, eq = model_and_equilibrium(1, "aero")
    x0 = paper_perturbation(m, eq.x)
    u = np.array([0.01, -0.005, 0.002])

    class Hold:
        sample_time = 25.0

        def __call__(self, t, x):
            return u

    a = simulate(m, x0, 500.0, u=u, dt_output=25.0)
    b = simulate(m, x0, 500.0, Hold(), dt_output=25.0)
    assert np.allclose(a.t, b.t)
    assert np.max(np.abs(a.x - b.x) / np.maximum(np.max(np.abs(a.x - eq.x), axis=0), 1e-12)) < 1e-6
    assert np.array_equal(b.u_applied[0], u)


def test_state_feedback_saturation_never_exceeded():
    m, eq = model_and_equilibrium(1, "aero")
    x0 = paper_perturbation(m, eq.x)
    K = np.zeros((3, m.nx))
    K[0, m.idx_rates.start + 1] = 100.0  # a deliberately huge pitch-rate gain: commands ~1 rad
    K[1, m.idx_rates.start + 2] = 100.0
    lim = ActuatorLimits.symmetric(np.radians([10.0, 10.0, 10.0]))
    # this saturated loop pitches through the 3-2-1 singularity (|Theta| = 90 deg) at t ~ 15 s: run it unchecked
    tr = simulate(m, x0, 300.0, StateFeedback(K, eq.x, eq.u, limits=lim), dt_output=1.0, stop_when=None)
    assert tr.success
    assert np.max(np.abs(tr.u_commanded)) > np.radians(10.0)  # the limit is active
    assert np.all(np.abs(tr.u_applied) <= np.radians(10.0) + 1e-15)


def test_sampled_controller_limits_applied():
    m, eq = model_and_equilibrium(1, "aero")

    class Bang:
        sample_time = 10.0

        def __call__(self, t, x):
            return np.array([1.0, -1.0, 0.5])

    lim = ActuatorLimits.symmetric([0.1, 0.1, 0.1])
    tr = simulate(m, eq.x, 100.0, Bang(), limits=lim)
    assert np.all(np.abs(tr.u_applied) <= 0.1) and np.max(np.abs(tr.u_commanded)) == 1.0


def test_outputs_shapes():
    m, eq = model_and_equilibrium(2, "aero")
    tr = simulate(m, eq.x, 100.0, dt_output=10.0)
    assert tr.x.shape == (11, 18) and tr.outputs["positions"].shape == (11, 3, 2)
    assert tr.outputs["tensions"].shape == (11, 2) and tr.outputs["alpha"].shape == (11,)
    # at the equilibrium nothing moves
    assert np.max(np.abs(tr.x - eq.x)) < 1e-6


@pytest.mark.parametrize("kw, match", [({"t_final": -1.0}, "t_final"), ({"t_final": 10.0, "rtol": 2.0}, "rtol"),
                                       ({"t_final": 10.0, "dt_output": 0.0}, "dt_output"),
                                       ({"t_final": 10.0, "t_eval": [0.0, 5.0, 4.0, 10.0]}, "t_eval"),
                                       ({"t_final": 10.0, "controller": object()}, "controller")])
def test_bad_calls(kw, match):
    m, eq = model_and_equilibrium(1, "aero")
    with pytest.raises(ParameterError, match=match):
        simulate(m, eq.x, **kw)


def test_bad_state_feedback_shapes():
    with pytest.raises(ParameterError, match=r"`K` must have shape \(3, 12\)"):
        StateFeedback(np.zeros((3, 11)), np.zeros(12), np.zeros(3))
    with pytest.raises(ParameterError, match="u_min` must be <= `u_max"):
        ActuatorLimits([1.0], [0.0])


class _Sampled:
    """A sampled controller that misbehaves at its third sample."""

    sample_time = 10.0

    def __init__(self, bad):
        self.bad, self.k = bad, 0

    def __call__(self, t, x):
        self.k += 1
        if self.k < 3:
            return np.zeros(3)
        if self.bad == "raise":
            raise RuntimeError("sensor lost")
        return None if self.bad == "none" else np.array([np.nan, 0.0, 0.0])


@pytest.mark.parametrize("bad,fragment", [("none", "returned None at t = 20 s"), ("nan", "returned [nan, 0.0, 0.0] at t = 20 s"),
                                          ("raise", "raised RuntimeError: sensor lost at t = 20 s")])
def test_a_misbehaving_sampled_controller_stops_the_run_and_keeps_what_was_reached(bad, fragment):
    m, eq = model_and_equilibrium(1, "aero")
    tr = simulate(m, eq.x, 60.0, _Sampled(bad), dt_output=5.0)
    assert not tr.success and fragment in tr.message and "_Sampled" in tr.message
    assert tr.t[-1] == pytest.approx(20.0) and tr.x.shape == (tr.t.size, m.nx)
    assert np.all(np.isfinite(tr.u)) and tr.outputs["tensions"].shape[0] == tr.t.size  # inputs and outputs of the part flown


def test_a_non_finite_initial_state_is_refused_before_anything_runs():
    m, eq = model_and_equilibrium(1, "aero")
    x0 = eq.x.copy()
    x0[1] = np.nan
    with pytest.raises(ParameterError, match=r"finite.*theta_1"):
        simulate(m, x0, 10.0)


def test_a_run_leaving_the_models_range_stops_there_with_the_quantity_named():
    from tether_ocp.simulation import StopWhen

    m, eq = model_and_equilibrium(1, "aero")
    x0 = eq.x.copy()
    x0[m.idx_rates.start + 1] = 0.9  # a pitch rate of 0.9 rad/s: Theta passes 85 deg within ~2 s
    tr = simulate(m, x0, 10.0, dt_output=1.0, stop_when=StopWhen())
    assert not tr.success and "Theta reached 85.0 deg" in tr.message and "|Theta| < 85 deg" in tr.message
    assert 1.0 < tr.t[-1] < 3.0 and abs(np.degrees(tr.state("Theta")[-1]) - 85.0) < 0.1
    assert tr.outputs["alpha"].shape == tr.t.shape
    # the same start outside a tighter body-rate bound stops at t = 0; without the check it runs on
    tr0 = simulate(m, x0, 10.0, stop_when=StopWhen(body_rate=0.1))
    assert not tr0.success and tr0.t[-1] == 0.0 and "q reached 0.9 rad/s at t = 0.0 s" in tr0.message
    assert simulate(m, x0, 1.0, stop_when=None).success


def test_the_default_range_check_leaves_runs_inside_it_bitwise_unchanged_and_stops_a_tumble_at_once():
    m, eq = model_and_equilibrium(1, "aero")
    x0 = paper_perturbation(m, eq.x)
    lin = linearize(m, eq)
    K = lqr(lin.A, lin.B, *maneuver_weights(m, eq.x, TERMINAL_LIMITS)[:2]).K  # Bryson weights: the studies' LQR

    class Hold:
        sample_time = 10.0

        def __call__(self, t, x):
            return eq.u  # (a 10 s hold of the LQR is unstable; the sampled path is what is compared)

    for law in (StateFeedback(K, eq.x, eq.u), Hold()):
        checked, free = simulate(m, x0, 200.0, law, dt_output=5.0), simulate(m, x0, 200.0, law, dt_output=5.0, stop_when=None)
        assert checked.success and np.array_equal(checked.x, free.x) and np.array_equal(checked.u_applied, free.u_applied)
    held = np.array([np.radians(30.0), 0.0, 0.0])  # a 30 deg elevator held: Theta passes -85 deg at t = 3.7 s
    tr = simulate(m, eq.x, 20.0, u=held)
    assert not tr.success and "Theta reached -85.0 deg" in tr.message and 3.0 < tr.t[-1] < 4.5
    assert simulate(m, eq.x, 20.0, u=held, stop_when=None).success  # unchecked, CVODES integrates through it


def test_a_diverging_closed_loop_stops_early():
    m, eq = model_and_equilibrium(1, "aero")
    K = np.zeros((3, m.nx))
    K[0, m.idx_rates.start + 1] = 100.0  # the huge rate gains of the saturation test, unlimited: the vehicle tumbles
    K[1, m.idx_rates.start + 2] = 100.0
    x0 = paper_perturbation(m, eq.x)
    tr = simulate(m, x0, 2000.0, StateFeedback(K, eq.x, eq.u), dt_output=10.0)
    assert not tr.success and tr.t[-1] < 100.0  # (here CVODES itself fails at t ~ 0.1 s: the unlimited loop is too stiff)


def test_a_run_beyond_the_credible_aerodynamic_range_carries_a_warning():
    from tether_ocp.simulation import CREDIBLE_AERO_ANGLE

    m, eq = model_and_equilibrium(1, "aero")
    quiet = simulate(m, eq.x, 20.0)
    assert quiet.success and quiet.warnings == ()
    u = np.array([np.radians(30.0), 0.0, 0.0])  # a 30 deg elevator, held
    tr = simulate(m, eq.x, 20.0, u=u)
    assert CREDIBLE_AERO_ANGLE == pytest.approx(np.radians(20.0))
    assert any(w.startswith("delta_e reached 30 deg at t = 0 s") and "credible to about 20 deg" in w for w in tr.warnings)
    assert tr.then(tr).warnings == tr.warnings + tr.warnings


# ---------------------------------------------------------------- issue 15: the compiled right-hand side
def test_the_compiled_right_hand_side_gives_bitwise_the_same_runs_and_is_built_once(tmp_path, monkeypatch):
    from tether_ocp import _compiled

    monkeypatch.setenv("TETHER_OCP_CACHE", str(tmp_path))
    _compiled._LOADED.clear()  # build into tmp_path, whatever this process loaded before
    m, eq = model_and_equilibrium(1, "aero")
    x0 = paper_perturbation(m, eq.x)
    lin = linearize(m, eq)
    from tether_ocp.lqr import bryson
    from tether_ocp.weights import max_control_vector, max_state_vector

    Q, R = bryson(max_state_vector(m, eq.x), max_control_vector(m))
    law = StateFeedback(lqr(lin.A, lin.B, Q, R).K, eq.x, eq.u)  # BDF: the compiled Jacobian is used too
    for ctrl in (None, law):
        a = simulate(m, x0, 300.0, ctrl, dt_output=10.0)
        b = simulate(m, x0, 300.0, ctrl, dt_output=10.0, compiled=True)
        assert a.success and b.success
        assert np.array_equal(a.x, b.x)  # the same floating-point operations in the same order (C at -O1, no fast-math)
    libs = sorted(tmp_path.glob("*.so"))
    assert len(libs) == (2 if _compiled.compiler() else 0), libs  # one per expression: open loop, closed loop
    stamp = [p.stat().st_mtime_ns for p in libs]
    _compiled._LOADED.clear()  # as a new process would: the library comes from the disk cache, not rebuilt
    c = simulate(m, x0, 300.0, law, dt_output=10.0, compiled=True)
    assert np.array_equal(c.x, b.x) and [p.stat().st_mtime_ns for p in sorted(tmp_path.glob("*.so"))] == stamp
    assert not list(tmp_path.glob("*.c"))  # temporary sources removed


def test_without_a_compiler_the_compiled_option_falls_back_to_the_interpreted_run(tmp_path, monkeypatch):
    from tether_ocp import _compiled

    monkeypatch.setenv("TETHER_OCP_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "no-such-compiler-tether-ocp")
    assert _compiled.compiler() is None
    m, eq = model_and_equilibrium(1, "aero")
    x0 = paper_perturbation(m, eq.x)
    a = simulate(m, x0, 200.0, dt_output=10.0)
    b = simulate(m, x0, 200.0, dt_output=10.0, compiled=True)
    assert b.success and np.array_equal(a.x, b.x) and not list(tmp_path.iterdir())
    monkeypatch.setenv("CC", "false")  # a "compiler" that fails: no library, the same run
    _compiled._FAILED.clear()
    assert np.array_equal(simulate(m, x0, 200.0, dt_output=10.0, compiled=True).x, a.x) and not list(tmp_path.glob("*.so"))
    monkeypatch.setenv("TETHER_OCP_CACHE", "off")
    assert _compiled.cache_dir() is None
    with pytest.raises(ParameterError, match="`compiled` must be True or False"):
        simulate(m, x0, 10.0, compiled="yes")


def test_dopri5_meets_1e6_of_the_excursion_over_two_orbits_and_converges_at_fifth_order():
    # the compiled Dormand-Prince (method="dopri5") against the same independent reference as the default run above;
    # with the step fixed by max_step (rtol 0.5: no step is rejected), halving it divides the global error by ~2^5
    # (measured orders 5.9 and 5.5 at h = 2, 1, 0.5 s; below that the reference's own error takes over)
    m, eq = model_and_equilibrium(1, "aero")
    x0 = paper_perturbation(m, eq.x)
    T = 2 * m.params.orbit.period
    tr = simulate(m, x0, T, dt_output=100.0, method="dopri5")
    f = m.f
    ref = solve_ivp(lambda t, x: np.array(f(x, np.zeros(3))).ravel(), (0, T), x0, method="DOP853",
                    t_eval=tr.t, rtol=1e-13, atol=1e-13 * np.maximum(np.abs(x0), 1e-3))
    excursion = np.max(np.abs(ref.y.T - eq.x), axis=0)
    err = np.max(np.abs(tr.x - ref.y.T), axis=0) / excursion
    assert tr.success and np.max(err) <= 1e-6, dict(zip(m.state_names, err))
    sub = (0.0, 400.0)
    exact = simulate(m, x0, sub[1], dt_output=100.0, rtol=1e-13)
    errs = [np.max(np.abs(simulate(m, x0, sub[1], dt_output=100.0, method="dopri5", rtol=0.5, max_step=h).x - exact.x))
            for h in (2.0, 1.0, 0.5)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((4.5 < orders) & (orders < 6.5)), (errs, orders)


def test_dopri5_stops_a_run_leaving_the_range_where_adams_does_and_falls_back_without_a_compiler(tmp_path, monkeypatch):
    from tether_ocp import _compiled

    m, eq = model_and_equilibrium(1, "aero")
    x0 = eq.x.copy()
    x0[m.idx_rates.start + 1] = 0.9  # Theta passes 85 deg within ~2 s
    a, d = (simulate(m, x0, 10.0, dt_output=1.0, method=k) for k in ("adams", "dopri5"))
    assert not d.success and "Theta reached 85.0 deg" in d.message and abs(d.t[-1] - a.t[-1]) < 1e-3 * a.t[-1]
    monkeypatch.setenv("TETHER_OCP_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "no-such-compiler-tether-ocp")
    assert _compiled.compiler() is None
    x1 = paper_perturbation(m, eq.x)
    assert np.array_equal(simulate(m, x1, 200.0, dt_output=10.0, method="dopri5").x, simulate(m, x1, 200.0, dt_output=10.0).x)
