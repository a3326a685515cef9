"""Benchmark of tether_ocp.lqr.lqr against scipy.linalg.solve_continuous_are alone.

Question: does ``lqr`` (all validation + Hamiltonian Schur + Newton–Kleinman refinement + gain +
closed-loop eigenvalues) meet its targets — at most 0.5 ms per call for 12 states, at most 80 ms for
126 states, relative Riccati residual at most 1e-12 — and how does it compare with scipy's CARE
solver alone (no validation, no gain, no eigenvalues)?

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
from tether_ocp.lqr import _prepare, lqr, riccati_residual  # noqa: E402

# (n states, m inputs, repeats of each solver); a case stops repeating after CASE_BUDGET_S seconds
# (at least 3 repeats), which keeps the whole run under a minute even on a loaded machine
CASES = [(12, 3, 2000), (66, 6, 40), (126, 6, 15)]
CASE_BUDGET_S = 15.0
TARGET_MS = {12: 0.5, 126: 80.0}
TARGET_RESIDUAL = 1e-12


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


def run_case(n: int, m: int, repeats: int) -> dict:
    A, B, Q, R = tether_like_system(n, m, seed=n)
    # warm-up (LAPACK workspace queries, imports, caches)
    res = lqr(A, B, Q, R)
    X = sla.solve_continuous_are(A, B, Q, R)
    wall = {"lqr": [], "scipy": [], "valid": []}
    cpu = {"lqr": [], "scipy": [], "valid": []}
    calls = {"lqr": lambda: lqr(A, B, Q, R), "scipy": lambda: sla.solve_continuous_are(A, B, Q, R),
             "valid": lambda: _prepare(A, B, Q, R, None)}
    # Chunked interleaving: each solver runs `chunk` calls in a row, then the next one. Chunks
    # share slow machine-load drifts between the solvers; runs within a chunk keep one solver's
    # BLAS threads from still spinning while the other is being timed (seen with multithreaded
    # OpenBLAS on this 2-core machine: a call right after a threaded one can take 10x longer).
    chunk = max(1, repeats // 10)
    t_case = time.perf_counter()
    while len(wall["lqr"]) < repeats:
        if len(wall["lqr"]) >= 3 and time.perf_counter() - t_case > CASE_BUDGET_S:
            break
        for name, call in calls.items():
            for _ in range(chunk):
                c0, t0 = time.process_time(), time.perf_counter()
                call()
                t1, c1 = time.perf_counter(), time.process_time()
                wall[name].append(t1 - t0)
                cpu[name].append(c1 - c0)
    row = dict(n=n, m=m, unstable=int(np.count_nonzero(np.linalg.eigvals(A).real >= 0.0)), repeats=len(wall["lqr"]),
               res_lqr=res.riccati_residual, res_scipy=riccati_residual(A, B, Q, R, X),
               method=f"{res.method}({res.newton_steps})")
    for name in calls:
        row[f"{name}_ms"] = median_ms(wall[name])
        row[f"{name}_cpu_ms"] = median_ms(cpu[name])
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
        rows.append(run_case(n, m, max(3, repeats // 10) if _args.quick else repeats))
    head = (f"{'n':>4} {'m':>2} {'Re≥0':>4} {'reps':>5} | {'lqr':>9} {'(valid.)':>9} {'scipy':>9} {'scipy/lqr':>9} | "
            f"{'lqr cpu':>9} {'scipy cpu':>9} | {'resid lqr':>9} {'resid scipy':>11} {'method':>15}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['n']:>4} {r['m']:>2} {r['unstable']:>4} {r['repeats']:>5} | {r['lqr_ms']:>9.3f} "
              f"{r['valid_ms']:>9.3f} {r['scipy_ms']:>9.3f} {r['scipy_ms'] / r['lqr_ms']:>9.2f} | "
              f"{r['lqr_cpu_ms']:>9.3f} {r['scipy_cpu_ms']:>9.3f} | "
              f"{r['res_lqr']:>9.1e} {r['res_scipy']:>11.1e} {r['method']:>15}")
    print("times: medians in ms per call, wall clock (perf_counter) unless 'cpu' (process_time, all threads);")
    print("'valid.' = all validation incl. PBH tests, already inside 'lqr'; residuals relative, as in riccati_residual")
    print(f"load avg (1 min) after: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cpus "
          "(other processes inflate wall times; compare the ratio)")
    for r in rows:
        if r["n"] in TARGET_MS:
            good = r["lqr_ms"] <= TARGET_MS[r["n"]]
            print(f"{'PASS' if good else 'FAIL'}  n = {r['n']:>3}: median {r['lqr_ms']:.3f} ms "
                  f"<= {TARGET_MS[r['n']]} ms")
    worst = max(r["res_lqr"] for r in rows)
    good_res = worst <= TARGET_RESIDUAL
    print(f"{'PASS' if good_res else 'FAIL'}  residual: worst {worst:.1e} <= {TARGET_RESIDUAL:.0e}")
    print(f"total {time.perf_counter() - t_start:.1f} s")
    # timings depend on the machine and its load, so only the residual target sets the exit status
    return 0 if good_res else 1


if __name__ == "__main__":
    sys.exit(main())
