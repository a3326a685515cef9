"""Benchmark: a two-orbit closed-loop (LQR) nonlinear simulation against scipy solve_ivp on the same closed loop.

Scenarios: n = 1 and n = 10 segments, thrust control, the LQR law of Bryson weights, from the paper's
perturbation and seeded variants (3 states; ``--quick``: n = 1, the paper's state), two orbits, 201 outputs.
Ours: ``tether_ocp.simulate`` with a ``StateFeedback`` (the law embedded in the right-hand side) and
``method="dopri5", rtol=1e-9`` (Dormand-Prince 5(4) compiled to C with the closed loop; ``--bdf``: CVODES BDF at rtol
1e-10 with ``compiled=True``, simulate's defaults for an embedded law). Baselines, the strongest a competent user would pick, on the same closed
loop compiled into one CasADi Function (u = u_eq - K (x - x_eq) substituted) called once per evaluation:
scipy ``solve_ivp`` RK45, DOP853 and LSODA with the exact Jacobian, each at the loosest rtol whose error is no
larger than ours (the tolerance search stops after a run over ``CAP`` s). Accuracy of both sides against an
independent reference: CVODES BDF at rtol 1e-13 with 100x tighter absolute tolerances, built here from the
expression (not through ``simulate``); errors are max |x - ref| relative to each state's excursion.
Target, every scenario: >= 5x faster than the fastest of the three baselines at equal accuracy.
Run: python bench/closed_loop.py [--quick] [--bdf]
"""

from __future__ import annotations

import sys
import time

import casadi as ca
import numpy as np

from _common import (bdf_reference, casadi_rhs_and_jacobian, error_relative_to_excursion, fmt_time, initial_states,
                     baseline_rows, load_line, median_time, median_worst)
from tether_ocp import StateFeedback, build_model, find_equilibrium, linearize, paper_1994, simulate
from tether_ocp.lqr import bryson, lqr
from tether_ocp.simulation import default_abstol
from tether_ocp.weights import max_control_vector, max_state_vector

QUICK = "--quick" in sys.argv
BDF = "--bdf" in sys.argv
OURS = {"compiled": True} if BDF else {"method": "dopri5", "rtol": 1e-9}  # see the docstring
NS = (1,) if QUICK else (1, 10)
N_STATES = 1 if QUICK else 3
CAP = 60.0
TARGET = 5.0
BASELINES = ("RK45", "DOP853", "LSODA")


def scenario(m, eq, K, law, label, x0) -> dict:
    T = 2 * m.params.orbit.period
    grid = np.linspace(0.0, T, 201)
    x = m.x_sym
    xdot_cl = ca.substitute(m.xdot_expr, m.u_sym, ca.DM(eq.u) - ca.mtimes(ca.DM(K), x - ca.DM(eq.x)))
    ref = bdf_reference(xdot_cl, x, x0, grid, default_abstol(m) / 100)
    ours = simulate(m, x0, T, law, t_eval=grid, **OURS)
    t_ours = median_time(lambda: simulate(m, x0, T, law, t_eval=grid, **OURS), repeat=3, min_time=0.0)
    e_ours = error_relative_to_excursion(ours.x, ref, eq.x)
    rhs, jac = casadi_rhs_and_jacobian(xdot_cl, x)
    row, line = baseline_rows(m.n_segments, label, t_ours, e_ours, rhs, jac, x0, T, grid, ref, eq.x, default_abstol(m), BASELINES, CAP)
    fastest = min((row[k]["time"] for k in BASELINES if row[k]["met"]), default=np.inf)
    row["best"] = fastest / t_ours
    print(line + f" | fastest baseline {row['best']:.1f}x", flush=True)
    return row


def main() -> None:
    print(f"bench/closed_loop.py{' --quick' if QUICK else ''}: {load_line()}")
    rows = []
    t_start = time.perf_counter()
    for n in NS:
        m = build_model(paper_1994(), n, "thrust", tether_mass="none" if n == 1 else "lumped")
        eq = find_equilibrium(m)
        lin = linearize(m, eq)
        Q, R = bryson(max_state_vector(m, eq.x), max_control_vector(m))
        K = lqr(lin.A, lin.B, Q, R).K
        law = StateFeedback(K, eq.x, eq.u)
        for label, x0 in initial_states(m, eq.x, N_STATES):
            rows.append(scenario(m, eq, K, law, label, x0))
    print(f"\n{time.perf_counter() - t_start:.0f} s; {load_line()}")
    print(f"\n| n | scenarios | ours ({'CVODES BDF' if BDF else 'dopri5'}, law embedded, compiled) median | our error (worst) | baseline (same "
          "compiled closed loop) | its error (worst) | ratio median | ratio worst |")
    print("|---|---|---|---|---|---|---|---|")
    for n in NS:
        rs = [r for r in rows if r["n"] == n]
        for meth in BASELINES:
            med, worst = median_worst([r[meth]["time"] / r["t"] for r in rs])
            print(f"| {n} | {len(rs)} | {fmt_time(float(np.median([r['t'] for r in rs]))).strip()} | "
                  f"{max(r['err'] for r in rs):.1e} | {meth}{' + exact Jacobian' if meth == 'LSODA' else ''} | "
                  f"{max(r[meth]['err'] for r in rs):.1e} | {med:.1f}x | {worst:.1f}x"
                  f"{'' if all(r[meth]['met'] for r in rs) else ' (some runs did not reach our error)'} |")
    med, worst = median_worst([r["best"] for r in rows])
    ok = all(r["best"] >= TARGET for r in rows)
    print(f"\nagainst the fastest baseline per scenario: median {med:.1f}x, worst {worst:.1f}x; target >= {TARGET:g}x "
          f"in every scenario -> {'PASS' if ok else 'FAIL'}")


if __name__ == "__main__":
    main()
