"""Benchmark of the OSQP linear MPC: step time, tolerance needed for 1 % input accuracy, baselines.

Question: how long does one :class:`tether_ocp.mpc.LinearMPC` step take on the one-segment
tether model (12 states, 3 aerodynamic inputs, |δ| <= 0.35 rad, 10 s samples) for horizons 20,
50 and 100, compared with solving the same QP by Ipopt each step (warm-started, via CasADi) and
with the LQR gain product u = u_eq − K (x − x_eq); and which OSQP tolerance keeps the applied
input within 1 % of its bound range of the accurate QP solution while the inputs saturate.

Setup: a closed loop of `steps` samples on the exact ZOH discretization of the linear model (the
plant equals the prediction model, so timing is not blurred by model error; note that this also
makes LinearMPC's shifted warm start exact wherever the plan's last move is unsaturated, so with
model error expect more iterations per step than here), started from a
disturbance whose (unconstrained) LQR move is `kick_factor` x the deflection limit and kicked by a
second one halfway, so the inputs saturate part of the time. Weights: Bryson's rule
Q = diag(1/x_scale²), R = I/0.35²; Riccati terminal weight; the state bound ε ≥ 0 on the tether
stretch. The "accurate" input is Ipopt's solution (tol 1e-10) of the same QP at the same state.
A last, harder run (LQR demand 2x) drives ε to its bound, to show what an active state bound costs.

Targets (from the project brief): median <= 1 ms at horizon 20 and <= 3 ms at 100; 95th percentile
<= 3x median; >= 20x faster than Ipopt per step; at a tolerance meeting the 1 % accuracy.

Second part, the pre-stabilised MPC (:class:`tether_ocp.prestabilised_mpc.PrestabilisedMPC`, issue 12):
the six aero cases of the constraint-ablation study (maneuver_1, maneuver_2, fast_2deg at +-10 and
+-20 deg) flown on the *nonlinear* model, u = u_eq - K (x - x_eq) + c sampled every 2 s (K: the
sampled LQR of Bryson's weights on attitude and body rates, the index's on the tether states), with the
correction c held over 30 blocks per maneuver (block = t_f / 30: 66.7 s, 100 s, 33.3 s), bounds on
the total input at every block start, OSQP at the defaults (eps 1e-4, polishing). Per QP step: thread CPU time
(median, p95; the least of R identical runs, which the deterministic settings make identical) and
the applied input's error against the same QP solved at eps 1e-10 with polishing (% of the bound
range), next to the closed loop's miss and cost and the saturated terminal LQ law's. Targets:
median <= 5 ms, input error <= 1 %. ``--quick`` runs only this part on two cases, once (< 1 min).

Run: ``.venv/bin/python bench/mpc.py`` (the paper model when ``tether_ocp.build_model`` exists,
else the synthetic stand-in), ``--stand-in`` to force the stand-in, ``--steps N``, ``--repeats R``,
``--quick``.
Prints tables; writes nothing. Step times are wall clock (``perf_counter``) and thread CPU time
(``thread_time``). The latter is less sensitive to other processes sharing the machine, not
immune (shared cores and caches slow a thread down too), so each timed run is repeated R times
(default 3; OSQP: a fresh LinearMPC each time, Ipopt: the same solver, its warm start reset) and
each step's time is the least of the R, which removes most of that interference from both alike.
The Ipopt baseline is built once per horizon and only called per step, warm-started from the
previous step's primal-dual solution as is (warm-starting it from the shifted plan instead, as
LinearMPC does, made it slower when tried).
"""

from __future__ import annotations

import argparse
import inspect
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg

from tether_ocp.discretize import discretize_zoh
from tether_ocp.mpc import LinearMPC

HORIZONS = (20, 50, 100)
EPS_SWEEP = (1e-3, 1e-4, 3e-5, 1e-5)  # eps_abs = eps_rel; 1e-3 is OSQP's default
DEFAULT_EPS = inspect.signature(LinearMPC).parameters["eps_abs"].default
ACCURACY_TARGET = 0.01  # of the input bound range
DEFLECTION_LIMIT = 0.35  # rad


