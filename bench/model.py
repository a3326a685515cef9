"""Benchmark of the model: f and Jacobian evaluations, and a two-orbit simulation against scipy solve_ivp.

Part 1, for n = 1, 5, 20, 50 segments: the median time of one evaluation of `f` and of its Jacobian
(CasADi, called from Python) and of one compiled evaluation of `f` inside a `map` (no Python call).

Part 2, the simulation: two orbits (10 619 s) uncontrolled from a set of initial states (the paper's
perturbation and two seeded variants), output on 201 points, for n = 1, and for n = 5 from the paper's
state (``--quick``: n = 1, the paper's state). Ours: ``tether_ocp.simulate(method="dopri5", rtol=1e-9)`` (``--rtol``; the
per-state absolute tolerances: simulate's): Dormand-Prince 5(4) and the right-hand side compiled to C in one library, built
on the warm-up call and cached (``--adams``: CVODES Adams with ``compiled=True`` at rtol 1e-10, simulate's defaults; at rtol
1e-10 dopri5's error, 1.4e-9, is the references' own agreement, which DOP853 cannot reach at any rtol). Baselines, the
strongest a competent user would pick, all on the
same CasADi right-hand side called once per evaluation: scipy ``solve_ivp`` RK45, DOP853, and LSODA with the
exact Jacobian; each at the loosest rtol whose error is no larger than ours (the search stops at a run over
``CAP`` s). Accuracy of both sides against an independent reference: CVODES BDF with Newton iteration (not
the timed Adams) at rtol 1e-13 and 100x tighter absolute tolerances, built from the expression here (and, for
the first n = 1 state without ``--quick``, checked against a second one, scipy DOP853 at rtol 1e-13).
Errors are max |x - ref| over time and states relative to each state's excursion.

Targets (issue 15), every scenario at n = 1: >= 50x faster than RK45 and >= 20x faster than DOP853 at equal
accuracy; LSODA + Jacobian is reported. Run: python bench/model.py [--quick] [--adams] [--interpreted]
(``--interpreted``: CVODES Adams with ``compiled=False``, simulate's defaults).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from _common import (bdf_reference, casadi_rhs_and_jacobian, dop853_reference, error_relative_to_excursion, fmt_time,
                     initial_states, baseline_rows, load_line, median_time, median_worst)
from tether_ocp import build_model, find_equilibrium, paper_1994, simulate
from tether_ocp.simulation import default_abstol

QUICK = "--quick" in sys.argv
INTERPRETED = "--interpreted" in sys.argv
ADAMS = "--adams" in sys.argv or INTERPRETED
# ours; the baselines match its error. 1e-9 for dopri5: its error there (9e-9) is below the Adams default's at 1e-10 (2.2e-8)
# and 6x above the references' own agreement (1.5e-9); at 1e-10 (1.4e-9) DOP853 cannot reach it at any rtol
RTOL = float(sys.argv[sys.argv.index("--rtol") + 1]) if "--rtol" in sys.argv else (1e-10 if ADAMS else 1e-9)
EVAL_NS = (1, 5, 20, 50)
SIM_NS = (1,) if QUICK else (1, 5)
N_STATES = 1 if QUICK else 3
ORBITS = 2.0
CAP = 60.0
TARGETS = {"RK45": 50.0, "DOP853": 20.0}
BASELINES = ("RK45", "DOP853", "LSODA")


def evaluations() -> None:
    print("| n | nx | f eval (Python call) | compiled f eval (in map) | per state | Jacobian eval (Python call) |")
    print("|---|---|---|---|---|---|")
    for n in EVAL_NS:
        m = build_model(paper_1994(), n, "aero", tether_mass="none" if n == 1 else "lumped")
        eq = find_equilibrium(m)
        x0, u0 = eq.x, np.zeros(m.nu)
        t_f = median_time(lambda: m.f(x0, u0))
        fm, X, U = m.f.map(200), np.tile(x0, (200, 1)).T, np.zeros((m.nu, 200))
        t_fc = median_time(lambda: fm(X, U)) / 200
        jac = m.jacobians()
        t_j = median_time(lambda: jac(x0, u0, 0.0))
        print(f"| {n} | {m.nx} | {fmt_time(t_f).strip()} | {fmt_time(t_fc).strip()} | {t_fc / m.nx * 1e9:.0f} ns | "
              f"{fmt_time(t_j).strip()} |", flush=True)


def scenario(m, eq, label, x0, check_reference: bool) -> dict:
    T = ORBITS * m.params.orbit.period
    grid = np.linspace(0.0, T, 201)
    u0 = np.zeros(m.nu)
    xdot_u0 = m.f(m.x_sym, u0)
    ref = bdf_reference(xdot_u0, m.x_sym, x0, grid, default_abstol(m) / 100)
    if check_reference:
        rhs0, _ = casadi_rhs_and_jacobian(xdot_u0, m.x_sym)
        ref2 = dop853_reference(rhs0, x0, grid, default_abstol(m) / 100)
        print(f"   references: CVODES BDF rtol 1e-13 vs DOP853 rtol 1e-13 differ by "
              f"{error_relative_to_excursion(ref2, ref, eq.x):.1e} of the excursion")
    kw = {"rtol": RTOL, **({"method": "adams", "compiled": not INTERPRETED} if ADAMS else {"method": "dopri5"})}
    ours = simulate(m, x0, T, t_eval=grid, **kw)
    t_ours = median_time(lambda: simulate(m, x0, T, t_eval=grid, **kw), repeat=3, min_time=0.0)
    e_ours = error_relative_to_excursion(ours.x, ref, eq.x)
    rhs, jac = casadi_rhs_and_jacobian(xdot_u0, m.x_sym)
    row, line = baseline_rows(m.n_segments, label, t_ours, e_ours, rhs, jac, x0, T, grid, ref, eq.x, default_abstol(m), BASELINES, CAP)
    print(line, flush=True)
    return row


def main() -> None:
    print(f"bench/model.py{' --quick' if QUICK else ''}{' --adams' if ADAMS else ''}{' --interpreted' if INTERPRETED else ''}: {load_line()}")
    evaluations()
    rows = []
    t_start = time.perf_counter()
    for n in SIM_NS:
        m = build_model(paper_1994(), n, "aero", tether_mass="none" if n == 1 else "lumped")
        eq = find_equilibrium(m)
        for k, (label, x0) in enumerate(initial_states(m, eq.x, N_STATES if n == 1 else 1)):
            rows.append(scenario(m, eq, label, x0, check_reference=(k == 0 and n == 1 and not QUICK)))
    print(f"\nsimulation part: {time.perf_counter() - t_start:.0f} s; {load_line()}")
    ours = "dopri5, compiled" if not ADAMS else f"CVODES Adams, {'interpreted' if INTERPRETED else 'compiled'}"
    print(f"\n| n | scenarios | ours ({ours}) median | our error (worst) | baseline | its error (worst) "
          "| ratio median | ratio worst | target |")
    print("|---|---|---|---|---|---|---|---|---|")
    ok = True
    for n in SIM_NS:
        rs = [r for r in rows if r["n"] == n]
        for meth in BASELINES:
            ratios = [r[meth]["time"] / r["t"] for r in rs]
            med, worst = median_worst(ratios)
            target = TARGETS.get(meth) if n == 1 else None
            met = target is None or all(r[meth]["met"] and r[meth]["time"] / r["t"] >= target for r in rs)
            ok &= met
            tgt = f">= {target:g}x: {'met' if met else 'NOT met'}" if target else "reported"
            print(f"| {n} | {len(rs)} | {fmt_time(float(np.median([r['t'] for r in rs]))).strip()} | "
                  f"{max(r['err'] for r in rs):.1e} | {meth}{' + exact Jacobian' if meth == 'LSODA' else ''} "
                  f"(same CasADi f) | {max(r[meth]['err'] for r in rs):.1e} | {med:.1f}x | {worst:.1f}x | {tgt} |")
    print(f"\ntargets (n = 1, every scenario): >= 50x vs RK45 and >= 20x vs DOP853 at equal accuracy -> "
          f"{'PASS' if ok else 'FAIL'}")


if __name__ == "__main__":
    main()
