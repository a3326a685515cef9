"""Shrinking-horizon linear MPC for a terminal-cost maneuver: the horizon is always the rest of the maneuver.

In: a :class:`~tether_ocp.linearization.LinearSystem`, the continuous weights of a terminal index
(stage ``Q, R`` on deviations from the operating point, terminal ``S_f`` on the miss of the target
deviation ``z_f`` at ``t_f``), the sample time, input bounds and state lower bounds (absolute).
Out: a controller :class:`ShrinkingHorizonMPC` whose ``__call__(t, x)`` plugs into the nonlinear
closed-loop simulation and returns the first move of a :class:`~tether_ocp.mpc.LinearMPC` over the
remaining samples, and that records every :class:`~tether_ocp.mpc.MPCStep`.

The index is that of a terminal maneuver (Eq. 20 of the paper),
``J = ½ (δx(t_f) − z_f)ᵀ S_f (δx(t_f) − z_f) + ½ ∫_0^{t_f} δxᵀQ δx + δuᵀR δu dt``, sampled exactly
for a zero-order-hold input (:func:`~tether_ocp.discretize.discretize_cost`). A receding horizon
that tracks a path to the target is a different controller: holding a displaced tether needs a
steady force that aerodynamic control cannot produce, so this MPC, like the terminal LQ law, aims at
``t_f`` and lets the tether swing.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .discretize import discretize_cost
from .mpc import LinearMPC, MPCStep
from .errors import ParameterError
from .validation import as_float, as_matrix, as_state_space, as_vector, check_bounds, check_symmetric_pd, check_symmetric_psd

if TYPE_CHECKING:
    from .linearization import LinearSystem

__all__ = ["ShrinkingHorizonMPC", "TIGHT_ACCURACY"]

#: OSQP settings for terminal-index MPC, used when ``solver="osqp"`` is passed (the default solver,
#: DAQP on the condensed QP, is exact and ignores them). A terminal weight S_f of the 1/(0.01 deg)^2
#: kind makes these QPs badly scaled: at LinearMPC's OSQP default eps 3e-5 the first moves are
#: inaccurate enough that even on the nominal linear plant the closed loop ends at half the target
#: angle (the constraint-ablation study); tight tolerances with polishing follow the plan.
TIGHT_ACCURACY = dict(eps_abs=1e-9, eps_rel=1e-9, polish=True, max_iter=200_000)


def _pair(obj: Any, names: tuple[str, str]) -> tuple[Any, Any]:
    """``(obj.<a>, obj.<b>)`` for an object with those attributes, else `obj` as a pair."""
    a, b = names
    if hasattr(obj, a) and hasattr(obj, b):
        return getattr(obj, a), getattr(obj, b)
    first, second = obj
    return first, second


class ShrinkingHorizonMPC:
    """Linear MPC (OSQP) on a terminal index whose horizon at sample k is the rest of the maneuver.

    At ``t = k dt`` a :class:`~tether_ocp.mpc.LinearMPC` with ``H = n_steps − k`` moves is built
    (:class:`LinearMPC` fixes its horizon at construction; the build time is accumulated in
    :attr:`setup_time`) and solved from the measured state with the state reference ``x_eq`` at
    stages 0..H−1 and ``x_eq + z_f`` at stage H, so the QP's terminal cost is the index's
    ``(δx_H − z_f)ᵀ S_f (δx_H − z_f)``. Bounds: ``u_min ≤ u ≤ u_max`` on every move and
    ``x ≥ x_min`` on every predicted state (e.g. ``ε ≥ 0``: a tether cannot push).

    Parameters
    ----------
    lin : LinearSystem
        Linear model ``ẋ = A (x − x_eq) + B (u − u_eq)`` (SI units); only ``A`` and ``B`` are used
        (the operating point comes from `eq`).
    Q : array_like, shape (n, n)
        Continuous stage state weight, symmetric positive semidefinite (1/(state unit² s)).
    R : array_like, shape (m, m)
        Continuous stage input weight, symmetric positive definite (1/(input unit² s)).
    S_f : array_like, shape (n, n)
        Terminal weight on the miss ``δx(t_f) − z_f``, symmetric positive semidefinite
        (1/state unit²).
    z_f : array_like, shape (n,)
        Target state deviation at `t_f` (state units).
    eq : Equilibrium or tuple of array_like
        Operating point: an object with attributes ``x`` and ``u`` (a
        :class:`~tether_ocp.equilibrium.Equilibrium`) or a pair ``(x_eq, u_eq)`` (SI units).
    t_f : float
        Duration of the maneuver (s).
    dt : float
        Sample time (s); ``n_steps = round(t_f / dt)`` moves in all.
    limits : ActuatorLimits or tuple of array_like
        Absolute input bounds: an object with attributes ``u_min`` and ``u_max`` (an
        :class:`~tether_ocp.feedback.ActuatorLimits`) or a pair ``(u_min, u_max)`` (input units).
    x_min : array_like, shape (n,)
        Absolute lower bounds of the predicted states, ``-inf`` for none (state units).
    q_regularization : float, optional
        Multiple of the identity added to `Q` before it is sampled (default 1e-9, in the units of
        `Q`), which keeps the sampled weights well defined for a singular `Q`.
    **accuracy
        Solver options of :class:`LinearMPC`: ``solver`` ("daqp", the default, exact; or "osqp")
        and OSQP's ``eps_abs``, ``eps_rel``, ``polish``, ``max_iter`` (default
        :data:`TIGHT_ACCURACY`, each key overridable; with DAQP only ``max_iter`` applies).

    Attributes
    ----------
    sample_time : float
        ``dt`` (s): the simulation holds the input constant between calls.
    n_steps : int
        Number of samples of the maneuver.
    Qd, Rd, Nd : ndarray
        The exactly sampled stage weights of one sample.
    steps : list of MPCStep
        Every step taken, in order.
    setup_time : float
        Total time spent building the per-horizon :class:`LinearMPC` objects (s).

    Examples
    --------
    >>> mpc = ShrinkingHorizonMPC(lin, Q, R, S_f, z_f, eq, 2000.0, 20.0, limits, x_min)  # doctest: +SKIP
    >>> traj = simulate(model, eq.x, 2000.0, mpc, limits=limits)                        # doctest: +SKIP
    """

    def __init__(self, lin: LinearSystem, Q: ArrayLike, R: ArrayLike, S_f: ArrayLike, z_f: ArrayLike, eq: Any,
                 t_f: float, dt: float, limits: Any, x_min: ArrayLike, *, q_regularization: float = 1e-9,
                 **accuracy: Any) -> None:
        if not (hasattr(lin, "A") and hasattr(lin, "B")):
            raise ParameterError(f"`lin` must be a LinearSystem (with A and B); got {type(lin).__name__}.")
        A, B = as_state_space(lin.A, lin.B, a_name="lin.A", b_name="lin.B")
        n, m = B.shape
        # every weight and bound checked now, with LinearMPC's rules, not at the first call
        check_symmetric_psd("Q", as_matrix("Q", Q, (n, n)))
        check_symmetric_pd("R", as_matrix("R", R, (m, m)))
        check_symmetric_psd("S_f", as_matrix("S_f", S_f, (n, n)))
        self.sample_time = as_float("dt", dt, positive=True, unit="s")
        self.t_f = as_float("t_f", t_f, positive=True, unit="s")
        self.n_steps = max(1, int(round(self.t_f / self.sample_time)))
        x_eq, u_eq = _pair(eq, ("x", "u"))
        u_min, u_max = _pair(limits, ("u_min", "u_max"))
        self.x_eq = as_vector("x_eq", x_eq, n)
        self.z_f = as_vector("z_f", z_f, n)
        check_bounds("u_min", u_min, "u_max", u_max, m, inside=("u_eq", as_vector("u_eq", u_eq, m, broadcast=True)))
        check_bounds("x_min", x_min, "x_max", None, n, inside=("x_eq", self.x_eq))
        reg = as_float("q_regularization", q_regularization, nonnegative=True)
        self.Qd, self.Rd, self.Nd = discretize_cost(A, lin.B, np.asarray(Q, dtype=float) + reg * np.eye(n), R, self.sample_time)
        self.args = dict(dt=self.sample_time, x_eq=self.x_eq, u_eq=u_eq, u_min=u_min, u_max=u_max, x_min=x_min,
                         terminal=S_f, **{**TIGHT_ACCURACY, **accuracy})
        self.lin = lin
        self.steps: list[MPCStep] = []
        self.setup_time = 0.0

    def controller(self, k: int) -> LinearMPC:
        """The :class:`LinearMPC` of sample `k`: ``n_steps − k`` moves (at least one).

        Parameters
        ----------
        k : int
            Sample index, clipped to ``0..n_steps − 1``.

        Returns
        -------
        LinearMPC
        """
        H = self.n_steps - min(max(int(k), 0), self.n_steps - 1)
        return LinearMPC(self.lin.A, self.lin.B, self.Qd, self.Rd, N=self.Nd, horizon=H, **self.args)

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        """Controller interface of the closed-loop simulation: the absolute input at sample time `t`.

        Parameters
        ----------
        t : float
            Simulation time (s); the sample index is ``round(t / dt)``, at most ``n_steps − 1``.
        x : ndarray, shape (n,)
            Measured absolute state (SI units).

        Returns
        -------
        ndarray, shape (m,)
            The first move of the plan over the rest of the maneuver (the fallback of
            :meth:`LinearMPC.step` if OSQP fails); the step is appended to :attr:`steps`.
        """
        k = min(int(round(t / self.sample_time)), self.n_steps - 1)
        t0 = time.perf_counter()
        mpc = self.controller(k)
        self.setup_time += time.perf_counter() - t0
        x_ref = np.tile(self.x_eq, (mpc.horizon + 1, 1))
        x_ref[-1] += self.z_f
        st = mpc.step(np.asarray(x, float), x_ref)
        self.steps.append(st)
        return st.u

    def active(self, st: MPCStep) -> list[str]:
        """The constraints a step's plan touches: ``"control_bounds"`` and/or ``"slack"``.

        Parameters
        ----------
        st : MPCStep
            A step of this controller.

        Returns
        -------
        list of str
            ``"control_bounds"`` when the applied input is at a bound, ``"slack"`` when a
            predicted state with a finite `x_min` is within 1e-6 of zero (state units).
        """
        names = []
        if np.any(np.isclose(st.u, self.args["u_min"]) | np.isclose(st.u, self.args["u_max"])):
            names.append("control_bounds")
        if st.success and np.any(st.predicted_x[:, np.isfinite(self.args["x_min"])] <= 1e-6):
            names.append("slack")
        return names