@dataclass(frozen=True)
class Case:
    """A linear model with its operating point, weights, bounds and closed-loop disturbances."""

    name: str
    A: np.ndarray
    B: np.ndarray
    x_eq: np.ndarray
    u_eq: np.ndarray
    x_min: np.ndarray
    x_scale: np.ndarray
    dt: float
    kick_states: tuple[int, ...]
    kick_factor: float

    @property
    def Q(self) -> np.ndarray:
        return np.diag(1.0 / self.x_scale**2)

    @property
    def R(self) -> np.ndarray:
        return np.eye(self.B.shape[1]) / DEFLECTION_LIMIT**2


# ---------------------------------------------------------------- models
def stand_in_case() -> Case:
    """Synthetic 12-state, 3-input stand-in for the one-segment tether model (delete once the paper model runs).

    Six lightly damped mode pairs at 2e-3 (slightly unstable), 2.2e-3, 1.6e-2 (slightly unstable),
    5e-2, 0.1 and 0.14 rad/s, mixed by a near-orthogonal similarity and scaled to SI-like state
    magnitudes (angles ~1e-2 rad, stretch ~1 m, velocities ~0.1 m/s, rates ~1e-3 rad/s).
    """
    rng = np.random.default_rng(3)
    pairs = [(2.0e-3, 2e-5), (2.2e-3, -1e-5), (1.6e-2, 1e-4), (5e-2, -2.5e-3), (0.10, -2e-3), (0.14, -3e-3)]
    Am = np.zeros((12, 12))
    for i, (w, s) in enumerate(pairs):
        Am[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = [[s, w], [-w, s]]
    T, _ = np.linalg.qr(rng.standard_normal((12, 12)))
    T = T @ (np.eye(12) + 0.05 * rng.standard_normal((12, 12)))
    x_scale = np.array([1e-2, 1e-2, 1.0, 1e-2, 1e-2, 1e-2, 0.1, 0.1, 0.1, 1e-3, 1e-3, 1e-3])
    S = np.diag(x_scale) @ T
    A = S @ Am @ np.linalg.inv(S)
    B = S @ (rng.standard_normal((12, 3)) * np.repeat([1e-3, 1e-3, 3e-3, 3e-3, 5e-3, 5e-3], 2)[:, None])
    x_eq = np.zeros(12)
    x_eq[2] = 5.0  # a stretched tether, so that ε >= 0 can be imposed
    x_min = np.full(12, -np.inf)
    x_min[2] = 0.0
    return Case("stand-in (synthetic 12-state)", A, B, x_eq, np.zeros(3), x_min, x_scale, 10.0,
                kick_states=tuple(range(12)), kick_factor=1.5)


def paper_case() -> Case:
    """The one-segment tether model of No & Cochran (1994), aerodynamic control, via the package API.

    Weights: the package's Bryson limits (:func:`tether_ocp.weights.max_state_vector`). The kicks
    are libration disturbances (tether angles φ1, θ1 and rates v1, v2): the aerodynamic surfaces
    barely reach the attitude states at 10 s sampling, so only a libration makes them saturate.
    A 1.5x LQR demand is about half a degree of tether angle with ~80 m/s (8e-4 rad/s) of swing rate,
    slightly beyond what |δ| <= 0.35 rad can recover (~60-80 m/s in the linear model, for clipped
    LQR and MPC alike): the loop saturates often and drifts slowly, which is fine for timing.
    """
    from tether_ocp import build_model, find_equilibrium, linearize, paper_1994
    from tether_ocp.weights import max_state_vector

    model = build_model(paper_1994(), n_segments=1, control="aero")
    eq = find_equilibrium(model)
    lin = linearize(model, eq)
    x_min = np.full(model.nx, -np.inf)
    x_min[model.idx_eps(1)] = 0.0  # tether slack constraint ε ≥ 0 (absolute)
    kick = (model.idx_phi(1), model.idx_theta(1), model.idx_v(1, 1), model.idx_v(1, 2))
    return Case("paper 1994, n=1, aero", np.asarray(lin.A), np.asarray(lin.B), np.asarray(eq.x), np.asarray(eq.u),
                x_min, max_state_vector(model, eq.x), 10.0, kick_states=kick, kick_factor=1.5)


def load_case(force_stand_in: bool) -> Case:
    if not force_stand_in:
        try:
            return paper_case()
        except ImportError as exc:  # before the model API existed
            print(f"(paper model unavailable: {exc}; using the stand-in)")
    return stand_in_case()


# ---------------------------------------------------------------- controllers
def lqr_gain(case: Case) -> np.ndarray:
    Ad, Bd = discretize_zoh(case.A, case.B, case.dt)
    P = scipy.linalg.solve_discrete_are(Ad, Bd, case.Q, case.R)
    return np.linalg.solve(case.R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)


def make_mpc(case: Case, horizon: int, **options) -> LinearMPC:
    u_lim = np.full(case.B.shape[1], DEFLECTION_LIMIT)
    return LinearMPC(case.A, case.B, case.Q, case.R, dt=case.dt, horizon=horizon, x_eq=case.x_eq, u_eq=case.u_eq,
                     u_min=case.u_eq - u_lim, u_max=case.u_eq + u_lim, x_min=case.x_min, **options)


class IpoptQP:
    """The MPC's QP written with CasADi and solved by Ipopt, warm-started from the previous solution.

    Ipopt is told the problem is a QP (constant Hessian and Jacobians) and warm-started from the
    previous primal-dual solution with small bound pushes; `tol` 1e-10 for the accuracy reference,
    Ipopt's default 1e-8 for the timing baseline.
    """

    def __init__(self, mpc: LinearMPC, tol: float = 1e-10) -> None:
        n, m, N = mpc.n_states, mpc.n_inputs, mpc.horizon
        X, U, x0 = ca.SX.sym("X", n, N + 1), ca.SX.sym("U", m, N), ca.SX.sym("x0", n)
        Q, R, P, Ad, Bd = (ca.DM(a) for a in (mpc.Q, mpc.R, mpc.terminal_cost, mpc.Ad, mpc.Bd))
        J = sum(ca.bilin(Q, X[:, k]) + ca.bilin(R, U[:, k]) for k in range(N)) + ca.bilin(P, X[:, N])
        g = [X[:, 0] - x0] + [X[:, k + 1] - Ad @ X[:, k] - Bd @ U[:, k] for k in range(N)]
        w = ca.vertcat(ca.vec(X), ca.vec(U))
        opts = {"print_time": False, "ipopt": {
            "print_level": 0, "sb": "yes", "hessian_constant": "yes", "jac_c_constant": "yes", "jac_d_constant": "yes",
            "warm_start_init_point": "yes", "warm_start_bound_push": 1e-9, "warm_start_mult_bound_push": 1e-9,
            "mu_init": 1e-4, "tol": tol,
        }}
        self.solver = ca.nlpsol("mpc_qp", "ipopt", {"x": w, "p": x0, "f": J, "g": ca.vertcat(*g)}, opts)
        lo_x = np.tile(np.where(np.isfinite(mpc.x_min), mpc.x_min - mpc.x_eq, -np.inf), (N + 1, 1))
        lo_x[0] = -np.inf  # the measured state is not constrained
        hi_x = np.full((N + 1, n), np.inf)
        self.lbx = np.concatenate([lo_x.ravel(), np.tile(mpc.u_min - mpc.u_eq, N)])
        self.ubx = np.concatenate([hi_x.ravel(), np.tile(mpc.u_max - mpc.u_eq, N)])
        self.n_g = (N + 1) * n
        self.mpc, self.warm = mpc, None

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, int, bool]:
        mpc = self.mpc
        args = dict(p=x - mpc.x_eq, lbx=self.lbx, ubx=self.ubx, lbg=np.zeros(self.n_g), ubg=np.zeros(self.n_g))
        if self.warm is not None:
            args.update(self.warm)
        sol = self.solver(**args)
        self.warm = dict(x0=sol["x"], lam_x0=sol["lam_x"], lam_g0=sol["lam_g"])
        du = np.asarray(sol["x"]).ravel()[(mpc.horizon + 1) * mpc.n_states :][: mpc.n_inputs]
        stats = self.solver.stats()
        return mpc.u_eq + du, int(stats["iter_count"]), bool(stats["success"])


