"""Benchmark: the backward Riccati solve of the maneuver law (paper Eqs. 22–23) over 3000 s.

Question: is :func:`tether_ocp.finite_horizon.finite_horizon_lq` (method "exact", validation, the grid of
S, s, c, K, k included) as fast and as accurate as the baseline a competent user would write, a 20-line
Davison–Maki stepper (one ``scipy.linalg.expm`` of the augmented Hamiltonian per run, then
``S̃ ← (Φ₂₁ + Φ₂₂S̃)(Φ₁₁ + Φ₁₂S̃)⁻¹`` per grid step)? And does the package's former kernel, the scattering form
with doubling (now its automatic fallback for stiff problems), earn its keep on these grids?

Scenarios: the tethered-vehicle linearizations (aerodynamic control) with n = 1, 10, 20 segments (6n + 6
states) on the laws' grid steps 5 s (maneuvers) and 10 s; Q = I, R = I, S_f = 100 I, z_f seeded (1e-2 rad in
the vehicle-end tether angles, random signs). ``--quick``: n = 1 and 10, 10 s.
Accuracy: the two independent algorithms (Davison–Maki and the scattering form with doubling share no algebra)
are compared with each other over the whole grid, beside the conditioning floor (how far S(t0) moves when A is
perturbed by one ulp): where they agree to within that floor, both are accurate to it.
Targets, every scenario: the package's time <= 1.5x the bare baseline stepper's (which returns S̃ only; the
package also validates and returns the S, s, c, K, k grids: about 130 ms of its 580 ms at n = 10, profiled),
and its S within 1e-9 (relative) of the independent algorithm. The like-for-like kernel comparison is the
package with each kernel ("scattering / package"). Timings: medians of 3 interleaved rounds (package,
baseline, scattering in turn; 1 round when a run exceeds 3 s) in one process, one BLAS thread unless
OPENBLAS_NUM_THREADS is set (with two threads on the shared 2-core machine every method was 3-10x slower and
the ratios noise). Run: python bench/riccati.py [--quick]
"""

from __future__ import annotations

import os
import statistics
import sys
import time

if __name__ == "__main__":  # before numpy loads (see the docstring); not when a test imports the baseline
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402

import tether_ocp._riccati_flow as flow  # noqa: E402
from _common import load_line, median_worst  # noqa: E402
from tether_ocp import build_model, find_equilibrium, linearize, paper_1994  # noqa: E402
from tether_ocp.finite_horizon import finite_horizon_lq  # noqa: E402

QUICK = "--quick" in sys.argv
HORIZON = 3000.0
SCENARIOS = [(1, 10.0), (10, 10.0)] if QUICK else [(n, h) for n in (1, 10, 20) for h in (5.0, 10.0)]
TIME_RATIO, ACCURACY = 1.5, 1e-9


def davison_maki(A, B, Q, R, S_f, z_f, t_f, h):
    """The baseline: S(t), s(t) on the grid t_f, t_f - h, ... (backward), by the restarted Davison–Maki step."""
    n = A.shape[0]
    G = B @ np.linalg.solve(R, B.T)
    N = n + 1
    At, Gt, Qt = np.zeros((N, N)), np.zeros((N, N)), np.zeros((N, N))
    At[:n, :n], Gt[:n, :n], Qt[:n, :n] = A, G, Q
    St = np.zeros((N, N))
    St[:n, :n], St[:n, n], St[n, :n], St[n, n] = S_f, -S_f @ z_f, -S_f @ z_f, z_f @ S_f @ z_f
    Phi = scipy.linalg.expm(-np.block([[At, -Gt], [-Qt, -At.T]]) * h)
    out = [St]
    for _ in range(int(round(t_f / h))):
        X = Phi[:N, :N] + Phi[:N, N:] @ St
        Y = Phi[N:, :N] + Phi[N:, N:] @ St
        St = np.linalg.solve(X.T, Y.T).T
        St = 0.5 * (St + St.T)
        out.append(St)
    return np.array([S[:n, :n] for S in out[::-1]])  # ascending time


def interleaved(fns: dict, rounds=3) -> tuple[dict, dict]:
    """Median wall time of each callable over `rounds` rounds, one call of each per round; the last outputs."""
    ts, out = {k: [] for k in fns}, {}
    for _ in range(rounds):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            out[k] = fn()
            ts[k].append(time.perf_counter() - t0)
        if max(v[-1] for v in ts.values()) > 3.0:
            break
    return {k: statistics.median(v) for k, v in ts.items()}, out


