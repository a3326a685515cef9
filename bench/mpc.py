"""Benchmark of the linear MPC step (DAQP default and OSQP) against dense and sparse QP baselines, over a seeded scenario set.

Question: how long does one :class:`tether_ocp.mpc.LinearMPC` step take on the one-segment tether model (12
states, 3 aerodynamic inputs, |δ| <= 0.35 rad, 10 s samples) for horizons 20, 50 and 100, with its default solver
(``solver="daqp"``: the condensed QP by DAQP) and with ``solver="osqp"`` (the sparse QP by OSQP), how close is the
first input to the exact QP solution, and how do both compare with the baselines a competent user would pick for
the *same* QP (bench/_mpc_baselines.py): the QP condensed (inputs only) and solved by DAQP directly (dual active
set, one warm ``daqp.Model``, no LinearMPC wrapper) and by CasADi's ``qpoases`` conic (hot-started), the sparse
OCP-structured QP by CasADi's ``hpipm`` conic, and by Ipopt (warm-started, told it is a QP); and with the LQR gain
product u = u_eq − K (x − x_eq).

Setup: closed loops of `steps` samples on the exact ZOH discretization of the linear model (the plant equals
the prediction model; LinearMPC's shifted warm start is then exact wherever the plan's last move is unsaturated,
so with model error expect more iterations per step), started from a libration disturbance whose (unconstrained)
LQR move is 1.5x the deflection limit and kicked by a second one, so the inputs saturate part of the time.
Scenarios (seeded): the disturbance directions (seed) and the step of the second kick (a fraction of `steps`),
SCENARIOS below. Weights: Bryson's rule, R = I/0.35²; Riccati terminal weight; the state bound ε ≥ 0 on the
tether stretch. Each LinearMPC solver runs its own closed loop; the baselines are replayed at the states the
default (DAQP) loop visited, in order (so their warm starts see the same sequence). Accuracy: the first input's error max_i |u_i − u_i,exact| as % of the bound range
(0.7 rad), u_exact the condensed QP solved by an active-set loop on its KKT system whose optimality conditions
are verified to round-off at every state (bench/_mpc_baselines.exact_input; unverified states are counted).

Timing: thread CPU time per step (``thread_time``; wall clock beside it), each step's time the least of R
identical runs (a fresh LinearMPC / a reset baseline per run) for both LinearMPC solvers and every baseline whose
median step is under 5 ms; the slower ones (mostly HPIPM and Ipopt) are timed once. Ratios (median / the default
LinearMPC's median) are taken per scenario in this same process.

Targets for the default LinearMPC (DAQP), checked in every scenario (PASS = all scenarios): median step <= 1 ms at
horizon 20 and <= 3 ms at 100; p95 <= 3x median at every horizon; first input within 1 % of the bound range of
the exact QP's; median <= LinearMPC(solver="osqp")'s median at every horizon; Ipopt median / its median >= 20.
Not targets: the OSQP path's error at its default eps and at OSQP's 1e-3.

Second part (bench/_mpc_prestabilised.py): the pre-stabilised MPC of the constraint-ablation study on its six
aero cases (step time and input error at its OSQP tolerance; targets median <= 5 ms, error <= 1 %).

Run: ``.venv/bin/python bench/mpc.py`` (the paper model; ``--stand-in`` for the synthetic stand-in),
``--steps N``, ``--repeats R``, ``--quick`` (horizon 20, three scenarios of 100 steps, one run, two
pre-stabilised cases: < 1 min). Prints tables; writes nothing. The machine's load is printed: timings on a
loaded machine are inflated, ratios in one process less so.
"""

from __future__ import annotations

import argparse
import inspect
import os
import sys
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import load_line  # noqa: E402
from _mpc_baselines import DaqpCondensed, HpipmSparse, IpoptQP, QpoasesCondensed, condense, exact_input  # noqa: E402
from _mpc_prestabilised import PRE_CASES, PRE_QUICK, run_prestabilised  # noqa: E402