# ---------------------------------------------------------------- closed loop
def disturbances(case: Case, K: np.ndarray, factor: float) -> tuple[np.ndarray, np.ndarray]:
    """Two random deviations of the states `case.kick_states` whose LQR moves are `factor` x the limit."""
    rng = np.random.default_rng(0)
    out = []
    for _ in range(2):
        d = np.zeros(case.x_scale.size)
        d[list(case.kick_states)] = case.x_scale[list(case.kick_states)] * rng.standard_normal(len(case.kick_states))
        out.append(d * (factor * DEFLECTION_LIMIT / np.max(np.abs(K @ d))))
    return out[0], out[1]


@dataclass(frozen=True)
class Run:
    wall: np.ndarray  # s per step
    cpu: np.ndarray
    u: np.ndarray  # (steps, m)
    x: np.ndarray  # (steps, n) states at which each move was computed
    iterations: np.ndarray
    success: np.ndarray
    saturated: np.ndarray


def closed_loop(case: Case, control, steps: int, kicks) -> Run:
    """Drive the ZOH plant with `control(x) -> (u, iterations, success)` and time each call."""
    Ad, Bd = discretize_zoh(case.A, case.B, case.dt)
    x = case.x_eq + kicks[0]
    wall, cpu, us, xs, its, ok = [], [], [], [], [], []
    for k in range(steps):
        if k == steps // 2:
            x = x + kicks[1]
        c0, w0 = time.thread_time(), time.perf_counter()
        u, it, success = control(x)
        wall.append(time.perf_counter() - w0)
        cpu.append(time.thread_time() - c0)
        us.append(u), xs.append(x), its.append(it), ok.append(success)
        x = case.x_eq + Ad @ (x - case.x_eq) + Bd @ (u - case.u_eq)
    us = np.array(us)
    sat = np.any(np.abs(us - case.u_eq) > DEFLECTION_LIMIT * (1 - 1e-6), axis=1)
    return Run(np.array(wall), np.array(cpu), us, np.array(xs), np.array(its), np.array(ok), sat)


