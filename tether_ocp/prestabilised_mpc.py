"""Pre-stabilised shrinking-horizon MPC for a terminal maneuver: an inner LQR loop and a blocked correction.

In: a :class:`~tether_ocp.linearization.LinearSystem`, the continuous weights of a terminal index
(stage ``Q, R``, terminal ``S_f`` on the miss of the target deviation ``z_f`` at ``t_f``), the
operating point, the sample time ``dt``, the move-blocking length, input bounds and state lower
bounds (absolute). Out: a controller :class:`PrestabilisedMPC` whose ``__call__(t, x)`` plugs into
the nonlinear closed-loop simulation, applying every sample

    u = u_eq − K (x − x_eq) + c,

with ``K`` an inner gain that stabilises the sampled loop (default: the discrete LQR of the exactly
sampled ``Q, R``) and ``c`` a correction held over a block of samples, chosen at the start of every
block by an OSQP QP over the rest of the maneuver. It records every QP solve as a
:class:`~tether_ocp.mpc.MPCStep`.

The QP predicts with the exact discretization of the sampled closed loop (ZOH of the linear
model, :mod:`tether_ocp.discretize`), minimizes the exactly sampled index of Eq. 20,
``J = ½ (δx(t_f) − z_f)ᵀ S_f (δx(t_f) − z_f) + ½ ∫_0^{t_f} δxᵀQ δx + δuᵀR δu dt`` (up to the factor
½ of both terms), and bounds the *total* input ``u`` at the checked samples of every block and the
states at the block boundaries. Compared with optimising the inputs themselves
(:class:`~tether_ocp.shrinking_mpc.ShrinkingHorizonMPC`), the predictions of a stable closed loop do
not amplify over the horizon, so the QP is well conditioned and solves at ordinary tolerances; the
inner gain handles the vehicle's 18 s pitch mode, the correction only the slow libration. The
reparametrisation is exact: without active bounds the plan equals the plain MPC's optimum over the
same piecewise-constant correction set.

The QP of the whole maneuver is set up in OSQP once (the constructor); a block's solve pins the
past blocks through the bound vectors (``tether_ocp._prestabilised_qp``), so no OSQP setup happens
while flying (measured on the tether model: a setup costs 5-30 ms of CPU, the numeric
refactorization after a bound-type change 0.7-3.6 ms). The OSQP settings are deterministic.

Measured on the aero maneuvers of the constraint-ablation study (``bench/mpc.py``): the
*continuous* LQR gain of Bryson's weights is unstable when held for 1-4 s (spectral radius 21-98),
hence :func:`sampled_lqr_gain`. With the sampled LQR of 1e-3 x Bryson everywhere the fast 2 deg
maneuver at +-20 deg pitches the vehicle over within 110 s; Bryson's weights on the attitude and
body rates (``inner_weights``) hold it, and Bryson's weights everywhere make the libration loop
too stiff (maneuver_2 at +-10 deg misses 0.37 deg instead of 0.31). The bench's setup: dt = 2 s, 30
blocks per maneuver, bounds at block starts.

Reference: J. A. Rossiter, B. Kouvaritakis and M. J. Rice, "A numerically robust state-space
approach to stable-predictive control strategies", Automatica 34(1), 1998 (closed-loop paradigm).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from ._prestabilised_qp import BlockQP, block_model, settings
from .discretize import discretize_cost, zoh
from .errors import ControlDesignError, ParameterError
from .mpc import MPCStep
from .shrinking_mpc import _pair
from .validation import (as_bool, as_float, as_int, as_matrix, as_state_space, as_vector, check_bounds, check_choice, check_finite,
                         check_symmetric_pd, check_symmetric_psd, readonly)

if TYPE_CHECKING:
    from .linearization import LinearSystem

__all__ = ["PrestabilisedMPC", "sampled_lqr_gain", "shrinking_blocks"]

# The nominal plan (the whole maneuver's QP from x_eq), solved once in the constructor at this tolerance, warm-starts the
# first QP of a flight (no earlier plan). Measured on the fast 2 deg maneuver at +-10 deg with the ablation's terminal
# weight (target states x5 on 2 x S_f): from a cold start OSQP at 1e-5 stops after 90 iterations with the first input
# 10.3 % of the bound range off the exact QP's (its polish fails); every later, warm-started QP is within 0.01 %.
_NOMINAL_EPS, _NOMINAL_MAX_ITER = 1e-9, 200_000


def sampled_lqr_gain(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, dt: float) -> np.ndarray:
    """The LQR gain of the sampled loop: ``δu_k = −K δx_k`` held over `dt`, optimal for ``∫ δxᵀQδx + δuᵀRδu dt``.

    The weights are sampled exactly (:func:`~tether_ocp.discretize.discretize_cost`, with its cross
    term) and the discrete algebraic Riccati equation of the zero-order hold is solved; the gain
    stabilises the sampled loop for any `dt`, unlike the continuous LQR gain used at a long sample.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Continuous state matrix (1/s).
    B : array_like, shape (n, m)
        Continuous input matrix (state unit / (s · input unit)).
    Q : array_like, shape (n, n)
        Continuous state weight, symmetric positive semidefinite (1/(state unit² s)).
    R : array_like, shape (m, m)
        Continuous input weight, symmetric positive definite (1/(input unit² s)).
    dt : float
        Sample time (s).

    Returns
    -------
    ndarray, shape (m, n)
        ``K`` (input unit / state unit).

    Raises
    ------
    ControlDesignError
        If the discrete Riccati equation has no stabilizing solution.
    """
    A, B = as_state_space(A, B)
    n, m = B.shape
    Q = check_symmetric_psd("Q", as_matrix("Q", Q, (n, n)))
    R = check_symmetric_pd("R", as_matrix("R", R, (m, m)))
    dt = as_float("dt", dt, positive=True, unit="s")
    Ad, Bd = zoh(A, B, dt)
    Qd, Rd, Nd = discretize_cost(A, B, Q, R, dt)
    try:
        P = scipy.linalg.solve_discrete_are(Ad, Bd, Qd, Rd, s=Nd)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ControlDesignError(f"`Q`, `R` at `dt` = {dt:g} s: no stabilizing discrete Riccati solution ({exc}).") from exc
    return np.linalg.solve(Rd + Bd.T @ P @ Bd, Bd.T @ P @ Ad + Nd.T)


class PrestabilisedMPC:
    """Shrinking-horizon MPC with closed-loop predictions: ``u = u_eq − K (x − x_eq) + c``, ``c`` blocked.

    The maneuver ``[0, t_f]`` is cut into ``n_samples = round(t_f / dt)`` samples and these into
    blocks of `block` samples (the last one shorter when `block` does not divide ``n_samples``). At
    the first sample of block ``j`` the QP over blocks ``j..`` (the rest of the maneuver) is set up
    from the whole maneuver's QP (assembled once; see ``tether_ocp._prestabilised_qp``), warm-started
    from the previous solution without its first block (the nominal optimum, by the principle of
    optimality) and solved; its first correction ``c_j`` is then applied with the inner gain at every
    sample of the block. The first QP of a flight is warm-started from the nominal plan, the QP from
    ``x_eq`` solved once in the constructor at tolerance 1e-9.

    Parameters
    ----------
    lin : LinearSystem
        Linear model ``ẋ = A (x − x_eq) + B (u − u_eq)`` (SI units); ``A`` and ``B`` are used.
    Q : array_like, shape (n, n)
        Continuous stage state weight, symmetric positive semidefinite (1/(state unit² s)).
    R : array_like, shape (m, m)
        Continuous stage input weight, symmetric positive definite (1/(input unit² s)).
    S_f : array_like, shape (n, n)
        Terminal weight on the miss ``δx(t_f) − z_f``, symmetric positive semidefinite (1/state unit²).
    z_f : array_like, shape (n,)
        Target state deviation at `t_f` (state units).
    eq : Equilibrium or tuple of array_like
        Operating point: an object with ``x`` and ``u`` or a pair ``(x_eq, u_eq)`` (SI units).
    t_f : float
        Duration of the maneuver (s).
    dt : float
        Sample time of the inner loop (s); keep it well below the 18 s pitch period.
    limits : ActuatorLimits or tuple of array_like
        Absolute input bounds: an object with ``u_min`` and ``u_max`` or a pair (input units).
    x_min : array_like, shape (n,)
        Absolute lower bounds of the predicted block-boundary states, ``-inf`` for none (state units).
    block : int or sequence of int
        Move blocking: samples per block of the correction (>= 1; the last block is shorter when it
        does not divide ``n_samples``), or the block lengths themselves (positive, summing to
        ``n_samples``; e.g. :func:`shrinking_blocks`). The QP is solved once per block.
    inner : {"lqr", "terminal_lq"}
        The inner law. ``"lqr"`` (default): a constant gain ``K`` (`K`, or the sampled LQR of
        `inner_weights`). ``"terminal_lq"``: the sampled finite-horizon LQ law of this very index,
        ``δu_k = −K_k δx_k + k_k`` (time-varying gain and feedforward, so ``c = 0`` is the
        unconstrained optimum); measured on the aero maneuvers it saturates harder and misses more
        than ``"lqr"``, so it is kept as an option only.
    K : array_like, shape (m, n), optional
        Inner gain (input unit / state unit); the sampled loop ``A_d − B_d K`` must be stable.
        Default: :func:`sampled_lqr_gain` of the inner weights at `dt`.
    inner_weights : tuple of array_like, optional
        ``(Q_inner, R_inner)`` of the inner law (units of `Q`, `R`): of the default gain for
        ``"lqr"``, of the stage cost of the terminal LQ law (with `S_f`, `z_f`) for
        ``"terminal_lq"``; default ``(Q, R)``. The QP minimizes the index of `Q`, `R`, `S_f` in any case.
    check_every : int, optional
        Impose the input bounds at every `check_every`-th sample of each block (its first sample
        always), >= 1; 1 checks every sample. Default: the first sample of each block only (the
        applied input is clipped to the limits in any case). Measured on the aero maneuvers:
        checking 5 samples per block instead of 1 makes ADMM 5-8x slower (nearly parallel active
        rows) and did not reduce the miss.
    state_scale : array_like, shape (n,), optional
        State scales of the QP variables (state units); default ``1/sqrt(diag Q)`` (1 where 0).
    control_scale : array_like, shape (m,), optional
        Correction scales (input units); default ``1/sqrt(diag R)``.
    q_regularization : float
        Multiple of the identity added to `Q` before sampling (units of `Q`).
    eps_abs, eps_rel : float
        OSQP tolerances of the scaled QP (dimensionless: the variables are scaled).
    polish : bool
        Let OSQP polish the solution (an active-set KKT solve after ADMM). Measured on the aero
        maneuvers: at 1e-5 without polishing the applied input is up to 5.6 % of the bound range
        away from the accurate QP's (1e-6: 3.5 %; the terminal weight dominates the relative
        residuals); with polishing and the index's S_f as terminal weight, at 1e-4 within 1.9 % (fast
        maneuver at +-20 deg; 0.45 % at +-10 deg), at the default 1e-5 within 0.07 %; with the ablation's
        terminal weight (2 x S_f, target states 5 x more) at 1e-5 within 0.0005 %, the first QP from the
        nominal plan, 18-51 iterations (median), median step 1.8-3.1 ms on the 2-core machine (bench/mpc.py).
    max_iter : int
        OSQP iteration limit per solve.

    Attributes
    ----------
    sample_time : float
        ``dt`` (s).
    n_samples, n_blocks : int
        Samples and blocks of the maneuver.
    K : ndarray, shape (m, n)
        The inner gain in use (of the first sample for ``inner="terminal_lq"``).
    block_lengths : tuple of int
        Samples of each block.
    steps : list of MPCStep
        Every QP solve, in order. ``u``: the input at the block's first sample; ``predicted_x``:
        absolute block-boundary states; ``predicted_u``: absolute total inputs at the block starts.
    corrections : list of ndarray
        The applied correction ``c`` of every block (input units).
    cpu_times : list of float
        Thread CPU time (s) of every QP step (``solve_time`` is wall clock); on a shared machine the
        CPU time is the better measure of the step's own cost.
    setup_time : float
        Time (s) of assembling the whole maneuver's QP, its one OSQP setup and the accurate solve of its
        nominal plan (in the constructor).

    Notes
    -----
    Deterministic: OSQP adapts its step size after a fixed number of iterations (never after a
    fraction of the measured setup time) and has no time limit, so a run repeats bit for bit.
    A QP that OSQP does not solve is recorded with ``success=False``; the block then applies the
    previous plan's correction for it (zero when there is none).

    Examples
    --------
    >>> mpc = PrestabilisedMPC(lin, Q, R, S_f, z_f, eq, 2000.0, 2.0, limits, x_min, block=10)  # doctest: +SKIP
    >>> traj = simulate(model, eq.x, 2000.0, mpc, limits=limits)                              # doctest: +SKIP
    """

    def __init__(self, lin: LinearSystem, Q: ArrayLike, R: ArrayLike, S_f: ArrayLike, z_f: ArrayLike, eq: Any,
                 t_f: float, dt: float, limits: Any, x_min: ArrayLike, *, block: int | Sequence[int] = 10,
                 inner: Literal["lqr", "terminal_lq"] = "lqr", K: ArrayLike | None = None,
                 inner_weights: tuple[ArrayLike, ArrayLike] | None = None, check_every: int | None = None,
                 state_scale: ArrayLike | None = None, control_scale: ArrayLike | None = None,
                 q_regularization: float = 1e-9, eps_abs: float = 1e-5, eps_rel: float = 1e-5, polish: bool = True,
                 max_iter: int = 10_000) -> None:
        if not (hasattr(lin, "A") and hasattr(lin, "B")):
            raise ParameterError(f"`lin` must be a LinearSystem (with A and B); got {type(lin).__name__}.")
        A, B = as_state_space(lin.A, lin.B, a_name="lin.A", b_name="lin.B")
        n, m = B.shape
        Q = check_symmetric_psd("Q", as_matrix("Q", Q, (n, n)))
        R = check_symmetric_pd("R", as_matrix("R", R, (m, m)))
        S_f = check_symmetric_psd("S_f", as_matrix("S_f", S_f, (n, n)))
        self.z_f = as_vector("z_f", z_f, n)
        self.t_f = as_float("t_f", t_f, positive=True, unit="s")
        self.sample_time = as_float("dt", dt, positive=True, unit="s")
        self.n_samples = max(1, int(round(self.t_f / self.sample_time)))
        lengths = _block_lengths(block, self.n_samples)
        self.block = max(lengths)
        check_every = None if check_every is None else as_int("check_every", check_every, minimum=1)
        x_eq, u_eq = _pair(eq, ("x", "u"))
        self.x_eq = as_vector("x_eq", x_eq, n)
        self.u_eq = as_vector("u_eq", u_eq, m, broadcast=True)
        u_min, u_max = _pair(limits, ("u_min", "u_max"))
        self.u_min, self.u_max = check_bounds("u_min", u_min, "u_max", u_max, m, inside=("u_eq", self.u_eq))
        self.x_min, _ = check_bounds("x_min", x_min, "x_max", None, n, inside=("x_eq", self.x_eq))
        reg = as_float("q_regularization", q_regularization, nonnegative=True)
        self.inner = check_choice("inner", inner, ("lqr", "terminal_lq"))
        if self.inner == "terminal_lq" and K is not None:
            raise ParameterError("`K` applies to `inner`='lqr' only; the terminal LQ law is designed from `inner_weights`.")
        opts = settings(as_float("eps_abs", eps_abs, positive=True), as_float("eps_rel", eps_rel, nonnegative=True),
                        as_bool("polish", polish), as_int("max_iter", max_iter, minimum=1))
        D = _scale("state_scale", state_scale, np.diag(Q), n)
        S = _scale("control_scale", control_scale, np.diag(R), m)
        Ad, Bd = zoh(A, B, self.sample_time)
        Qd, Rd, Nd = discretize_cost(A, B, Q + reg * np.eye(n), R, self.sample_time)
        N = self.n_samples
        if self.inner == "lqr":
            self._K = np.broadcast_to(self._inner_gain(K, inner_weights, A, B, Ad, Bd, Q, R), (N, m, n))
            self._k = np.zeros((N, m))
        else:
            Qi, Ri = (Q, R) if inner_weights is None else _weights_pair(inner_weights, n, m)
            self._K, self._k = _terminal_lq(Ad, Bd, *discretize_cost(A, B, Qi + reg * np.eye(n), Ri, self.sample_time),
                                            S_f, self.z_f, N)
        self.K = readonly(self._K[0])
        W = np.block([[Qd, Nd], [Nd.T, Rd]])
        self.block_lengths = tuple(lengths)
        self.n_blocks = len(lengths)
        self._starts = np.concatenate([[0], np.cumsum(lengths)]).astype(int)
        cache: dict = {}
        blocks = []
        for i, L in enumerate(lengths):
            a = self._starts[i]
            key = L if self.inner == "lqr" else i  # a constant gain repeats the blocks of one length
            if key not in cache:
                cache[key] = block_model(Ad, Bd, self._K[a : a + L], self._k[a : a + L], W, np.arange(0, L, check_every or L))
            blocks.append(cache[key])
        t0 = time.perf_counter()
        self._qp = BlockQP(blocks, S_f, self.z_f, (self.u_min - self.u_eq, self.u_max - self.u_eq), self.x_min - self.x_eq,
                           D, S, opts)
        w, y, _, ok = self._qp.solve_accurately(0, np.zeros(n), _NOMINAL_EPS, _NOMINAL_MAX_ITER)
        self._nominal = (w, y) if ok else None
        self.setup_time = time.perf_counter() - t0
        self.reset()

    def _inner_gain(self, K, inner_weights, A, B, Ad, Bd, Q, R) -> np.ndarray:
        """The validated inner gain: given (checked for a stable sampled loop) or the sampled LQR."""
        m, n = B.shape[1], B.shape[0]
        if K is None:
            if inner_weights is None:
                return sampled_lqr_gain(A, B, Q, R, self.sample_time)
            return sampled_lqr_gain(A, B, *_weights_pair(inner_weights, n, m), self.sample_time)
        K = check_finite("K", as_matrix("K", K, (m, n)))
        rho = float(np.max(np.abs(np.linalg.eigvals(Ad - Bd @ K))))
        if rho >= 1.0:
            raise ControlDesignError(f"`K` must stabilise the loop sampled at `dt` = {self.sample_time:g} s; "
                                     f"got spectral radius {rho:.4g} of A_d − B_d K. Hint: sampled_lqr_gain(A, B, Q, R, dt).")
        return K

    def reset(self) -> None:
        """Forget the history and the plan; the next call starts the maneuver from block 0."""
        self.steps: list[MPCStep] = []
        self.corrections: list[np.ndarray] = []
        self.cpu_times: list[float] = []
        self._block = -1
        self._c = np.zeros(self.u_eq.size)
        self._last: tuple[int, np.ndarray, np.ndarray] | None = None  # (block, w, y) of the last solved QP

    def _plan(self, w: np.ndarray, j: int) -> tuple[np.ndarray, np.ndarray]:
        """Absolute block-boundary deviations X (H + 1, n) and corrections C (H, m) of blocks j.. in `w`."""
        qp = self._qp
        X = np.vstack([w[qp.block_slice(i)[0]] for i in range(j, self.n_blocks + 1)]) * qp.D
        C = np.vstack([w[qp.block_slice(i)[1]] for i in range(j, self.n_blocks)]) * qp.S
        return X, C

    def _solve_block(self, j: int, x: np.ndarray) -> None:
        """Solve the QP of blocks j.. from `x` and set the correction of block j."""
        t0, c0 = time.perf_counter(), time.thread_time()
        qp, n, m = self._qp, self.x_eq.size, self.u_eq.size
        warm = self._nominal if self._last is None else None  # the first QP: from the nominal plan (module notes)
        if self._last is not None and self._last[0] == j - 1:  # the last plan without its first block
            _, w, y = self._last
            w = w.copy()
            w[qp.block_slice(j - 1)[0]] = 0.0
            w[qp.block_slice(j - 1)[1]] = 0.0
            warm = (w, y)
        dx0 = x - self.x_eq
        w, y, info, ok = qp.solve(j, dx0, warm)
        H = self.n_blocks - j
        if ok:
            self._last = (j, w, y)
            X, C = self._plan(w, j)
            c = C[0]
            a = self._starts[j:-1]
            pred_u = self.u_eq + C - np.einsum("kij,kj->ki", self._K[a], X[:-1]) + self._k[a]
            pred_x, cost = X + self.x_eq, 2.0 * float(info.obj_val) + float(qp.constants[j])
        else:
            c = self._fallback(j)
            pred_x, pred_u, cost = np.full((H + 1, n), np.nan), np.full((H, m), np.nan), math.nan
        self._c = c
        self.corrections.append(c.copy())
        a = self._starts[j]
        u = np.clip(self.u_eq - self._K[a] @ dx0 + self._k[a] + c, self.u_min, self.u_max)
        self.steps.append(MPCStep(u=u, success=ok, status=str(info.status), iterations=int(info.iter),
                                  solve_time=time.perf_counter() - t0, predicted_x=pred_x, predicted_u=pred_u, cost=cost,
                                  state_constrained=bool(np.isfinite(self.x_min).any())))
        self.cpu_times.append(time.thread_time() - c0)

    def _fallback(self, j: int) -> np.ndarray:
        """The correction of block j from the last solved plan (zero when there is none)."""
        if self._last is None:
            return np.zeros(self.u_eq.size)
        return self._last[1][self._qp.block_slice(j)[1]] * self._qp.S

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        """Controller interface of the closed-loop simulation: the absolute input at sample time `t`.

        Parameters
        ----------
        t : float
            Simulation time (s); the sample index is ``round(t / dt)``, at most ``n_samples − 1``.
        x : ndarray, shape (n,)
            Measured absolute state (SI units).

        Returns
        -------
        ndarray, shape (m,)
            ``u_eq − K (x − x_eq) + c`` clipped to the limits; at the first sample of a block the QP
            is solved first (a new entry of :attr:`steps`).
        """
        x = as_vector("x", x, self.x_eq.size)
        k = min(int(round(float(t) / self.sample_time)), self.n_samples - 1)
        j = int(np.searchsorted(self._starts, k, side="right") - 1)
        if j != self._block:
            self._solve_block(j, x)
            self._block = j
        return np.clip(self.u_eq - self._K[k] @ (x - self.x_eq) + self._k[k] + self._c, self.u_min, self.u_max)

    def active(self, st: MPCStep) -> list[str]:
        """The constraints a step's plan touches: ``"control_bounds"`` and/or ``"slack"``.

        Parameters
        ----------
        st : MPCStep
            A step of this controller.

        Returns
        -------
        list of str
            ``"control_bounds"`` when a planned block-start input is within 1e-6 of a bound (input
            units), ``"slack"`` when a predicted state with a finite `x_min` is within 1e-6 of it.
        """
        names = []
        if st.success and np.any(np.isclose(st.predicted_u, self.u_min, rtol=0, atol=1e-6)
                                 | np.isclose(st.predicted_u, self.u_max, rtol=0, atol=1e-6)):
            names.append("control_bounds")
        bounded = np.isfinite(self.x_min)
        if st.success and np.any(st.predicted_x[1:, bounded] - self.x_min[bounded] <= 1e-6):
            names.append("slack")
        return names


def _terminal_lq(Ad, Bd, Qd, Rd, Nd, S_f, z_f, N: int) -> tuple[np.ndarray, np.ndarray]:
    """Gains and feedforward of the sampled terminal LQ problem: ``δu_k = −K_k δx_k + k_k`` (k = 0..N−1).

    Backward recursion of the value ``δxᵀP_k δx + 2 p_kᵀδx`` from ``P_N = S_f``, ``p_N = −S_f z_f``:
    ``G = R_d + B_dᵀP B_d``, ``K = G⁻¹(B_dᵀP A_d + N_dᵀ)``, ``k = −G⁻¹B_dᵀp``,
    ``P ← Q_d + A_dᵀP A_d − (A_dᵀP B_d + N_d) K``, ``p ← (A_d − B_d K)ᵀ p``.
    """
    n, m = Bd.shape
    K, k = np.empty((N, m, n)), np.empty((N, m))
    P, p = np.array(S_f, dtype=float), -(S_f @ z_f)
    for i in range(N - 1, -1, -1):
        G = Rd + Bd.T @ P @ Bd
        K[i] = np.linalg.solve(G, Bd.T @ P @ Ad + Nd.T)
        k[i] = -np.linalg.solve(G, Bd.T @ p)
        P = Qd + Ad.T @ P @ Ad - (Ad.T @ P @ Bd + Nd) @ K[i]
        P = 0.5 * (P + P.T)
        p = (Ad - Bd @ K[i]).T @ p
    return K, k


def shrinking_blocks(n_samples: int, n_blocks: int) -> tuple[int, ...]:
    """Block lengths that shrink toward the end: each block a fixed fraction of the samples to go (at least 1).

    Early blocks are long (the slow libration needs few moves) and the last ones a sample or two, so
    the plan is re-solved often where the terminal miss is decided.

    Parameters
    ----------
    n_samples : int
        Samples of the maneuver (>= 1).
    n_blocks : int
        Number of blocks, 1..n_samples.

    Returns
    -------
    tuple of int
        ``n_blocks`` positive lengths, non-increasing, summing to `n_samples`.
    """
    n_samples = as_int("n_samples", n_samples, minimum=1)
    n_blocks = as_int("n_blocks", n_blocks, minimum=1)
    if n_blocks > n_samples:
        raise ParameterError(f"`n_blocks` must be at most `n_samples` = {n_samples}; got {n_blocks}.")

    def split(f: float) -> list[int]:
        out, rest = [], n_samples
        while rest > 0:
            out.append(min(rest, max(1, math.ceil(f * rest))))
            rest -= out[-1]
        return out

    lo, hi = 0.0, 1.0  # the count falls as the fraction grows: bisect for the largest fraction giving n_blocks
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if len(split(mid)) >= n_blocks else (lo, mid)
    out = split(lo)
    while len(out) > n_blocks:  # merge the two last (shortest) blocks when the count cannot be hit exactly
        out[-2:] = [out[-2] + out[-1]]
    return tuple(out)


def _weights_pair(inner_weights, n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """The validated ``(Q_inner, R_inner)``."""
    if not (isinstance(inner_weights, tuple) and len(inner_weights) == 2):
        raise ParameterError(f"`inner_weights` must be a pair (Q_inner, R_inner) or None; got {type(inner_weights).__name__}.")
    Qi = check_symmetric_psd("inner_weights[0]", as_matrix("inner_weights[0]", inner_weights[0], (n, n)))
    return Qi, check_symmetric_pd("inner_weights[1]", as_matrix("inner_weights[1]", inner_weights[1], (m, m)))


def _block_lengths(block, n_samples: int) -> list[int]:
    """Validated block lengths: a uniform `block` (the last one shorter) or the given sequence."""
    if np.ndim(block) == 0:
        b = as_int("block", block, minimum=1)
        return [b] * (n_samples // b) + ([n_samples % b] if n_samples % b else [])
    lengths = [as_int("block", v, minimum=1) for v in np.asarray(block).ravel()]
    if sum(lengths) != n_samples:
        raise ParameterError(f"`block` lengths must sum to n_samples = {n_samples} (round(t_f / dt)); got {sum(lengths)}.")
    return lengths


def _scale(name: str, value: ArrayLike | None, diag: np.ndarray, size: int) -> np.ndarray:
    """Positive finite scales: given, or ``1/sqrt(diag)`` where diag > 0 and 1 elsewhere."""
    if value is None:
        return np.where(diag > 0, 1.0 / np.sqrt(np.where(diag > 0, diag, 1.0)), 1.0)
    v = as_vector(name, value, size, broadcast=True)
    if not (np.isfinite(v).all() and (v > 0).all()):
        raise ParameterError(f"`{name}` entries must be positive and finite; got {v}.")
    return v