from tether_ocp.discretize import discretize_zoh  # noqa: E402
from tether_ocp.mpc import LinearMPC  # noqa: E402

HORIZONS = (20, 50, 100)
SCENARIOS = ((0, 0.5), (0, 0.25), (1, 0.5), (2, 0.75), (3, 0.15))  # (disturbance seed, second kick at this share of the steps)
EPS_SWEEP = (1e-3, 1e-5)  # eps_abs = eps_rel; 1e-3 is OSQP's default; the default eps with polishing is added
DEFAULT_EPS = inspect.signature(LinearMPC).parameters["eps_abs"].default
DEFAULT, OSQP = "LinearMPC (DAQP, default)", "LinearMPC (OSQP)"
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

    model = build_model(paper_1994(), n_segments=1, control="aero")  # the default tether (lumped mass and drag)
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




# ---------------------------------------------------------------- closed loop and replays
def disturbances(case: Case, K: np.ndarray, factor: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Two seeded random deviations of the states `case.kick_states` whose LQR moves are `factor` x the limit."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(2):
        d = np.zeros(case.x_scale.size)
        d[list(case.kick_states)] = case.x_scale[list(case.kick_states)] * rng.standard_normal(len(case.kick_states))
        out.append(d * (factor * DEFLECTION_LIMIT / np.max(np.abs(K @ d))))
    return out[0], out[1]


@dataclass(frozen=True)
class Run:
    cpu: np.ndarray  # s per step (thread CPU)
    wall: np.ndarray
    u: np.ndarray  # (steps, m)
    x: np.ndarray  # (steps, n) the states at which each move was computed
    iterations: np.ndarray
    success: np.ndarray


def closed_loop(case: Case, control, steps: int, kicks, kick_at: int) -> Run:
    """Drive the ZOH plant with `control(x) -> (u, iterations, success)`, kicked at steps 0 and `kick_at`."""
    Ad, Bd = discretize_zoh(case.A, case.B, case.dt)
    x = case.x_eq + kicks[0]
    rows = []
    for k in range(steps):
        if k == kick_at:
            x = x + kicks[1]
        c0, w0 = time.thread_time(), time.perf_counter()
        u, it, ok = control(x)
        rows.append((time.thread_time() - c0, time.perf_counter() - w0, u, x, it, ok))
        x = case.x_eq + Ad @ (x - case.x_eq) + Bd @ (u - case.u_eq)
    return Run(*(np.array(c) for c in zip(*rows)))


def replay(solver, states: np.ndarray) -> Run:
    """`solver` at the given states in order (its warm start carried from one to the next), each call timed."""
    solver.reset()
    rows = []
    for x in states:
        c0, w0 = time.thread_time(), time.perf_counter()
        u, it, ok = solver(x)
        rows.append((time.thread_time() - c0, time.perf_counter() - w0, u, x, it, ok))
    return Run(*(np.array(c) for c in zip(*rows)))


def fastest_of(runs: list[Run]) -> Run:
    """Per-step minimum of the times of identical runs (interference of other processes only ever adds time)."""
    first = runs[0]
    for r in runs[1:]:
        assert np.array_equal(r.u, first.u) and np.array_equal(r.iterations, first.iterations), "runs differ"
    return Run(np.min([r.cpu for r in runs], axis=0), np.min([r.wall for r in runs], axis=0), first.u, first.x,
               first.iterations, first.success)


def mpc_control(mpc: LinearMPC):
    def control(x):
        s = mpc.step(x)
        return s.u, s.iterations, s.success
    return control


def exact_inputs(case: Case, cond, guesser, states: np.ndarray) -> tuple[np.ndarray, int]:
    """The exact first inputs at `states` (working sets guessed by `guesser`, verified by KKT) and the unverified count."""
    guesser.reset()
    out, bad = [], 0
    for x in states:
        guesser(x)
        U, ok = exact_input(cond, x - case.x_eq, guesser.last_U)
        out.append(case.u_eq + U[: case.B.shape[1]])
        bad += not ok
    return np.array(out), bad


def input_error(u: np.ndarray, exact: np.ndarray) -> np.ndarray:
    """Per step: max_i |u_i − u_i,exact| as a share of the bound range."""
    return np.max(np.abs(u - exact), axis=1) / (2 * DEFLECTION_LIMIT)


def stats(r: Run, err: np.ndarray, ref: Run | None = None) -> dict:
    """Median step, p95/median, max error, fails, median iterations and the median ratio to `ref` (the default's run)."""
    med = float(np.median(r.cpu))
    return dict(median=med, p95_ratio=float(np.percentile(r.cpu, 95)) / med, wall=float(np.median(r.wall)),
                err=float(err.max()), fails=int((~r.success.astype(bool)).sum()), its=int(np.median(r.iterations)),
                ratio=med / float(np.median(ref.cpu)) if ref is not None else 1.0)


# ---------------------------------------------------------------- one horizon, one scenario
def baselines(mpc: LinearMPC) -> tuple:
    """The condensed QP of `mpc` and the baselines (the first, DAQP, also guesses the exact reference's working sets)."""
    cond = condense(mpc)
    return cond, [DaqpCondensed(mpc, cond), QpoasesCondensed(mpc, cond), HpipmSparse(mpc), IpoptQP(mpc)]


def scenario(case: Case, K, N: int, seed: int, kick_at: int, steps: int, repeats: int, sweep, built) -> dict:
    """Both LinearMPC closed loops (R runs each), the baselines replayed at the default's states, errors against the
    exact QP at each loop's states, the OSQP eps sweep."""
    kicks = disturbances(case, K, case.kick_factor, seed)
    r = fastest_of([closed_loop(case, mpc_control(make_mpc(case, N)), steps, kicks, kick_at) for _ in range(repeats)])
    cond, solvers = built
    exact, unverified = exact_inputs(case, cond, solvers[0], r.x)
    out = {DEFAULT: stats(r, input_error(r.u, exact)), "unverified": unverified}
    ro = fastest_of([closed_loop(case, mpc_control(make_mpc(case, N, solver="osqp")), steps, kicks, kick_at)
                     for _ in range(repeats)])
    exact_o, bad = exact_inputs(case, cond, solvers[0], ro.x)
    out[OSQP], out["unverified"] = stats(ro, input_error(ro.u, exact_o), r), unverified + bad
    for s in solvers:  # R runs for the fast ones (median step < 5 ms), one run for the slow ones
        runs = [replay(s, r.x)]
        runs += [replay(s, r.x) for _ in range(repeats - 1 if np.median(runs[0].cpu) < 5e-3 else 0)]
        rb = fastest_of(runs)
        out[s.name] = stats(rb, input_error(rb.u, exact), r)
    clip = lambda u: np.clip(u, case.u_eq - DEFLECTION_LIMIT, case.u_eq + DEFLECTION_LIMIT)
    lqr = fastest_of([closed_loop(case, lambda x: (clip(case.u_eq - K @ (x - case.x_eq)), 0, True), steps, kicks, kick_at)
                      for _ in range(repeats)])
    out["LQR gain product (clipped)"] = stats(lqr, np.zeros(steps), r)
    out["sweep"] = {}
    for label, opts in sweep:  # accuracy of other tolerances: their own closed loops, exact QP at their states
        rs = closed_loop(case, mpc_control(make_mpc(case, N, solver="osqp", **opts)), steps, kicks, kick_at)
        ex, bad = exact_inputs(case, cond, solvers[0], rs.x)
        out["sweep"][label] = dict(err=float(input_error(rs.u, ex).max()), its=int(np.median(rs.iterations)),
                                   its_max=int(rs.iterations.max()), fails=int((~rs.success).sum()), unverified=bad)
    out["saturated"] = int(np.sum(np.any(np.abs(r.u - case.u_eq) > DEFLECTION_LIMIT * (1 - 1e-6), axis=1)))
    return out


# ---------------------------------------------------------------- tables and targets
def med_worst(values, worst=max) -> str:
    return f"{np.median(values):8.3f} {worst(values):8.3f}"


def report(results: dict, names: list[str]) -> None:
    """Per horizon and solver: median and worst over the scenarios of the median step, p95/median, error, ratio."""
    print("\n-- per solver, over the scenarios: median and WORST of [median step CPU ms | p95/median | max input error % of"
          " the bound range vs the exact QP | solver median / default LinearMPC median (same scenario)]; fails = unsolved steps"
          " (all scenarios)")
    print("horizon  solver                         |  step ms: med    worst | p95/med: med  worst | err %: med    worst"
          " | / default: med  worst (min) | fails  its med")
    for N, res in results.items():
        for name in names:
            rows = [r[name] for r in res.values() if name in r]
            if not rows:
                continue
            ratios = [x["ratio"] for x in rows]
            print(f"{N:7d}  {name:30s} | {med_worst([1e3 * x['median'] for x in rows])} | {med_worst([x['p95_ratio'] for x in rows])}"
                  f" | {med_worst([100 * x['err'] for x in rows])} | {np.median(ratios):10.2f} {min(ratios):6.2f}"
                  f" | {sum(x['fails'] for x in rows):5d}  {int(np.median([x['its'] for x in rows])):5d}")
        print(f"         (exact reference unverified at {sum(r['unverified'] for r in res.values())} states)")


def report_scenarios(results: dict) -> None:
    print("\n-- per scenario, DAQP (default) then OSQP: median step CPU ms, p95/median, max input error %; saturated steps"
          " (default); OSQP sweep: max error % at each eps (median iterations)")
    for N, res in results.items():
        for sc, r in res.items():
            d, o = r[DEFAULT], r[OSQP]
            sweep = "  ".join(f"{k}: {100 * v['err']:.3f} ({v['its']})" for k, v in r["sweep"].items())
            print(f"{N:4d}  seed {sc[0]} kick at {sc[1]:3d} | DAQP {1e3 * d['median']:7.3f} ms {d['p95_ratio']:5.2f} {100 * d['err']:7.3f} %"
                  f" | OSQP {1e3 * o['median']:7.3f} ms {o['p95_ratio']:5.2f} {100 * o['err']:7.3f} %  sat {r['saturated']:3d} | {sweep}")


def targets(results: dict) -> list[tuple[str, bool, str]]:
    """(target, PASS in every scenario, the worst value): the default LinearMPC (DAQP); the OSQP path for comparison."""
    def worst(N_set, key, fn=max, solver=DEFAULT):
        vals = [r[solver][key] for N in N_set if N in results for r in results[N].values() if solver in r]
        return fn(vals) if vals else float("nan")
    hs = tuple(results)
    ipopt = worst(hs, "ratio", min, "Ipopt (sparse, CasADi)")
    vs_osqp = max(r[DEFAULT]["median"] / r[OSQP]["median"] for res in results.values() for r in res.values())
    sweep_1e3 = max(r["sweep"]["1e-03"]["err"] for res in results.values() for r in res.values() if "1e-03" in r["sweep"])
    out = []
    if 20 in results:
        out.append(("default median step <= 1 ms at horizon 20", worst((20,), "median") <= 1e-3,
                    f"{1e3 * worst((20,), 'median'):.3f} ms"))
    if 100 in results:
        out.append(("default median step <= 3 ms at horizon 100", worst((100,), "median") <= 3e-3,
                    f"{1e3 * worst((100,), 'median'):.3f} ms"))
    out += [("default p95 <= 3x median, every horizon", worst(hs, "p95_ratio") <= 3, f"{worst(hs, 'p95_ratio'):.2f}"),
            ("default first input within 1 % of the exact QP's", worst(hs, "err") <= ACCURACY_TARGET,
             f"{100 * worst(hs, 'err'):.4f} %"),
            ("default median <= OSQP path's median (same scenario), every horizon", vs_osqp <= 1, f"{vs_osqp:.2f}x"),
            ("Ipopt / default median >= 20, every horizon", ipopt >= 20, f"{ipopt:.1f}x"),
            (f"(not a target) OSQP path first input within 1 % at eps = {DEFAULT_EPS:g}",
             worst(hs, "err", solver=OSQP) <= ACCURACY_TARGET, f"{100 * worst(hs, 'err', solver=OSQP):.3f} %"),
            ("(not a target) OSQP p95 <= 3x median", worst(hs, "p95_ratio", solver=OSQP) <= 3,
             f"{worst(hs, 'p95_ratio', solver=OSQP):.2f}"),
            ("(not a target) ... at OSQP's default eps = 1e-3", sweep_1e3 <= ACCURACY_TARGET, f"{100 * sweep_1e3:.3f} %")]
    return out


def run(case: Case, steps: int, repeats: int, horizons=HORIZONS, scenarios=SCENARIOS, eps_sweep=EPS_SWEEP) -> dict:
    """Every horizon x scenario; prints the tables and the targets, returns the numbers."""
    K = lqr_gain(case)
    sweep = [(f"{e:.0e}", dict(eps_abs=e, eps_rel=e)) for e in eps_sweep if e != DEFAULT_EPS]
    sweep.append((f"{DEFAULT_EPS:.0e}+polish", dict(polish=True)))
    print(f"\n== {case.name}: {steps} closed-loop steps of {case.dt:g} s, |u - u_eq| <= {DEFLECTION_LIMIT} rad, kicks with"
          f" LQR demand {case.kick_factor:g}x the limit; scenarios (seed, second kick step):"
          f" {[(s, int(f * steps)) for s, f in scenarios]}; OSQP path at the LinearMPC default eps = {DEFAULT_EPS:g}; {load_line()}")
    results = {}
    for N in horizons:
        built = baselines(make_mpc(case, N))  # built once per horizon, reset before every replay
        results[N] = {(s, int(f * steps)): scenario(case, K, N, s, int(f * steps), steps, repeats, sweep, built)
                      for s, f in scenarios}
        print(f"   horizon {N} done ({load_line()})", flush=True)
    names = [k for k in next(iter(results[horizons[0]].values())) if k not in ("sweep", "saturated", "unverified")]
    report_scenarios(results)
    report(results, names)
    print(f"\n-- targets (thread CPU time, every scenario; {load_line()})")
    checks = targets(results)
    for text, ok, value in checks:
        print(f"  {'PASS' if ok else 'FAIL'}  {text}: worst {value}")
    return {"results": results, "targets": checks}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stand-in", action="store_true", help="use the synthetic stand-in model")
    parser.add_argument("--steps", type=int, default=200, help="closed-loop samples per scenario (default 200)")
    parser.add_argument("--repeats", type=int, default=3, help="identical timing runs; each step's time is their minimum")
    parser.add_argument("--quick", action="store_true", help="horizon 20; three scenarios of 100 steps; one run (< 1 min)")
    parser.add_argument("--horizons", type=int, nargs="+", default=list(HORIZONS), help="horizons (default 20 50 100)")
    parser.add_argument("--scenarios", type=int, nargs="+", help="indices into SCENARIOS (default all)")
    parser.add_argument("--mpc-only", action="store_true", help="skip the pre-stabilised part")
    args = parser.parse_args()
    t0 = time.perf_counter()
    case = load_case(args.stand_in)
    if args.scenarios or args.horizons != list(HORIZONS):
        run(case, args.steps, args.repeats, horizons=tuple(args.horizons),
            scenarios=tuple(SCENARIOS[i] for i in (args.scenarios or range(len(SCENARIOS)))))
    elif args.quick:
        run(case, 100, 1, horizons=(20,), scenarios=SCENARIOS[:3], eps_sweep=(1e-3,))
        run_prestabilised(PRE_QUICK, repeats=1)
    else:
        run(case, args.steps, args.repeats)
        if not args.mpc_only:
            run_prestabilised(PRE_CASES, repeats=args.repeats)
    print(f"\n(total bench time {time.perf_counter() - t0:.0f} s; {load_line()})")


if __name__ == "__main__":
    main()