def replay(solver: IpoptQP, states: np.ndarray) -> Run:
    """Solve at the given states in order (warm-started from one to the next), timing each solve."""
    wall, cpu, us, ok = [], [], [], []
    for x in states:
        c0, w0 = time.thread_time(), time.perf_counter()
        u, _, success = solver(x)
        wall.append(time.perf_counter() - w0), cpu.append(time.thread_time() - c0), us.append(u), ok.append(success)
    n = len(states)
    return Run(np.array(wall), np.array(cpu), np.array(us), states, np.zeros(n), np.array(ok), np.zeros(n, bool))


def fastest_of(runs: list[Run]) -> Run:
    """Per-step minimum of the times of repeated identical runs (same states, same moves): the
    interference of other processes on this shared machine only ever adds time."""
    first = runs[0]
    for r in runs[1:]:
        assert np.array_equal(r.u, first.u) and np.array_equal(r.iterations, first.iterations), "runs differ"
    return Run(np.min([r.wall for r in runs], axis=0), np.min([r.cpu for r in runs], axis=0), first.u, first.x,
               first.iterations, first.success, first.saturated)


def mpc_control(mpc: LinearMPC):
    def control(x):
        s = mpc.step(x)
        return s.u, s.iterations, s.success
    return control


def accuracy_run(case: Case, mpc: LinearMPC, ipopt: "IpoptQP", steps: int, kicks) -> tuple[Run, np.ndarray, Run]:
    """Closed loop with `mpc`; at every state also solve the QP with Ipopt: (run, input error, Ipopt timings)."""
    ipopt.warm = None
    ref_u, ref_wall, ref_cpu, ref_ok = [], [], [], []

    def control(x):
        s = mpc.step(x)
        c0, w0 = time.thread_time(), time.perf_counter()
        u, _, ok = ipopt(x)
        ref_wall.append(time.perf_counter() - w0), ref_cpu.append(time.thread_time() - c0)
        ref_u.append(u), ref_ok.append(ok)
        return s.u, s.iterations, s.success

    r = closed_loop(case, control, steps, kicks)
    err = np.max(np.abs(r.u - np.array(ref_u)), axis=1) / (2 * DEFLECTION_LIMIT)
    ri = Run(np.array(ref_wall), np.array(ref_cpu), np.array(ref_u), r.x, np.zeros(steps), np.array(ref_ok), r.saturated)
    return r, err, ri


def ms(a: np.ndarray) -> str:
    return f"{1e3 * np.median(a):7.3f} {1e3 * np.percentile(a, 95):7.3f} {1e3 * np.max(a):8.2f}"


