"""Benchmark: a two-orbit closed-loop (LQR) nonlinear simulation vs scipy RK45 with the controller in Python.

For n = 1 and n = 10: `tether_ocp.simulate` with a `StateFeedback` (the law embedded in the CVODES
right-hand side) against scipy `solve_ivp` (RK45) whose right-hand side calls the model's `f` and
evaluates u = u_eq - K (x - x_eq) in Python at every evaluation, at equal accuracy (RK45's tolerance
is tightened until its error against a tight reference is no larger than ours; capped at 180 s).
Target: >= 20x faster. Run: python bench/closed_loop.py
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from _common import error_relative_to_excursion, fmt_time, median_time
from tether_ocp.paper_data import paper_perturbed_state
from tether_ocp import StateFeedback, build_model, find_equilibrium, linearize, paper_1994, simulate
from tether_ocp.lqr import bryson, lqr
from tether_ocp.weights import max_control_vector, max_state_vector

CAP = 180.0


def main() -> None:
    rows = []
    for n in (1, 10):
        m = build_model(paper_1994(), n, "thrust")
        eq = find_equilibrium(m)
        lin = linearize(m, eq)
        Q, R = bryson(max_state_vector(m, eq.x), max_control_vector(m))
        K = lqr(lin.A, lin.B, Q, R).K
        law = StateFeedback(K, eq.x, eq.u)
        x0 = paper_perturbed_state(m, eq.x)
        T = 2 * m.params.orbit.period
        grid = np.linspace(0.0, T, 201)
        ref = simulate(m, x0, T, law, t_eval=grid, rtol=1e-13).x
        ours = simulate(m, x0, T, law, t_eval=grid)
        t_ours = median_time(lambda: simulate(m, x0, T, law, t_eval=grid), repeat=3, min_time=0.0)
        e_ours = error_relative_to_excursion(ours.x, ref, eq.x)
        f = m.f

        def rhs(t, x):
            u = eq.u - K @ (x - eq.x)
            return np.array(f(x, u)).ravel()

        atol = 1e-3 * np.maximum(np.abs(x0 - eq.x), 1e-6)
        for rtol in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11):
            t0 = time.perf_counter()
            sol = solve_ivp(rhs, (0.0, T), x0, method="RK45", t_eval=grid, rtol=rtol, atol=atol * rtol)
            dt = time.perf_counter() - t0
            e = error_relative_to_excursion(sol.y.T, ref, eq.x) if sol.success and sol.y.shape[1] == grid.size else np.inf
            if e <= e_ours or dt > CAP:
                break
        rows.append((n, m.nx, t_ours, e_ours, dt, e, rtol, sol.nfev))
        print(f"n={n:3d}: ours {fmt_time(t_ours)} (err {e_ours:.1e})  RK45+Python controller {fmt_time(dt)} "
              f"(rtol {rtol:.0e}, err {e:.1e}, nfev {sol.nfev})  ratio {dt / t_ours:.1f}x", flush=True)
    print("\n| n | nx | ours (CVODES, law embedded) | error | RK45 + Python controller | RK45 error | ratio |")
    print("|---|---|---|---|---|---|---|")
    for n, nx, to, eo, tr, er, rt, nf in rows:
        print(f"| {n} | {nx} | {fmt_time(to).strip()} | {eo:.1e} | {fmt_time(tr).strip()} (rtol {rt:.0e}, {nf} f-calls) | {er:.1e} | {tr / to:.1f}x |")
    ok = all(r[4] / r[2] >= 20 for r in rows)
    print(f"\ntarget >= 20x faster at equal accuracy -> {'PASS' if ok else 'FAIL'}")


if __name__ == "__main__":
    main()
