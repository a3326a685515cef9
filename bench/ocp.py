"""Benchmark: the multiple-shooting OCP (Ipopt) for maneuver 1 with both constraints, N = 50, 100, 200.

Faithful preset, aerodynamic control, +-10 deg deflection bounds and eps >= 0 at the nodes, warm
started from the terminal-LQ closed loop (states as simulated, controls sampled at the nodes). The
OCP's integrator is the default lifted Gauss-Legendre collocation (3 points) with steps of about
20 s (`--step`), exact Hessian. Prints the NLP build time (CasADi expansion and derivative
generation, paid once per problem structure), Ipopt's wall time, iterations and the split between
function evaluations (objective, constraints and their derivatives) and the solver itself (mostly
MUMPS factorizations, or fatrop's Riccati solves), for three configurations of the same NLP:
Ipopt (MUMPS on the whole KKT system), fatrop (the same interior-point method with a Riccati recursion
over the stages), and fatrop with the NLP's functions JIT-compiled by the C compiler (build time includes
the compilation). The cost column shows which optimum each reaches (the problem is nonconvex: at N = 50
fatrop finds a lower local optimum than Ipopt, at N = 100 the two agree to 2e-5).
Target (issue 6): N = 100 in <= 2 s of solver wall time.
Run: python bench/ocp.py [--quick] [--step S] [--solver ipopt|fatrop|fatrop-jit|all] [--hessian exact|limited-memory]
     [--integrator collocation|exponential|rk4]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # MUMPS' BLAS calls are tiny; a second thread only spins

import numpy as np  # noqa: E402

from tether_ocp import TimeVaryingFeedback, bryson, build_model, find_equilibrium, finite_horizon_lq, linearize, paper_1994, simulate
from tether_ocp import SolverError
from tether_ocp.ocp import ControlBounds, OCPOptions, OCPSpec, TetherSlack, solve_ocp
from tether_ocp.weights import TERMINAL_LIMITS, max_control_vector, max_state_vector

TERMINAL = TERMINAL_LIMITS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="N = 50 only")
    ap.add_argument("--step", type=float, default=20.0, help="integration step, s (default 20)")
    ap.add_argument("--hessian", default="exact", choices=("exact", "limited-memory"))
    ap.add_argument("--integrator", default="collocation", choices=("collocation", "exponential", "rk4"))
    ap.add_argument("--solver", default="all", choices=("ipopt", "fatrop", "fatrop-jit", "all"))
    args = ap.parse_args()
    m = build_model(paper_1994(), 1, "aero")
    eq = find_equilibrium(m)
    lin = linearize(m, eq)
    Qb, R = bryson(max_state_vector(m, eq.x), max_control_vector(m))
    S_f = np.diag(1.0 / max_state_vector(m, eq.x, TERMINAL) ** 2)
    z_f = np.zeros(m.nx)
    z_f[m.idx_theta(1)] = z_f[m.idx_phi(1)] = np.radians(1.0)
    t_f = 2000.0
    lq = finite_horizon_lq(lin.A, lin.B, 1e-3 * Qb, R, S_f=S_f, z_f=z_f, t_f=t_f, grid_step=5.0)
    bound = np.radians(10.0)
    integ = args.integrator
    configs = ("ipopt", "fatrop", "fatrop-jit") if args.solver == "all" else (args.solver,)
    if args.hessian != "exact":
        configs = tuple(c for c in configs if c == "ipopt") or ("ipopt",)
    print(f"integrator {integ}, step ~{args.step:g} s, Hessian {args.hessian}; warm start: the terminal-LQ closed loop")
    print(f"machine speed reference: exact Hessian of f at 300 points (CasADi SX VM), median {_reference_ms(m, eq):.1f} ms "
          "(22-24 ms on the quiet 2-core machine of the README's numbers; scale the wall times by the ratio)")
    print("| solver | N | steps per interval | success | status | iterations | cost | build | solver wall | function evaluations | solver (rest) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    results = {}
    for cfg, N in ((c, n) for n in ((50,) if args.quick else (50, 100, 200)) for c in configs):
        nodes = np.linspace(0.0, t_f, N + 1)
        warm = simulate(m, eq.x, t_f, TimeVaryingFeedback(lq.t, lq.K_grid, lq.k_grid, eq.x, eq.u), t_eval=nodes)
        sub = max(1, int(round(t_f / N / args.step)))
        opts = OCPOptions(integrator=integ, substeps=sub, hessian=args.hessian, solver=cfg.split("-")[0], jit=cfg.endswith("-jit"),
                          max_iter=300)
        spec = OCPSpec(t_f=t_f, N=N, x0=eq.x, x_eq=eq.x, u_eq=eq.u, Q=1e-3 * Qb, R=R, S_f=S_f, z_f=z_f,
                       constraints=(ControlBounds(-np.full(3, bound), np.full(3, bound)), TetherSlack()),
                       state_scale=max_state_vector(m, eq.x), control_scale=max_control_vector(m), warm_start=(warm.x, warm.u_applied[:-1]),
                       options=opts)
        try:
            r = solve_ocp(m, spec)
        except SolverError as err:  # jit without a C compiler
            print(f"| {cfg} | {N} | {sub} | not available: {err} |||||||||")
            continue
        fe = sum(v for k, v in r.timing.items() if k.startswith("t_wall_nlp"))
        results[cfg, N] = r.solve_time
        print(f"| {cfg} | {N} | {sub} | {r.success} | {r.status} | {r.iterations} | {r.cost:.6g} | {r.timing.get('build_s', float('nan')):.1f} s | "
              f"{r.solve_time:.2f} s | {fe:.2f} s | {r.solve_time - fe:.2f} s |", flush=True)
    print()
    for cfg in configs:
        if (cfg, 100) in results:
            t = results[cfg, 100]
            print(f"target N = 100 in <= 2 s, {cfg}: {t:.2f} s -> {'PASS' if t <= 2.0 else 'FAIL'}; "
                  f"ratio to Ipopt: {results.get(('ipopt', 100), float('nan')) / t:.1f}x")


def _reference_ms(m, eq) -> float:
    """Median time of one fixed workload (the Lagrangian Hessian of the right-hand side at 300 points), so that runs
    on machines of different speed, or on a busy machine, can be compared."""
    import timeit

    import casadi as ca

    x, u, t, lam = ca.SX.sym("x", m.nx), ca.SX.sym("u", m.nu), ca.SX.sym("t"), ca.SX.sym("l", m.nx)
    H = ca.Function("H", [x, u, t, lam], [ca.triu(ca.hessian(ca.dot(lam, m.f_t(x, u, t)), ca.vertcat(x, u))[0])]).map(300)
    a = [np.tile(eq.x[:, None], 300), np.tile(eq.u[:, None], 300), np.zeros((1, 300)), np.ones((m.nx, 300))]
    return 1e3 * float(np.median(timeit.repeat(lambda: H(*a), number=10, repeat=7))) / 10


if __name__ == "__main__":
    main()