# ---------------------------------------------------------------- main
def run(case: Case, steps: int, slack_factor: float | None = 2.0, repeats: int = 3) -> dict:
    """Tolerance sweep, timing table and targets; returns the numbers as a dict (also printed)."""
    K = lqr_gain(case)
    kicks = disturbances(case, K, case.kick_factor)
    summary = {"case": case.name, "steps": steps, "repeats": repeats, "default_eps": DEFAULT_EPS, "sweep": {}, "horizons": {}}
    print(f"\n== {case.name}: {steps} closed-loop steps of {case.dt:g} s, |u - u_eq| <= {DEFLECTION_LIMIT} rad,"
          f" kicks at steps 0 and {steps // 2} with LQR demand {case.kick_factor:g}x the limit")
    print("   kick / x_scale at the kicked states:", np.array2string(
        kicks[0][list(case.kick_states)] / case.x_scale[list(case.kick_states)], precision=2))

    # ---- accuracy against Ipopt at the states each OSQP run visits
    print("\n-- tolerance sweep (eps_abs = eps_rel = eps): |u - u_accurate|inf over the run, % of the bound range;"
          " accurate = Ipopt (tol 1e-10), same QP, same states")
    print("horizon      eps   max err %  p95 err %  worst step  iters med/max  saturated  failures  Ipopt ok")
    for N in HORIZONS:
        ipopt = IpoptQP(make_mpc(case, N))
        for eps in EPS_SWEEP:
            r, err, ri = accuracy_run(case, make_mpc(case, N, eps_abs=eps, eps_rel=eps), ipopt, steps, kicks)
            print(f"{N:7d}  {eps:7.0e}   {100 * err.max():8.3f}  {100 * np.percentile(err, 95):8.3f}  {int(err.argmax()):9d}"
                  f"   {int(np.median(r.iterations)):5d}/{int(r.iterations.max()):5d}   {int(r.saturated.sum()):8d}"
                  f"  {int((~r.success).sum()):8d}  {int(ri.success.sum()):4d}/{steps}")
            summary["sweep"][(N, eps)] = float(err.max())

    # ---- timing at the package default tolerance (clean runs, nothing interleaved)
    clip = lambda u: np.clip(u, case.u_eq - DEFLECTION_LIMIT, case.u_eq + DEFLECTION_LIMIT)
    lqr = fastest_of([closed_loop(case, lambda x: (clip(case.u_eq - K @ (x - case.x_eq)), 0, True), steps, kicks)
                      for _ in range(repeats)])
    print(f"\n-- step time [ms]: median, 95th percentile, worst; OSQP at the LinearMPC default eps = {DEFAULT_EPS:g};"
          " Ipopt (default tol 1e-8) on the same QP at the same states, warm-started from the previous step's solution;"
          f" each step's time is the least of {repeats} identical runs (a fresh LinearMPC / a reset Ipopt each run)")
    print("horizon | OSQP CPU                | OSQP wall               | Ipopt CPU               | Ipopt wall              |"
          " Ipopt/OSQP CPU  wall  p95/med  iters med/max  sat  full QP  OSQP/LQR")
    for N in HORIZONS:
        runs = []
        for _ in range(repeats):
            mpc = make_mpc(case, N)
            runs.append(closed_loop(case, mpc_control(mpc), steps, kicks))
        r = fastest_of(runs)
        ipopt = IpoptQP(make_mpc(case, N), tol=1e-8)  # built once; only called (and warm-started) per step
        replays = []
        for _ in range(repeats):
            ipopt.warm = None
            replays.append(replay(ipopt, r.x))
        ri = fastest_of(replays)
        ratio = np.median(ri.cpu) / np.median(r.cpu)
        ratio_wall = np.median(ri.wall) / np.median(r.wall)
        spread = np.percentile(r.cpu, 95) / np.median(r.cpu)
        n_full = sum(s.state_constrained for s in mpc.history)
        print(f"{N:7d} | {ms(r.cpu)} | {ms(r.wall)} | {ms(ri.cpu)} | {ms(ri.wall)} | {ratio:14.1f} {ratio_wall:5.1f}  {spread:7.2f}"
              f"  {int(np.median(r.iterations)):5d}/{int(r.iterations.max()):5d}  {int(r.saturated.sum()):3d}  {n_full:7d}"
              f"  {np.median(r.cpu) / np.median(lqr.cpu):8.0f}")
        summary["horizons"][N] = dict(
            max_input_error=summary["sweep"][(N, DEFAULT_EPS)],
            osqp_cpu_median=float(np.median(r.cpu)), osqp_cpu_p95=float(np.percentile(r.cpu, 95)),
            osqp_cpu_max=float(r.cpu.max()), osqp_wall_median=float(np.median(r.wall)),
            osqp_wall_p95=float(np.percentile(r.wall, 95)), ipopt_cpu_median=float(np.median(ri.cpu)),
            ipopt_wall_median=float(np.median(ri.wall)), ipopt_failures=int((~ri.success).sum()), ipopt_ratio=float(ratio),
            ipopt_ratio_wall=float(ratio_wall), p95_over_median=float(spread),
            p95_over_median_wall=float(np.percentile(r.wall, 95) / np.median(r.wall)),
            lqr_ratio=float(np.median(r.cpu) / np.median(lqr.cpu)),
            saturated_steps=int(r.saturated.sum()), osqp_failures=int((~r.success).sum()), full_qp_steps=int(n_full),
        )
    print(f"LQR gain product u = u_eq - K (x - x_eq), clipped: median {1e6 * np.median(lqr.cpu):.1f} us CPU,"
          f" {1e6 * np.median(lqr.wall):.1f} us wall, worst {1e6 * lqr.cpu.max():.1f} us CPU (OSQP/LQR: last column)")
    summary["lqr_cpu_median"] = float(np.median(lqr.cpu))

    # ---- what an active state bound costs
    if slack_factor is not None:
        hard = disturbances(case, K, slack_factor)
        print(f"\n-- harder run (LQR demand {slack_factor:g}x the limit) at the default eps: is the state bound"
              " reached (full QP = steps that needed the QP with its rows), and what does that cost")
        print("horizon | OSQP CPU                | iters med/p95/max   | full QP  failures  min x - x_min")
        for N in HORIZONS:
            mpc = make_mpc(case, N)
            r = closed_loop(case, mpc_control(mpc), steps, hard)
            margin = np.min(np.where(np.isfinite(case.x_min), r.x - case.x_min, np.inf))
            print(f"{N:7d} | {ms(r.cpu)} | {int(np.median(r.iterations)):5d} {int(np.percentile(r.iterations, 95)):5d}"
                  f" {int(r.iterations.max()):5d}   | {sum(s.state_constrained for s in mpc.history):5d}"
                  f"  {int((~r.success).sum()):6d}    {margin:.3g}")

    print(f"\n-- targets (CPU time; wall clock is shown above and suffers from other processes on this machine)")
    h = summary["horizons"]
    checks = [
        ("median <= 1 ms at horizon 20", h[20]["osqp_cpu_median"] <= 1e-3),
        ("median <= 3 ms at horizon 100", h[100]["osqp_cpu_median"] <= 3e-3),
        ("p95 <= 3x median, all horizons", all(v["p95_over_median"] <= 3 for v in h.values())),
        (">= 20x faster than Ipopt per step, all horizons", all(v["ipopt_ratio"] >= 20 for v in h.values())),
        ("... and in wall-clock time (not a target: shared machine)", all(v["ipopt_ratio_wall"] >= 20 for v in h.values())),
        (f"input within 1 % of the accurate QP at eps = {DEFAULT_EPS:g}, all horizons",
         all(v["max_input_error"] <= ACCURACY_TARGET for v in h.values())),
        ("... and at OSQP's default eps = 1e-3", all(summary["sweep"][(N, 1e-3)] <= ACCURACY_TARGET for N in HORIZONS)),
    ]
    for text, ok in checks:
        print(f"  {'met    ' if ok else 'NOT met'}  {text}")
    print("  ratios per horizon:", "; ".join(
        f"{N}: Ipopt/OSQP {v['ipopt_ratio']:.1f}x CPU, {v['ipopt_ratio_wall']:.1f}x wall, p95/median {v['p95_over_median']:.2f},"
        f" OSQP/LQR {v['lqr_ratio']:.0f}x, max input error {100 * v['max_input_error']:.2f} %" for N, v in h.items()))
    return summary


