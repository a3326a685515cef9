"""Benchmark of tether_ocp.lqr.lqr against scipy.linalg.solve_continuous_are alone.

Question: does ``lqr`` (all validation + Hamiltonian Schur + Newton–Kleinman refinement + gain +
closed-loop eigenvalues) meet its targets — at most 0.5 ms per call for 12 states, at most 80 ms for
126 states, relative Riccati residual at most 1e-12 — and how does it compare with scipy's CARE
solver alone (no validation, no gain, no eigenvalues)?

Setup: seeded random systems shaped like a linearized tethered vehicle: lightly damped oscillators
(ζ in [1e-3, 5e-2], ω log-uniform in [1e-3, 1] rad/s), two unstable oscillators and one unstable
real mode, mixed by a random well-conditioned change of coordinates; dense B with m = 3 or 6
inputs; Bryson-like diagonal Q spanning four decades; R = I. Both solvers run in the same process,
interleaved, on the same matrices; the table prints medians.

Run ``python bench/lqr.py`` (about 30 s). ``--blas-threads N`` sets OPENBLAS_NUM_THREADS /
OMP_NUM_THREADS before numpy is imported (default: leave the environment alone).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

# -- configuration (the BLAS thread count must be fixed before numpy loads) ------------------------
_parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
_parser.add_argument("--blas-threads", type=int, default=None, help="OpenBLAS/OpenMP threads (default: environment)")
_parser.add_argument("--quick", action="store_true", help="fewer repeats (smoke test, ~5 s)")
_args = _parser.parse_args()
if _args.blas_threads is not None:
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(_args.blas_threads)

import numpy as np  # noqa: E402
import scipy  # noqa: E402
import scipy.linalg as sla  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from tether_ocp.lqr import _prepare, lqr, riccati_residual  # noqa: E402

# (n states, m inputs, repeats of each solver)
CASES = [(12, 3, 2000), (66, 6, 40), (126, 6, 15)]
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
    t_lqr, t_sp, t_val = [], [], []
    for _ in range(repeats):  # interleaved, so that machine noise hits both alike
        t0 = time.perf_counter()
        lqr(A, B, Q, R)
        t1 = time.perf_counter()
        sla.solve_continuous_are(A, B, Q, R)
        t2 = time.perf_counter()
        _prepare(A, B, Q, R, None)
        t3 = time.perf_counter()
        t_lqr.append(t1 - t0)
        t_sp.append(t2 - t1)
        t_val.append(t3 - t2)
    n_unstable = int(np.count_nonzero(np.linalg.eigvals(A).real >= 0.0))
    return dict(n=n, m=m, unstable=n_unstable, repeats=repeats, lqr_ms=median_ms(t_lqr), scipy_ms=median_ms(t_sp),
                validate_ms=median_ms(t_val), res_lqr=res.riccati_residual,
                res_scipy=riccati_residual(A, B, Q, R, X), method=f"{res.method}({res.newton_steps})",
                max_re_E=float(res.E.real.max()))


def main() -> int:
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "unset")
    print(f"tether_ocp.lqr benchmark  numpy {np.__version__}  scipy {scipy.__version__}  "
          f"cpus {os.cpu_count()}  OPENBLAS_NUM_THREADS={threads}  load avg {os.getloadavg()[0]:.2f}")
    rows = []
    t_start = time.perf_counter()
    for n, m, repeats in CASES:
        rows.append(run_case(n, m, max(3, repeats // 10) if _args.quick else repeats))
    head = (f"{'n':>4} {'m':>2} {'Re≥0':>4} {'reps':>5} | {'lqr ms':>9} {'(valid.)':>9} {'scipy ms':>9} "
            f"{'scipy/lqr':>9} | {'resid lqr':>9} {'resid scipy':>11} {'method':>15} {'max Re E':>10}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['n']:>4} {r['m']:>2} {r['unstable']:>4} {r['repeats']:>5} | {r['lqr_ms']:>9.3f} "
              f"{r['validate_ms']:>9.3f} {r['scipy_ms']:>9.3f} {r['scipy_ms'] / r['lqr_ms']:>9.2f} | "
              f"{r['res_lqr']:>9.1e} {r['res_scipy']:>11.1e} {r['method']:>15} {r['max_re_E']:>10.2e}")
    print("(times are medians per call; 'valid.' = the validation alone, included in 'lqr ms'; "
          "residuals are relative, as in riccati_residual)")
    ok = True
    for r in rows:
        if r["n"] in TARGET_MS:
            good = r["lqr_ms"] <= TARGET_MS[r["n"]]
            ok &= good
            print(f"{'PASS' if good else 'FAIL'}  n = {r['n']:>3}: median {r['lqr_ms']:.3f} ms <= {TARGET_MS[r['n']]} ms")
    worst = max(r["res_lqr"] for r in rows)
    good = worst <= TARGET_RESIDUAL
    ok &= good
    print(f"{'PASS' if good else 'FAIL'}  residual: worst {worst:.1e} <= {TARGET_RESIDUAL:.0e}")
    print(f"total {time.perf_counter() - t_start:.1f} s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
