"""Benchmark of tether_ocp.lqr.lqr against scipy.linalg.solve_continuous_are with the package's validation and refinement.

Question: does the hand-written CARE kernel (``tether_ocp._care``: Hamiltonian Schur + Newton–Kleinman
refinement reusing it) earn its keep against the simple alternative a competent user would pick, scipy's
``solve_continuous_are`` followed by the package's own validation (PBH tests) and the same Newton–Kleinman
refinement, gain and closed-loop eigenvalues ("scipy+refine" below, exactly the kernel's QZ fallback path)?
scipy's CARE alone (no validation, no refinement, no gain) is timed too.
Targets, every scenario: ``lqr`` no slower than scipy+refine (ratio >= 1), relative Riccati residual
(``riccati_residual``, the solution plugged back into the equation) at most 1e-12.
Scenarios: seeded tether-like random systems (n = 12, 66, 126; three seeds each, one with ``--quick``) and the
tethered-vehicle linearizations themselves (n = 1, 10, 20 segments: 12, 66, 126 states, thrust control, Bryson
weights).

What one ``lqr`` call does here: the validation (shapes, finiteness, definiteness of Q and R, then
the PBH tests on the modes with Re λ ≥ -1e-12·‖A‖₁, from one LAPACK dgeev of A with its left
eigenvectors); the real Schur form of the balanced Hamiltonian (dgees unordered, then dtrsen moves
the stable half first, with no Python selection callback); a Newton–Kleinman step reusing that
Schur form (one, on these systems); the gain; the closed-loop eigenvalues (dgeev). At 12 states
about half of the time is LAPACK (the 24 x 24 Schur form alone a quarter), the rest numpy and
Python call overhead.

Setup: seeded random systems shaped like a linearized tethered vehicle: lightly damped oscillators
(ζ in [1e-3, 5e-2], ω log-uniform in [1e-3, 1] rad/s), two unstable oscillators and one unstable
real mode, mixed by a random well-conditioned change of coordinates; dense B with m = 3 or 6
inputs; Bryson-like diagonal Q spanning four decades; R = I. Both solvers run in the same process,
interleaved in chunks, on the same matrices; the table prints medians.

Run ``python bench/lqr.py`` (about 20 s; under a minute in any case). BLAS runs single-threaded by
default (``--blas-threads N`` sets OPENBLAS_NUM_THREADS / OMP_NUM_THREADS before numpy is imported;
``--blas-threads 0`` leaves the environment alone): at these sizes a second OpenBLAS thread gains
nothing even on an idle 2-core machine, and on a loaded one its spin-waiting made both solvers
10-60x slower, so multithreaded numbers measure the machine's load rather than the algorithms.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

# -- configuration (the BLAS thread count must be fixed before numpy loads) ------------------------
_parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
_parser.add_argument("--blas-threads", type=int, default=1,
                     help="OpenBLAS/OpenMP threads (default 1; 0 = leave the environment alone)")
_parser.add_argument("--quick", action="store_true", help="fewer repeats (smoke test, ~5 s)")
_args = _parser.parse_args()
if _args.blas_threads > 0:
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(_args.blas_threads)

import numpy as np  # noqa: E402
import scipy  # noqa: E402
import scipy.linalg as sla  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from tether_ocp._care import _refined_stabilizing  # noqa: E402
from tether_ocp.lqr import _prepare, lqr, riccati_residual  # noqa: E402

# (n states, m inputs, repeats of each solver); a case stops repeating after CASE_BUDGET_S seconds
# (at least 3 repeats), which keeps the whole run under a minute even on a loaded machine
CASES = [(12, 3, 2000), (66, 6, 40), (126, 6, 15)]
SEEDS = (0,) if _args.quick else (0, 1, 2)
TETHER_SEGMENTS = (1,) if _args.quick else (1, 10, 20)
CASE_BUDGET_S = 5.0 if _args.quick else 8.0
TARGET_RESIDUAL = 1e-12


def scipy_refined(A, B, Q, R):
    """scipy's CARE, then the package's validation, Newton–Kleinman refinement, gain and closed-loop eigenvalues."""
    p = _prepare(A, B, Q, R, None)
    X = sla.solve_continuous_are(A, B, Q, R)
    return _refined_stabilizing(p, 0.5 * (X + X.T), np.ones(A.shape[0]), None)  # (S, K, E, residual, steps)


def tether_system(n_segments: int):
    from tether_ocp import build_model, find_equilibrium, linearize, paper_1994
    from tether_ocp.lqr import bryson
    from tether_ocp.weights import max_control_vector, max_state_vector

    m = build_model(paper_1994(), n_segments, "thrust", tether_mass="none" if n_segments == 1 else "lumped")
    eq = find_equilibrium(m)
    lin = linearize(m, eq)
    Q, R = bryson(max_state_vector(m, eq.x), max_control_vector(m))
    return np.array(lin.A), np.array(lin.B), Q, R


def tether_like_system(n: int, m: int, seed: int):
    """A, B, Q, R: n/2 - 3 lightly damped oscillators, 2 unstable oscillators, 1 unstable and
    1 stable real mode, in mixed coordinates x = T z (cond(T) ≈ 10)."""
    rng = np.random.default_rng(seed)
    blocks = []
    n_osc = n // 2 - 1
    for i in range(n_osc):
        w = float(np.exp(rng.uniform(np.log(1e-3), np.log(1.0))))
        zeta = rng.uniform(1e-3, 5e-2)
        sigma = -zeta * w if i >= 2 else rng.uniform(0.01, 0.1) * w  # two unstable oscillators
        wd = w * np.sqrt(1.0 - zeta**2)
        blocks.append(np.array([[sigma, wd], [-wd, sigma]]))
    blocks.append(np.diag([rng.uniform(1e-3, 1e-2), -rng.uniform(0.1, 1.0)]))  # unstable + stable real
    Am = sla.block_diag(*blocks)
    U1, _ = np.linalg.qr(rng.standard_normal((n, n)))
    U2, _ = np.linalg.qr(rng.standard_normal((n, n)))
    T = U1 @ np.diag(np.exp(rng.uniform(-1.15, 1.15, n))) @ U2
    A = T @ Am @ np.linalg.inv(T)
    B = rng.standard_normal((n, m)) / np.sqrt(n)
    Q = np.diag(10.0 ** rng.uniform(-2.0, 2.0, n))
    R = np.eye(m)
    return A, B, Q, R


def median_ms(samples: list[float]) -> float:
    return 1e3 * float(np.median(samples))


def run_case(A, B, Q, R, repeats: int, label: str) -> dict:
    n, m = B.shape
    # warm-up (LAPACK workspace queries, imports, caches)
    res = lqr(A, B, Q, R)
    X = sla.solve_continuous_are(A, B, Q, R)
    ref = scipy_refined(A, B, Q, R)
    wall = {"lqr": [], "scipy+refine": [], "scipy": [], "valid": []}
    calls = {"lqr": lambda: lqr(A, B, Q, R), "scipy+refine": lambda: scipy_refined(A, B, Q, R),
             "scipy": lambda: sla.solve_continuous_are(A, B, Q, R), "valid": lambda: _prepare(A, B, Q, R, None)}
    # Chunked interleaving: each solver runs `chunk` calls in a row, then the next one; chunks share slow
    # machine-load drifts between the solvers.
    chunk = max(1, repeats // 10)
    t_case = time.perf_counter()
    while len(wall["lqr"]) < repeats:
        if len(wall["lqr"]) >= 3 and time.perf_counter() - t_case > CASE_BUDGET_S:
            break
        for name, call in calls.items():
            for _ in range(chunk):
                t0 = time.perf_counter()
                call()
                wall[name].append(time.perf_counter() - t0)
    row = dict(label=label, n=n, m=m, unstable=int(np.count_nonzero(np.linalg.eigvals(A).real >= 0.0)),
               repeats=len(wall["lqr"]), res_lqr=res.riccati_residual, res_ref=ref[3],
               res_scipy=riccati_residual(A, B, Q, R, X), dS=float(np.max(np.abs(res.S - ref[0])) / np.max(np.abs(ref[0]))),
               method=f"{res.method}({res.newton_steps})")
    for name in calls:
        row[f"{name}_ms"] = median_ms(wall[name])
    return row


def main() -> int:
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "unset")
    if _args.blas_threads > 0:
        threads += " (set by this script; --blas-threads 0 keeps the environment)"
    print(f"tether_ocp.lqr benchmark  numpy {np.__version__}  scipy {scipy.__version__}  "
          f"cpus {os.cpu_count()}  OPENBLAS_NUM_THREADS={threads}  load avg (1 min) before: {os.getloadavg()[0]:.2f}")
    rows = []
    t_start = time.perf_counter()
    for n, m, repeats in CASES:
        for seed in SEEDS:
            A, B, Q, R = tether_like_system(n, m, seed=n + 1000 * seed)
            rows.append(run_case(A, B, Q, R, max(3, repeats // 10) if _args.quick else repeats, f"random seed {seed}"))
    for n_seg in TETHER_SEGMENTS:
        A, B, Q, R = tether_system(n_seg)
        rows.append(run_case(A, B, Q, R, 200 if n_seg == 1 else 20, f"tether n={n_seg}"))
    head = (f"{'case':>14} {'n':>4} {'m':>2} {'Re>=0':>5} {'reps':>5} | {'lqr':>9} {'scipy+ref':>9} {'ratio':>6} "
            f"{'scipy':>9} {'(valid.)':>9} | {'resid lqr':>9} {'scipy+ref':>9} {'scipy':>9} {'dS':>8} {'method':>15}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['label']:>14} {r['n']:>4} {r['m']:>2} {r['unstable']:>5} {r['repeats']:>5} | {r['lqr_ms']:>9.3f} "
              f"{r['scipy+refine_ms']:>9.3f} {r['scipy+refine_ms'] / r['lqr_ms']:>6.2f} {r['scipy_ms']:>9.3f} "
              f"{r['valid_ms']:>9.3f} | {r['res_lqr']:>9.1e} {r['res_ref']:>9.1e} {r['res_scipy']:>9.1e} "
              f"{r['dS']:>8.1e} {r['method']:>15}")
    print("times: medians in ms per call (wall clock); 'valid.' = the validation incl. PBH tests (inside both lqr and "
          "scipy+ref); residuals relative, as in riccati_residual; dS = max|S_lqr - S_scipy+ref| / max|S|")
    print(f"load avg (1 min) after: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cpus")
    print("\n| states | scenarios | lqr median | scipy+refine median | ratio median, worst | scipy CARE alone median | "
          "worst residual lqr | worst residual scipy+refine | worst residual scipy alone |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in sorted({r["n"] for r in rows}):
        rs = [r for r in rows if r["n"] == n]
        ratios = [r["scipy+refine_ms"] / r["lqr_ms"] for r in rs]
        print(f"| {n} | {len(rs)} | {np.median([r['lqr_ms'] for r in rs]):.3f} ms | "
              f"{np.median([r['scipy+refine_ms'] for r in rs]):.3f} ms | {np.median(ratios):.2f}, {min(ratios):.2f} | "
              f"{np.median([r['scipy_ms'] for r in rs]):.3f} ms | {max(r['res_lqr'] for r in rs):.1e} | "
              f"{max(r['res_ref'] for r in rs):.1e} | {max(r['res_scipy'] for r in rs):.1e} |")
    fast = all(r["scipy+refine_ms"] >= r["lqr_ms"] for r in rows)
    worst = max(r["res_lqr"] for r in rows)
    good_res = worst <= TARGET_RESIDUAL
    print(f"{'PASS' if fast else 'FAIL'}  lqr no slower than scipy+refine in every scenario")
    print(f"{'PASS' if good_res else 'FAIL'}  residual: worst {worst:.1e} <= {TARGET_RESIDUAL:.0e}")
    print(f"total {time.perf_counter() - t_start:.1f} s")
    return 0 if (good_res and fast) else 1


if __name__ == "__main__":
    sys.exit(main())