# ---------------------------------------------------------------- the pre-stabilised MPC (issue 12)
PRE_CASES = tuple((mv, lim) for mv in ("maneuver_1", "maneuver_2", "fast_2deg") for lim in (10.0, 20.0))
PRE_QUICK = (("maneuver_1", 10.0), ("fast_2deg", 10.0))
PRE_MANEUVERS = {"maneuver_1": (1.0, 2000.0), "maneuver_2": (2.0, 3000.0), "fast_2deg": (2.0, 1000.0)}  # deg, t_f s
PRE_DT, PRE_BLOCKS, PRE_TIME_TARGET = 2.0, 30, 5e-3


def _pre_setup(maneuver: str, limit_deg: float):
    from tether_ocp import ActuatorLimits, build_model, find_equilibrium, linearize, paper_1994
    from tether_ocp.weights import TERMINAL_LIMITS, maneuver_weights

    model = build_model(paper_1994(), 1, "aero")
    eq = find_equilibrium(model)
    lin = linearize(model, eq)
    Qb, R, S_f = maneuver_weights(model, eq.x, TERMINAL_LIMITS)
    deg, t_f = PRE_MANEUVERS[maneuver]
    z_f = np.zeros(model.nx)
    z_f[[model.state_names.index("theta_1"), model.state_names.index("phi_1")]] = np.radians(deg)
    x_min = np.full(model.nx, -np.inf)
    x_min[model.idx_eps_all] = 0.0
    # the inner gain: the sampled LQR of Bryson's weights on the attitude and body rates (a stiff attitude loop)
    # and the index's 1e-3 x Bryson on the tether states (measured: with 1e-3 x Bryson everywhere fast_2deg at
    # +-20 deg pitches the vehicle over within 110 s; with Bryson everywhere maneuver_2 at +-10 deg misses 0.37 deg)
    Q_inner = 1e-3 * Qb
    attitude = [model.state_names.index(s) for s in ("Phi", "Theta", "Psi", "p", "q", "r")]
    Q_inner[attitude, attitude] = Qb[attitude, attitude]
    return (model, eq, lin, 1e-3 * Qb, R, S_f, z_f, t_f, ActuatorLimits.symmetric(np.radians([limit_deg] * 3)), x_min,
            (Q_inner, R))