def scattering(fn):
    """Run `fn` with the package forced onto the scattering form with doubling (the former kernel)."""
    keep = flow._DM_MAX_SUBSTEPS
    flow._DM_MAX_SUBSTEPS = -1
    try:
        return fn()
    finally:
        flow._DM_MAX_SUBSTEPS = keep


def rel(a, b) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def scenario(A, B, n, h, seed) -> dict:
    nx = A.shape[0]
    rng = np.random.default_rng(seed)
    Q, R, S_f = np.eye(nx), np.eye(B.shape[1]), 100.0 * np.eye(nx)
    z_f = np.zeros(nx)
    z_f[:2] = 1e-2 * rng.choice([-1.0, 1.0], 2)
    kw = dict(S_f=S_f, z_f=z_f, t_f=HORIZON, grid_step=h)
    t, out = interleaved({"pkg": lambda: finite_horizon_lq(A, B, Q, R, **kw),
                          "dm": lambda: davison_maki(A, B, Q, R, S_f, z_f, HORIZON, h),
                          "sc": lambda: scattering(lambda: finite_horizon_lq(A, B, Q, R, **kw))})
    (t_pkg, lq), (t_dm, S_dm), (t_sc, lq_sc) = ((t[k], out[k]) for k in ("pkg", "dm", "sc"))
    A_ulp = A * (1 + np.finfo(float).eps * np.random.default_rng(0).standard_normal(A.shape))
    floor = rel(finite_horizon_lq(A_ulp, B, Q, R, **kw).S_grid[0], lq.S_grid[0])
    row = dict(n=n, nx=nx, h=h, t_pkg=t_pkg, t_dm=t_dm, t_sc=t_sc, kind=lq.message, floor=floor,
               e_pkg=rel(lq.S_grid, lq_sc.S_grid), e_dm=rel(S_dm, lq_sc.S_grid), e_sc=rel(lq_sc.S_grid, lq.S_grid))
    row["met"] = row["t_pkg"] <= TIME_RATIO * row["t_dm"] and row["e_pkg"] <= ACCURACY
    print(f"n={n:2d} ({nx:3d} states) h={h:4.0f} s: package {t_pkg * 1e3:8.1f} ms [{lq.message.split('(')[-1][:-1]}] "
          f"| baseline Davison–Maki {t_dm * 1e3:8.1f} ms (S vs scattering {row['e_dm']:.1e}) "
          f"| scattering+doubling {t_sc * 1e3:8.1f} ms | package S vs scattering {row['e_pkg']:.1e}, "
          f"1-ulp floor {floor:.1e} | package / baseline {t_pkg / t_dm:.2f}", flush=True)
    return row


def main() -> None:
    print(f"bench/riccati.py{' --quick' if QUICK else ''}: horizon {HORIZON:g} s; {load_line()}")
    rows = []
    for n, h in SCENARIOS:
        m = build_model(paper_1994(), n_segments=n, control="aero", tether_mass="none" if n == 1 else "lumped")
        lin = linearize(m, find_equilibrium(m))
        rows.append(scenario(np.asarray(lin.A), np.asarray(lin.B), n, h, seed=n))
    print(f"\n{load_line()}")
    print("\n| n | grid step | package (Davison–Maki) | baseline: Davison–Maki stepper | package / baseline | "
          "scattering + doubling (former kernel) | scattering / package | S: package vs scattering | 1-ulp floor |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['n']} | {r['h']:g} s | {r['t_pkg'] * 1e3:.1f} ms | {r['t_dm'] * 1e3:.1f} ms | "
              f"{r['t_pkg'] / r['t_dm']:.2f} | {r['t_sc'] * 1e3:.1f} ms | {r['t_sc'] / r['t_pkg']:.2f}x | "
              f"{r['e_pkg']:.1e} | {r['floor']:.1e} |")
    med, worst = median_worst([r["t_dm"] / r["t_pkg"] for r in rows])
    sc_med, sc_worst = median_worst([r["t_sc"] / r["t_pkg"] for r in rows])
    print(f"\nbaseline / package time: median {med:.2f}, worst {worst:.2f}; scattering / package: median {sc_med:.2f}, "
          f"worst {sc_worst:.2f}; worst package-vs-scattering difference {max(r['e_pkg'] for r in rows):.1e}")
    ok = all(r["met"] for r in rows)
    print(f"targets (every scenario): package <= {TIME_RATIO}x the baseline's time, S within {ACCURACY:.0e} of the "
          f"independent algorithm -> {'PASS' if ok else 'FAIL'}")


if __name__ == "__main__":
    main()
