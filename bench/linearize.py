"""Benchmark of the linearization: build + equilibrium + exact A, B vs a central-difference Jacobian.

For n = 1, 10, 50: the time to build the model, to find its equilibrium, and to evaluate A and B by
CasADi derivatives (after the model is built: the Jacobian function is compiled once), against a
central-difference Jacobian of the same `f` (2 (nx + nu) evaluations from Python, steps 1e-6 of a
typical size per unit). Accuracy: the finite-difference error is measured against the exact
Jacobian; the exact Jacobian's own error is bounded by the difference between two independent
derivative computations (forward-mode and reverse-mode AD of the same expression graph).
Targets: exact A, B for n = 1 in <= 1 ms, >= 10x faster than finite differences, >= 1000x smaller error.
Run: python bench/linearize.py
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from _common import fmt_time, median_time
from tether_ocp import build_model, find_equilibrium, linearize, paper_1994

TYP = {"rad": 1.0, "m": 1e3, "m/s": 1.0, "rad/s": 1e-2}


def fd_jacobian(m, x0, u0, h_rel=1e-6):
    hx = h_rel * np.array([TYP[u] for u in m.state_units])
    A = np.empty((m.nx, m.nx))
    for i in range(m.nx):
        e = np.zeros(m.nx)
        e[i] = hx[i]
        A[:, i] = (m.rhs(x0 + e, u0) - m.rhs(x0 - e, u0)) / (2 * hx[i])
    B = np.empty((m.nx, m.nu))
    for k in range(m.nu):
        e = np.zeros(m.nu)
        e[k] = h_rel * 1e-2
        B[:, k] = (m.rhs(x0, u0 + e) - m.rhs(x0, u0 - e)) / (2 * e[k])
    return A, B


def rel_err(J, ref):
    scale = np.max(np.abs(ref), axis=1, keepdims=True)
    above = np.abs(ref) > 1e-8 * scale
    return float(np.max(np.abs(J - ref)[above] / np.abs(ref)[above]))


def main() -> None:
    rows = []
    for n in (1, 10, 50):
        t0 = time.perf_counter()
        m = build_model(paper_1994(), n, "aero")
        t_build = time.perf_counter() - t0
        t0 = time.perf_counter()
        eq = find_equilibrium(m)
        t_eq = time.perf_counter() - t0  # includes compiling the Jacobian function once
        t_exact = median_time(lambda: linearize(m, eq))
        t_fd = median_time(lambda: fd_jacobian(m, eq.x, eq.u), repeat=3, min_time=0.0)
        lin = linearize(m, eq)
        A_fd, B_fd = fd_jacobian(m, eq.x, eq.u)
        x, u, t = m.x_sym, m.u_sym, m.t_sym
        I = ca.DM.eye(m.nx)
        fwd = ca.Function("fwd", [x, u, t], [ca.jtimes(m.xdot_expr, x, I)])
        rev = ca.Function("rev", [x, u, t], [ca.jtimes(m.xdot_expr, x, I, True).T])
        A_fwd, A_rev = np.array(fwd(eq.x, eq.u, 0.0)), np.array(rev(eq.x, eq.u, 0.0))
        e_fd = rel_err(A_fd, lin.A)
        e_exact = max(rel_err(A_fwd, lin.A), rel_err(A_rev, lin.A), 1e-16)
        rows.append((n, m.nx, t_build, t_eq, t_exact, t_fd, e_exact, e_fd, rel_err(B_fd, lin.B)))
        print(f"n={n:3d}: build {fmt_time(t_build)} equilibrium {fmt_time(t_eq)} exact A,B {fmt_time(t_exact)} "
              f"FD {fmt_time(t_fd)} ({t_fd / t_exact:.0f}x)  err exact {e_exact:.1e} FD {e_fd:.1e} ({e_fd / e_exact:.1e}x)", flush=True)
    print("\n| n | nx | build | equilibrium | exact A, B | central FD | FD / exact time | exact error (fwd vs rev AD) | FD error | FD / exact error |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n, nx, tb, te, tx, tf, ex, ef, eb in rows:
        print(f"| {n} | {nx} | {fmt_time(tb).strip()} | {fmt_time(te).strip()} | {fmt_time(tx).strip()} | {fmt_time(tf).strip()} | "
              f"{tf / tx:.0f}x | {ex:.1e} | {ef:.1e} | {ef / ex:.0e}x |")
    n1 = rows[0]
    ok = n1[4] <= 1e-3 and n1[5] / n1[4] >= 10 and n1[7] / n1[6] >= 1000
    print(f"\ntarget n = 1: exact A, B {n1[4] * 1e3:.3f} ms (<= 1 ms), {n1[5] / n1[4]:.0f}x faster than FD (>= 10x), "
          f"{n1[7] / n1[6]:.0e}x smaller error (>= 1000x) -> {'PASS' if ok else 'FAIL'}")


if __name__ == "__main__":
    main()