def _closed_loop_metrics(model, eq, traj, Q, R, S_f, z_f) -> tuple[float, float]:
    from tether_ocp.metrics import quadratic_index

    dx = traj.x - eq.x
    miss = max((np.degrees(dx[-1, i] - z_f[i]) for i in (model.state_names.index("theta_1"), model.state_names.index("phi_1"))), key=abs)
    return quadratic_index(traj.t, dx, traj.u_applied - eq.u, Q, R, S_f, z_f), float(miss)


def prestabilised_case(maneuver: str, limit_deg: float, repeats: int) -> dict:
    """One aero case: the pre-stabilised MPC with its accuracy reference, timing repeats, and the saturated LQ law."""
    from tether_ocp import TimeVaryingFeedback, finite_horizon_lq, simulate
    from tether_ocp.prestabilised_mpc import PrestabilisedMPC

    model, eq, lin, Q, R, S_f, z_f, t_f, limits, x_min, inner_weights = _pre_setup(maneuver, limit_deg)
    block = int(round(t_f / PRE_DT / PRE_BLOCKS))
    make = lambda **kw: PrestabilisedMPC(lin, Q, R, S_f, z_f, eq, t_f, PRE_DT, limits, x_min, block=block,
                                         inner_weights=inner_weights, **kw)
    mpc, ref, err = make(), make(eps_abs=1e-10, eps_rel=1e-10, polish=True, max_iter=200_000), []
    solve = mpc._solve_block

    def with_reference(j, x):  # the same QP at the same state, solved accurately (its own warm start)
        solve(j, x)
        ref._solve_block(j, x)
        ref._block = j
        err.append(np.max(np.abs(mpc.steps[-1].u - ref.steps[-1].u)) / (2 * np.radians(limit_deg)))

    mpc._solve_block = with_reference
    traj = simulate(model, eq.x, t_f, mpc, dt_output=5.0, limits=limits)
    cpu = [np.array(mpc.cpu_times)]
    for _ in range(repeats - 1):  # identical runs (deterministic): each step's time is the least of them
        again = make()
        rerun = simulate(model, eq.x, t_f, again, dt_output=5.0, limits=limits)
        assert np.array_equal(rerun.x, traj.x), "a rerun differs: the MPC is not deterministic"
        cpu.append(np.array(again.cpu_times))
    cpu = np.min(cpu, axis=0)
    J, miss = _closed_loop_metrics(model, eq, traj, Q, R, S_f, z_f)
    lq = finite_horizon_lq(lin.A, lin.B, Q, R, S_f=S_f, z_f=z_f, t_f=t_f, grid_step=t_f / 400)
    lq_traj = simulate(model, eq.x, t_f, TimeVaryingFeedback.from_lq(lq, eq, limits=limits), dt_output=5.0)
    J_lq, miss_lq = _closed_loop_metrics(model, eq, lq_traj, Q, R, S_f, z_f)
    its = np.array([s.iterations for s in mpc.steps])
    return dict(maneuver=maneuver, limit_deg=limit_deg, block_s=block * PRE_DT, n_blocks=mpc.n_blocks, success=traj.success,
                solved=all(s.success for s in mpc.steps), cpu_median=float(np.median(cpu)), cpu_p95=float(np.percentile(cpu, 95)),
                wall_median=float(np.median([s.solve_time for s in mpc.steps])), its_median=int(np.median(its)), its_max=int(its.max()),
                max_err=float(max(err)), miss=miss, cost=J, max_u_deg=float(np.degrees(np.abs(traj.u_applied).max())),
                lq_miss=miss_lq, lq_cost=J_lq, lq_success=lq_traj.success, setup_s=mpc.setup_time)


