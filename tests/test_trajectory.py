"""Trajectory (lookup, concatenation) and the feedback laws built from designs (from_lq, tracking)."""

import numpy as np
import pytest

from tether_ocp import ParameterError, ShapeError, StateFeedback, TimeVaryingFeedback, Trajectory


def _traj(t0=0.0, n=5, scale=1.0):
    t = t0 + np.arange(n, dtype=float)
    x = scale * np.stack([t, 2 * t], axis=1)
    u = np.stack([-t], axis=1)
    return Trajectory(t=t, x=x, u=u, state_names=("a", "b"), input_names=("c",), state_units=("m", "rad"),
                      input_units=("N",), outputs={"y": 3 * t}, message="first")


def test_lookup_by_name_and_unit():
    tr = _traj()
    np.testing.assert_array_equal(tr.state("b"), 2 * tr.t)
    np.testing.assert_array_equal(tr.input("c"), -tr.t)
    assert tr.unit("b") == "rad" and tr.unit("c") == "N"
    assert tr.u_applied is tr.u and np.array_equal(tr.u_commanded, tr.u)
    assert (tr.n_t, tr.nx, tr.nu) == (5, 2, 1)
    with pytest.raises(ParameterError, match="`name` must be one of the state names"):
        tr.state("z")
    with pytest.raises(ParameterError, match="input names"):
        tr.input("a")
    assert len(repr(tr)) < 200


def test_shapes_are_checked():
    with pytest.raises(ShapeError, match="one row per time sample"):
        Trajectory(t=np.arange(3.0), x=np.zeros((2, 1)), u=np.zeros((3, 1)), state_names=("a",), input_names=("c",))
    with pytest.raises(ShapeError, match="name the 1 states"):
        Trajectory(t=np.arange(3.0), x=np.zeros((3, 1)), u=np.zeros((3, 1)), state_names=("a", "b"), input_names=("c",))


def test_then_joins_at_the_last_sample():
    a, b = _traj(), _traj(t0=0.0, n=3, scale=10.0)
    ab = a.then(b)
    # b's time shifted to start at a's end, its first sample dropped
    np.testing.assert_array_equal(ab.t, [0, 1, 2, 3, 4, 5, 6])
    np.testing.assert_array_equal(ab.x[5:], b.x[1:])
    np.testing.assert_array_equal(ab.outputs["y"], np.concatenate([a.outputs["y"], b.outputs["y"][1:]]))
    assert ab.success and "then" in ab.message
    with pytest.raises(ParameterError, match="same state and input names"):
        a.then(Trajectory(t=[0.0, 1.0], x=np.zeros((2, 1)), u=np.zeros((2, 1)), state_names=("q",), input_names=("c",)))


def test_tracking_law_is_the_plan_plus_feedback_on_the_error():
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 10.0, 6)
    plan = Trajectory(t=t, x=rng.normal(size=(6, 3)), u=rng.normal(size=(6, 2)), state_names=("a", "b", "c"), input_names=("d", "e"))
    K, xe, ue = rng.normal(size=(2, 3)), rng.normal(size=3), rng.normal(size=2)
    law = TimeVaryingFeedback.tracking(plan, K, xe, ue)
    for k in range(6):  # at the plan's samples: u = u*(t_k) - K (x - x*(t_k))
        x = rng.normal(size=3)
        np.testing.assert_allclose(law(t[k], x), plan.u[k] - K @ (x - plan.x[k]), rtol=1e-13, atol=1e-13)


def test_from_lq_takes_the_design_grid():
    class LQ:  # the attributes from_lq reads
        t = np.array([0.0, 1.0])
        K_grid = np.ones((2, 1, 2))
        k_grid = np.zeros((2, 1))

    class Eq:
        x, u = np.zeros(2), np.zeros(1)

    hold = StateFeedback(np.zeros((1, 2)), np.zeros(2), np.zeros(1))
    law = TimeVaryingFeedback.from_lq(LQ, Eq, hold=hold)
    assert law.hold is hold and law.gain_shape == (1, 2)
    np.testing.assert_allclose(law(0.5, np.array([1.0, 1.0])), [-2.0])
    np.testing.assert_allclose(law(2.0, np.array([1.0, 1.0])), [0.0])  # the hold law after the horizon


def test_feedback_laws_refuse_non_finite_data():
    with pytest.raises(ParameterError, match="`K` must be finite"):
        StateFeedback(np.array([[np.nan, 0.0]]), np.zeros(2), np.zeros(1))
    with pytest.raises(ParameterError, match="`k_grid` must be finite"):
        TimeVaryingFeedback([0.0, 1.0], np.zeros((2, 1, 2)), np.array([[0.0], [np.inf]]), np.zeros(2), np.zeros(1))


def test_warnings_are_a_tuple_of_strings():
    tr = _traj()
    assert tr.warnings == ()
    w = Trajectory(t=[0.0, 1.0], x=np.zeros((2, 1)), u=np.zeros((2, 1)), state_names=("a",), input_names=("c",), warnings="odd")
    assert w.warnings == ("odd",)
    with pytest.raises(ParameterError, match="`warnings` must be a tuple of strings"):
        Trajectory(t=[0.0, 1.0], x=np.zeros((2, 1)), u=np.zeros((2, 1)), state_names=("a",), input_names=("c",), warnings=(1,))
