"""Benchmark of the model: f and Jacobian evaluations, and a two-orbit simulation vs scipy RK45.

For n = 1, 5, 20, 50 segments: the median time of one evaluation of `f` and of its Jacobian
(CasADi, called from Python), and a two-orbit uncontrolled simulation from the paper's
perturbation by `tether_ocp.simulate` (CVODES) against scipy `solve_ivp` (RK45) on the same
right-hand side at equal accuracy: RK45's tolerance is tightened until its error against a tight
reference (CVODES at rtol 1e-13) is no larger than ours, and then it is timed (capped at 120 s).
Run: python bench/model.py [--quick]
"""

from __future__ import annotations

import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

from _common import error_relative_to_excursion, fmt_time, median_time
from tether_ocp.paper_data import paper_perturbed_state
from tether_ocp import build_model, find_equilibrium, paper_1994, simulate

QUICK = "--quick" in sys.argv
NS = (1, 5) if QUICK else (1, 5, 20, 50)
ORBITS = 0.5 if QUICK else 2.0
RK45_CAP = 120.0


def main() -> None:
    rows = []
    for n in NS:
        m = build_model(paper_1994(), n, "aero")
        eq = find_equilibrium(m)
        x0 = paper_perturbed_state(m, eq.x)
        u0 = np.zeros(m.nu)
        t_f = median_time(lambda: m.f(x0, u0))
        fm, X, U = m.f.map(200), np.tile(x0, (200, 1)).T, np.zeros((m.nu, 200))
        t_fc = median_time(lambda: fm(X, U)) / 200  # the compiled evaluation alone, without the Python call
        jac = m.jacobians()
        t_j = median_time(lambda: jac(x0, u0, 0.0))
        T = ORBITS * m.params.orbit.period
        grid = np.linspace(0.0, T, 201)
        ref = simulate(m, x0, T, t_eval=grid, rtol=1e-13).x
        t0 = time.perf_counter()
        ours = simulate(m, x0, T, t_eval=grid)
        t_sim = min(time.perf_counter() - t0, median_time(lambda: simulate(m, x0, T, t_eval=grid), repeat=3, min_time=0.0))
        e_ours = error_relative_to_excursion(ours.x, ref, eq.x)
        f = m.f
        rhs = lambda t, x: np.array(f(x, u0)).ravel()  # noqa: E731
        atol = 1e-3 * np.maximum(np.abs(x0 - eq.x), 1e-6)
        rk = None
        for rtol in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12):
            t0 = time.perf_counter()
            sol = solve_ivp(rhs, (0.0, T), x0, method="RK45", t_eval=grid, rtol=rtol, atol=atol * rtol)
            dt = time.perf_counter() - t0
            e = error_relative_to_excursion(sol.y.T, ref, eq.x) if sol.success else np.inf
            rk = (rtol, dt, e, sol.nfev)
            if e <= e_ours or dt > RK45_CAP:
                break
        rows.append((n, m.nx, t_f, t_j, t_sim, e_ours, *rk, t_fc))
        print(f"n={n:3d} nx={m.nx:4d}  f {fmt_time(t_f)}  jac {fmt_time(t_j)}  sim {fmt_time(t_sim)} (err {e_ours:.1e})  "
              f"RK45 {fmt_time(rk[1])} (rtol {rk[0]:.0e}, err {rk[2]:.1e}, nfev {rk[3]})  ratio {rk[1] / t_sim:6.1f}x", flush=True)
    print()
    print("| n | nx | f eval (Python call) | compiled f eval | per state | Jacobian eval | 2-orbit sim (CVODES) | error | RK45 same RHS | RK45 error | RK45 / ours |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n, nx, t_f, t_j, t_sim, e, rtol, t_rk, e_rk, nfev, t_fc in rows:
        print(f"| {n} | {nx} | {fmt_time(t_f).strip()} | {fmt_time(t_fc).strip()} | {t_fc / nx * 1e9:.0f} ns | {fmt_time(t_j).strip()} | {fmt_time(t_sim).strip()} | "
              f"{e:.1e} | {fmt_time(t_rk).strip()} (rtol {rtol:.0e}) | {e_rk:.1e} | {t_rk / t_sim:.1f}x |")
    r1 = rows[0]
    print(f"\ntarget: two-orbit n = 1 simulation >= 20x faster than RK45 at equal accuracy: {r1[7] / r1[4]:.1f}x "
          f"-> {'PASS' if r1[7] / r1[4] >= 20 else 'FAIL'}")
    per_state = [r[-1] / r[1] for r in rows]
    print(f"compiled f cost per state, n={rows[0][0]} -> n={rows[-1][0]}: {per_state[0] * 1e9:.0f} -> {per_state[-1] * 1e9:.0f} ns "
          f"({'linear or better' if per_state[-1] <= 1.5 * per_state[0] else 'superlinear'})")


if __name__ == "__main__":
    main()