def run_prestabilised(cases, repeats: int) -> list[dict]:
    """The table of the pre-stabilised MPC on the aero cases, with PASS/FAIL against the targets."""
    print(f"\n== pre-stabilised MPC (u = u_eq - K dx + c, K the sampled LQR, Bryson on attitude and rates), nonlinear closed loop: dt = {PRE_DT:g} s,"
          f" c held over {PRE_BLOCKS} blocks per maneuver, bounds at block starts, OSQP eps 1e-4 + polish; step = one QP (CPU, least of"
          f" {repeats} identical runs); error = |u - u_accurate|inf / bound range, accurate = eps 1e-10 + polish")
    print("maneuver    limit  block s | CPU med   p95 ms | wall med | its med/max | max err % | miss deg (LQ sat.)"
          "     | cost (LQ sat.)        | max|u| deg | time  err")
    rows = []
    for mv, lim in cases:
        r = prestabilised_case(mv, lim, repeats)
        ok_t, ok_e = r["cpu_median"] <= PRE_TIME_TARGET, r["max_err"] <= ACCURACY_TARGET
        miss_ok = abs(r["miss"]) <= abs(r["lq_miss"])
        print(f"{mv:10s} {lim:5.0f}  {r['block_s']:7.1f} | {1e3 * r['cpu_median']:7.2f} {1e3 * r['cpu_p95']:6.2f} | {1e3 * r['wall_median']:8.2f}"
              f" | {r['its_median']:4d}/{r['its_max']:5d} | {100 * r['max_err']:9.3f} | {r['miss']:+.4f} ({r['lq_miss']:+.4f}{'' if r['lq_success'] else '*'})"
              f" {'<=' if miss_ok else '> '} | {r['cost']:9.4g} ({r['lq_cost']:9.4g}) | {r['max_u_deg']:10.2f} |"
              f" {'PASS' if ok_t else 'FAIL'}  {'PASS' if ok_e else 'FAIL'}{'' if r['success'] and r['solved'] else '  (run or QP failed)'}")
        rows.append(r)
    print("  (* the LQ law's run stopped early; its miss is at the last state reached)")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stand-in", action="store_true", help="use the synthetic stand-in model")
    parser.add_argument("--steps", type=int, default=200, help="closed-loop samples per run (default 200)")
    parser.add_argument("--repeats", type=int, default=3,
                        help="identical timing runs; each step's time is their minimum (default 3)")
    parser.add_argument("--quick", action="store_true", help="only the pre-stabilised MPC, on two cases, one run (< 1 min)")
    args = parser.parse_args()
    t0 = time.perf_counter()
    if args.quick:
        run_prestabilised(PRE_QUICK, repeats=1)
    else:
        run(load_case(args.stand_in), args.steps, repeats=args.repeats)
        run_prestabilised(PRE_CASES, repeats=args.repeats)
    print(f"\n(total bench time {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
