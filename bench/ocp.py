"""Benchmark: the multiple-shooting OCP (Ipopt) for maneuver 1 with both constraints, N = 50, 100, 200.

Faithful preset, aerodynamic control, +-10 deg deflection bounds and eps >= 0 at the nodes, warm
started from the terminal-LQ closed loop (states as simulated, controls sampled at the nodes). The
OCP's integrator is the default lifted Gauss-Legendre collocation (3 points) with steps of about
20 s (`--step`), exact Hessian. Prints the NLP build time (CasADi expansion and derivative
generation, paid once per problem structure), Ipopt's wall time, iterations and the split between
function evaluations (objective, constraints and their derivatives) and the solver itself (mostly
MUMPS factorizations), and the same problem with `--hessian gauss-newton` as a second row when asked.
Target (issue 6): N = 100 in <= 2 s of Ipopt wall time.
Run: python bench/ocp.py [--quick] [--step S] [--hessian exact|gauss-newton] [--rk4]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # MUMPS' BLAS calls are tiny; a second thread only spins

import numpy as np  # noqa: E402

from tether_ocp import TimeVaryingFeedback, bryson, build_model, find_equilibrium, finite_horizon_lq, linearize, paper_1994, simulate
from tether_ocp.ocp import ControlBounds, OCPSpec, TetherSlack, solve_ocp
from tether_ocp.weights import TERMINAL_LIMITS, max_control_vector, max_state_vector

TERMINAL = TERMINAL_LIMITS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="N = 50 only")
    ap.add_argument("--step", type=float, default=20.0, help="integration step, s (default 20)")
    ap.add_argument("--hessian", default="exact", choices=("exact", "gauss-newton", "limited-memory"))
    ap.add_argument("--rk4", action="store_true", help="RK4 shooting (the previous integrator) instead of collocation")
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
    integ = "rk4" if args.rk4 else "collocation"
    print(f"integrator {integ}, step ~{args.step:g} s, Hessian {args.hessian}")
    print("| N | steps per interval | success | status | iterations | build | Ipopt wall | function evaluations | solver (rest) |")
    print("|---|---|---|---|---|---|---|---|---|")
    results = {}
    for N in ((50,) if args.quick else (50, 100, 200)):
        nodes = np.linspace(0.0, t_f, N + 1)
        warm = simulate(m, eq.x, t_f, TimeVaryingFeedback(lq.t, lq.K_grid, lq.k_grid, eq.x, eq.u), t_eval=nodes)
        sub = max(1, int(round(t_f / N / args.step)))
        spec = OCPSpec(t_f=t_f, N=N, x0=eq.x, x_eq=eq.x, u_eq=eq.u, Q=1e-3 * Qb, R=R, S_f=S_f, z_f=z_f, substeps=sub,
                       constraints=(ControlBounds(-np.full(3, bound), np.full(3, bound)), TetherSlack()),
                       state_scale=max_state_vector(m, eq.x), control_scale=max_control_vector(m), warm_start=(warm.x, warm.u_applied[:-1]),
                       integrator=integ, hessian=args.hessian)
        r = solve_ocp(m, spec)
        fe = sum(v for k, v in r.timing.items() if k.startswith("t_wall_nlp"))
        results[N] = r.solve_time
        print(f"| {N} | {sub} | {r.success} | {r.status} | {r.iterations} | {r.timing.get('build_s', float('nan')):.1f} s | "
              f"{r.solve_time:.2f} s | {fe:.2f} s | {r.solve_time - fe:.2f} s |", flush=True)
    if 100 in results:
        print(f"\ntarget N = 100 in <= 2 s: {results[100]:.1f} s -> {'PASS' if results[100] <= 2.0 else 'FAIL'}")


if __name__ == "__main__":
    main()
