"""Benchmark of the linearization: exact A, B (CasADi derivatives) against central differences vectorized through f.map.

Scenarios: n = 1, 10, 50 segments (``--quick``: 1, 10), aerodynamic control, at three points each: the
equilibrium and two seeded perturbed states (``initial_states``). Ours: ``linearize(model, equilibrium)`` at
the equilibrium, the model's Jacobian Function elsewhere (compiled once with the model). Baseline, the
strongest a competent user would pick: central differences of the same ``f`` with all 2 (nx + nu) perturbed
points evaluated in ONE ``f.map`` call (steps 1e-6 of a typical size per unit). Accuracy against an
independent reference, Richardson-extrapolated central differences (steps h and h/2, fourth order, h tuned
per state to 1e-3 of its typical size): for ours it bounds the error from above (the reference's own error
dominates), for the baseline it is its error. Errors: max over rows of max |J - ref| / max |ref| in the row. Model build and equilibrium times are printed for information.
Targets, every scenario: ours no slower than the vectorized differences (ratio >= 1), and the baseline's
error >= 100x ours' bound. Run: python bench/linearize.py [--quick]
"""

from __future__ import annotations

import sys
import time

import numpy as np

from _common import fmt_time, initial_states, load_line, median_time, median_worst
from tether_ocp import build_model, find_equilibrium, linearize, paper_1994

QUICK = "--quick" in sys.argv
NS = (1, 10) if QUICK else (1, 10, 50)
TYP = {"rad": 1.0, "m": 1e3, "m/s": 1.0, "rad/s": 1e-2}
U_TYP = 1e-2


class VectorizedFD:
    """Central differences of f at (x0, u0) from one ``f.map`` call over the 2 (nx + nu) perturbed points."""

    def __init__(self, m, h_rel: float):
        self.nx, self.nu = m.nx, m.nu
        self.h = h_rel * np.concatenate([[TYP[u] for u in m.state_units], np.full(m.nu, U_TYP)])
        self.k = self.nx + self.nu
        self.fmap = m.f.map(2 * self.k)
        self.E = np.concatenate([np.diag(self.h), -np.diag(self.h)], axis=1)  # (k, 2k) perturbations

    def __call__(self, x0, u0):
        P = np.concatenate([x0, u0])[:, None] + self.E
        F = np.array(self.fmap(P[: self.nx], P[self.nx:]))
        J = (F[:, : self.k] - F[:, self.k:]) / (2 * self.h)
        return J[:, : self.nx], J[:, self.nx:]


def richardson(m, x0, u0):
    """Fourth-order reference: (4 D(h/2) - D(h)) / 3 with central differences D, h = 1e-3 of each typical size."""
    a, b = VectorizedFD(m, 1e-3), VectorizedFD(m, 0.5e-3)
    (A1, B1), (A2, B2) = a(x0, u0), b(x0, u0)
    return (4 * A2 - A1) / 3, (4 * B2 - B1) / 3


def rel_err(J, ref):
    """max over rows of max |J - ref| / max |ref| in that row (rows of zeros skipped)."""
    scale = np.max(np.abs(ref), axis=1)
    keep = scale > 0
    return float(np.max(np.max(np.abs(J - ref), axis=1)[keep] / scale[keep]))


def main() -> None:
    print(f"bench/linearize.py{' --quick' if QUICK else ''}: {load_line()}")
    rows = []
    for n in NS:
        t0 = time.perf_counter()
        m = build_model(paper_1994(), n, "aero", tether_mass="none" if n == 1 else "lumped")
        t_build = time.perf_counter() - t0
        t0 = time.perf_counter()
        eq = find_equilibrium(m)
        t_eq = time.perf_counter() - t0
        jac, fd = m.jacobians(), VectorizedFD(m, 1e-6)
        points = [("equilibrium", eq.x)] + [(f"perturbed {k}", x) for k, (_, x) in enumerate(initial_states(m, eq.x, 3)[1:], 1)]
        for label, x in points:
            u = eq.u
            if label == "equilibrium":
                t_exact = median_time(lambda: linearize(m, eq))
                lin = linearize(m, eq)
                A, B = np.asarray(lin.A), np.asarray(lin.B)
            else:
                t_exact = median_time(lambda: [np.array(v) for v in jac(x, u, 0.0)])
                A, B = (np.array(v) for v in jac(x, u, 0.0))
            t_fd = median_time(lambda: fd(x, u))
            A_fd, B_fd = fd(x, u)
            A_ref, B_ref = richardson(m, x, u)
            e_exact = max(rel_err(A, A_ref), rel_err(B, B_ref))
            e_fd = max(rel_err(A_fd, A_ref), rel_err(B_fd, B_ref))
            rows.append(dict(n=n, nx=m.nx, label=label, t_exact=t_exact, t_fd=t_fd, e_exact=e_exact, e_fd=e_fd,
                             t_build=t_build, t_eq=t_eq))
            print(f"n={n:3d} {label:12s}: exact {fmt_time(t_exact)} | vectorized central FD {fmt_time(t_fd)} "
                  f"({t_fd / t_exact:.1f}x) | vs Richardson ref: exact <= {e_exact:.1e}, FD {e_fd:.1e} "
                  f"({e_fd / e_exact:.0f}x)", flush=True)
    print(f"\n{load_line()}")
    print("\n| n | nx | build | equilibrium | exact A, B (median) | central FD in one f.map (median) | FD / exact time "
          "(median, worst) | exact error bound (worst) | FD error (worst) |")
    print("|---|---|---|---|---|---|---|---|---|")
    ok = True
    for n in NS:
        rs = [r for r in rows if r["n"] == n]
        med, worst = median_worst([r["t_fd"] / r["t_exact"] for r in rs])
        ok &= all(r["t_fd"] >= r["t_exact"] and r["e_fd"] >= 100 * r["e_exact"] for r in rs)
        print(f"| {n} | {rs[0]['nx']} | {fmt_time(rs[0]['t_build']).strip()} | {fmt_time(rs[0]['t_eq']).strip()} | "
              f"{fmt_time(float(np.median([r['t_exact'] for r in rs]))).strip()} | "
              f"{fmt_time(float(np.median([r['t_fd'] for r in rs]))).strip()} | {med:.1f}x, {worst:.1f}x | "
              f"{max(r['e_exact'] for r in rs):.1e} | {max(r['e_fd'] for r in rs):.1e} |")
    print(f"\ntargets (every scenario): exact no slower than vectorized FD, FD error >= 100x the exact's bound -> "
          f"{'PASS' if ok else 'FAIL'}")


if __name__ == "__main__":
    main()
