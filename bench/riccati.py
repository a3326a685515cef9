"""Benchmark: the backward Riccati solve of the maneuver law (paper Eqs. 22–23) over 3000 s.

Question: how fast and how accurate is :func:`tether_ocp.finite_horizon.finite_horizon_lq`'s exact
method (the Riccati flow map in the scattering form of the Hamiltonian exponential, with doubling)
against a plain explicit integrator, scipy ``solve_ivp`` RK45 on the vectorized Riccati equation (S and s together), for the
tethered-vehicle linear models with n = 1, 10, 20 tether segments (state dimension 6n + 6)?

Setup: Q = I, R = I, S_f = 100 I, z_f = 1e-2 in the first two entries (the vehicle-end in-plane and
out-of-plane tether angles φ₁, θ₁, rad), horizon 3000 s, values stored on a 10 s grid.
Accuracy reference, independent of the package's algebra: the Hamiltonian exponential of the
system augmented by a constant state (``S̃ = [[S, −s], [−sᵀ, c]]``), ``[X; Y] = e^{−H̃h}[I; S̃]``,
``S̃ ← Y X⁻¹`` restarted every substep (Davison–Maki), at a few times; RK45, where it finishes, is
a second independent check over the whole grid.
RK45 runs at rtol 1e-10, atol 1e-12·max|S_f|, capped at ``--rk45-cap`` seconds of wall time.

Models: ``from tether_ocp import paper_1994, build_model, find_equilibrium, linearize`` (aerodynamic
control). With ``--stand-in``, or if that API is not importable, a synthetic stand-in
(:func:`_stand_in_model`, deletable) is used and the output says so.

Timings are medians of repeated runs in one process (RK45 runs once for n > 1). The exact method
uses numpy only: scipy's ``expm`` on small matrices was 100x slower under load when numpy's and
scipy's bundled OpenBLAS thread pools contend. ``--blas-threads N`` sets the BLAS thread count
before numpy loads (default: leave the environment alone).

Run: ``python bench/riccati.py [--stand-in] [--rk45-cap SECONDS] [--segments 1 10 20]``
(about 1.5 min; under 3 min in any case).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

# -- the BLAS thread count must be fixed before numpy loads
_parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
_parser.add_argument("--stand-in", action="store_true", help="use the synthetic stand-in model")
_parser.add_argument("--rk45-cap", type=float, default=40.0, help="wall-time cap of one RK45 run [s]")
_parser.add_argument("--segments", type=int, nargs="+", default=[1, 10, 20])
_parser.add_argument("--blas-threads", type=int, default=None, help="OpenBLAS/OpenMP threads (default: environment)")
_args = _parser.parse_args()
if _args.blas_threads is not None:
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(_args.blas_threads)

import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from tether_ocp.finite_horizon import finite_horizon_lq  # noqa: E402

HORIZON = 3000.0  # s
GRID_STEP = 10.0  # s
RK45_RTOL = 1e-10


# ---------------------------------------------------------------- models
def _stand_in_model(n_segments: int) -> tuple[np.ndarray, np.ndarray]:
    """Synthetic stand-in for the tether linearization (written before the real API existed; deletable).

    3(n+1) lightly damped oscillators (ζ = 1e-3, one mode at ζ = −2e-3 like the paper's
    aerodynamically unstable mode), frequencies log-spaced from 2e-3 rad/s to 0.5·n rad/s
    (0.5 rad/s for n = 1, 5 for n = 10, 10 for n = 20), mixed by a fixed random orthogonal change of
    coordinates; three inputs acting on the modal velocities with weak (1e-2) authority.
    """
    n_osc = 3 * n_segments + 3
    rng = np.random.default_rng(1994 + n_segments)
    omega = np.geomspace(2e-3, 0.5 * n_segments, n_osc)
    zeta = np.full(n_osc, 1e-3)
    zeta[n_osc // 3] = -2e-3
    blocks = [np.array([[0.0, 1.0], [-w * w, -2 * z * w]]) for w, z in zip(omega, zeta)]
    Az = scipy.linalg.block_diag(*blocks)
    Bz = np.zeros((2 * n_osc, 3))
    Bz[1::2] = 1e-2 * rng.normal(size=(n_osc, 3))
    T = np.linalg.qr(rng.normal(size=(2 * n_osc, 2 * n_osc)))[0]
    return T @ Az @ T.T, T @ Bz


def load_model(n_segments: int, stand_in: bool) -> tuple[np.ndarray, np.ndarray, str]:
    """``(A, B, source)`` of the linearized tethered-vehicle model with aerodynamic control (SI)."""
    if not stand_in:
        try:
            from tether_ocp import build_model, find_equilibrium, linearize, paper_1994
        except ImportError:
            pass
        else:
            m = build_model(paper_1994(), n_segments=n_segments, control="aero")
            eq = find_equilibrium(m)
            lin = linearize(m, eq)
            return np.asarray(lin.A, float), np.asarray(lin.B, float), "paper_1994 linearization"
    A, B = _stand_in_model(n_segments)
    return A, B, "SYNTHETIC STAND-IN" + ("" if stand_in else " (tether_ocp API not importable)")


def problem(A: np.ndarray, B: np.ndarray):
    nx, nu = B.shape
    z_f = np.zeros(nx)
    z_f[:2] = 1e-2  # φ₁, θ₁ [rad]
    return np.eye(nx), np.eye(nu), 100.0 * np.eye(nx), z_f


# ---------------------------------------------------------------- the two solvers
def solve_exact(A, B, Q, R, S_f, z_f):
    return finite_horizon_lq(A, B, Q, R, S_f=S_f, z_f=z_f, t_f=HORIZON, method="exact", grid_step=GRID_STEP)


class _Timeout(Exception):
    pass


def solve_rk45(A, B, Q, R, S_f, z_f, cap: float):
    """RK45 on (vec S, s) in backward time τ; returns (S (n_τ, n, n), s (n_τ, n), status text)."""
    n = A.shape[0]
    G = B @ np.linalg.solve(R, B.T)
    tau = np.arange(0.0, HORIZON + GRID_STEP / 2, GRID_STEP)
    start = time.perf_counter()
    calls, reached = [0], [0.0]

    def rhs(tau_, y):
        calls[0] += 1
        reached[0] = max(reached[0], tau_)
        if calls[0] % 200 == 0 and time.perf_counter() - start > cap:
            raise _Timeout
        S = y[: n * n].reshape(n, n)
        s = y[n * n :]
        dS = A.T @ S + S @ A - S @ G @ S + Q
        ds = (A - G @ S).T @ s
        return np.concatenate([dS.ravel(), ds])

    y0 = np.concatenate([S_f.ravel(), S_f @ z_f])
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            sol = solve_ivp(rhs, (0.0, HORIZON), y0, method="RK45", t_eval=tau, rtol=RK45_RTOL,
                            atol=1e-12 * np.max(np.abs(S_f)))
    except _Timeout:
        return None, None, (f"stopped by the {cap:g} s cap after {calls[0]} RHS calls, "
                            f"at τ = {reached[0]:.0f} of {HORIZON:g} s")
    if not sol.success or sol.y.shape[1] != len(tau) or not np.all(np.isfinite(sol.y)):
        return None, None, f"failed: {sol.message} ({calls[0]} RHS calls, τ = {reached[0]:.0f} s)"
    Y = sol.y.T[::-1]  # ascending t
    return Y[:, : n * n].reshape(-1, n, n), Y[:, n * n :], f"ok, {calls[0]} RHS calls"


# ---------------------------------------------------------------- independent reference
def hamiltonian_reference(A, B, Q, R, S_f, z_f, taus, budget=15.0):
    """``S(τ), s(τ)`` at the requested backward times from the Hamiltonian exponential.

    With ``Φ = e^{−H̃h}`` (scipy ``expm``) the exact step is the linear-fractional map
    ``S̃ ← (Φ₂₁ + Φ₂₂S̃)(Φ₁₁ + Φ₁₂S̃)⁻¹`` (Davison–Maki restarted every substep ``h ≤ 1/ρ(H̃)``).
    It shares no code and no algebra with the scattering/doubling form of the package. (A QR-
    orthonormalized subspace ``S = Y X⁻¹`` was tried first and loses ``ε·cond(S)`` ≈ 1e-7 here.)
    Returns a dict τ -> (S, s) for the times reached within ``budget`` seconds of wall time.
    """
    n = A.shape[0]
    N = n + 1
    G = B @ np.linalg.solve(R, B.T)
    At = np.zeros((N, N))
    At[:n, :n] = A
    Gt = np.zeros((N, N))
    Gt[:n, :n] = G
    Qt = np.zeros((N, N))
    Qt[:n, :n] = Q
    St = np.zeros((N, N))
    St[:n, :n], St[:n, n], St[n, :n], St[n, n] = S_f, -S_f @ z_f, -S_f @ z_f, z_f @ S_f @ z_f
    H = np.block([[At, -Gt], [-Qt, -At.T]])
    rho = max(float(np.max(np.abs(np.linalg.eigvals(H).real))), 1e-6)
    h = GRID_STEP / np.ceil(GRID_STEP / min(GRID_STEP, 1.0 / rho))
    Phi = scipy.linalg.expm(-H * h)
    out, tau, start = {}, 0.0, time.perf_counter()
    for target in sorted(taus):
        for _ in range(int(round((target - tau) / h))):
            X = Phi[:N, :N] + Phi[:N, N:] @ St
            Y = Phi[N:, :N] + Phi[N:, N:] @ St
            St = np.linalg.solve(X.T, Y.T).T
            St = 0.5 * (St + St.T)
            if time.perf_counter() - start > budget:
                return out
        tau = target
        out[target] = (St[:n, :n].copy(), -St[:n, n].copy())
    return out


def rel(a, b) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


# ---------------------------------------------------------------- main
def run(n_segments: int, stand_in: bool, cap: float, repeats: int) -> dict:
    A, B, source = load_model(n_segments, stand_in)
    Q, R, S_f, z_f = problem(A, B)
    nx = A.shape[0]
    eig = np.linalg.eigvals(A)
    print(f"\n== n = {n_segments} segments: {nx} states, {B.shape[1]} inputs; model: {source}")
    print(f"   open loop: max Re λ = {eig.real.max():.3g} 1/s, max |λ| = {np.abs(eig).max():.3g} rad/s")

    times, lq = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        lq = solve_exact(A, B, Q, R, S_f, z_f)
        times.append(time.perf_counter() - t)
    t_exact = statistics.median(times)
    print(f"   exact : median {t_exact * 1e3:9.2f} ms over {repeats} runs  ({len(lq.t)} grid points)")

    taus = [10.0, 100.0, 1000.0, HORIZON]
    ref = hamiltonian_reference(A, B, Q, R, S_f, z_f, taus)
    errs = {tau: (rel(lq.S(HORIZON - tau), Sr), rel(lq.s(HORIZON - tau), sr)) for tau, (Sr, sr) in ref.items()}
    for tau, (eS, es) in errs.items():
        print(f"           vs Hamiltonian at τ = {tau:6.0f} s: rel. err S {eS:.2e}, s {es:.2e}")
    if len(ref) < len(taus):
        print(f"           (Hamiltonian reference too costly beyond τ = {max(ref) if ref else 0:g} s)")
    A_ulp = A * (1 + np.finfo(float).eps * np.random.default_rng(0).standard_normal(A.shape))
    floor = rel(solve_exact(A_ulp, B, Q, R, S_f, z_f).S_grid[0], lq.S_grid[0])
    print(f"           cond S(t0) = {float(np.linalg.cond(lq.S_grid[0])):.2g}; conditioning: A perturbed by "
          f"1 ulp moves S(t0) by {floor:.1e} (relative)")
    sym = max(float(np.max(np.abs(S - S.T))) for S in lq.S_grid)
    min_eig = min(float(np.linalg.eigvalsh(S).min()) for S in lq.S_grid)
    print(f"           max |S − Sᵀ| = {sym:.1e}, min eig S = {min_eig:.3g}, finite: {bool(np.all(np.isfinite(lq.S_grid)))}")

    rk_times, rk_msg, rk_err = [], "", None
    for _ in range(repeats if n_segments == 1 else 1):
        t = time.perf_counter()
        S_rk, s_rk, rk_msg = solve_rk45(A, B, Q, R, S_f, z_f, cap)
        rk_times.append(time.perf_counter() - t)
        if S_rk is None:
            break
    t_rk = statistics.median(rk_times)
    if S_rk is not None:
        rk_err = (rel(S_rk, lq.S_grid), rel(s_rk, lq.s_grid))
        print(f"   RK45  : median {t_rk * 1e3:9.2f} ms over {len(rk_times)} runs ({rk_msg}); "
              f"rel. diff from exact S {rk_err[0]:.1e}, s {rk_err[1]:.1e}")
        print(f"   speed-up exact vs RK45: {t_rk / t_exact:.1f}x")
    else:
        print(f"   RK45  : {rk_msg} ({t_rk:.1f} s wall); exact finished in {t_exact:.3f} s "
              f"(≥ {t_rk / t_exact:.0f}x)")
    return dict(n=n_segments, t_exact=t_exact, t_rk=t_rk, rk_ok=S_rk is not None, errs=errs, rk_err=rk_err)


def main() -> None:
    args = _args
    print(f"Riccati bench: horizon {HORIZON:g} s, grid {GRID_STEP:g} s, Q = I, R = I, S_f = 100 I; "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")
    results = [run(n, args.stand_in, args.rk45_cap, repeats=5 if n == 1 else 3) for n in args.segments]
    print("\nsummary (medians):")
    print("  n   exact [ms]   RK45 [ms]     ratio   max rel err S vs Hamiltonian")
    for r in results:
        worst = max((e[0] for e in r["errs"].values()), default=float("nan"))
        rk = f"{r['t_rk'] * 1e3:10.1f}" if r["rk_ok"] else f"{'>' + format(r['t_rk'], '.0f') + ' s':>10}"
        print(f"  {r['n']:<3d} {r['t_exact'] * 1e3:10.2f} {rk}  {r['t_rk'] / r['t_exact']:8.1f}x   {worst:.1e}")


if __name__ == "__main__":
    main()
