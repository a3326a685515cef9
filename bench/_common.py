"""Helpers shared by the benchmark scripts: timing, scenario sets, the scipy baselines, independent references.

Every bench compares the package with the strongest baseline a competent user would pick, on a small fixed,
seeded scenario set, and prints the accuracy of both sides against an independent reference beside each time.
PASS means every scenario meets its target; the summary gives the median and the worst case.
"""

from __future__ import annotations

import os
import statistics
import time
from typing import Callable

import numpy as np


def median_time(fn: Callable[[], object], repeat: int = 7, min_time: float = 0.2, max_number: int = 100000) -> float:
    """Median wall time (s) of one call of `fn`, from `repeat` batches of calls lasting >= `min_time` each."""
    fn()  # warm up (first-call setup, caches)
    number = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        dt = time.perf_counter() - t0
        if dt >= min_time or number >= max_number:
            break
        number = min(max_number, max(number * 2, int(number * min_time / max(dt, 1e-9))))
    samples = [dt / number]
    for _ in range(repeat - 1):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - t0) / number)
    return statistics.median(samples)


def fmt_time(s: float) -> str:
    return f"{s * 1e6:8.1f} us" if s < 1e-3 else f"{s * 1e3:8.2f} ms" if s < 1 else f"{s:8.2f} s "


def load_line() -> str:
    """The machine's load, to print beside timings (timings on a loaded machine are inflated; ratios less so)."""
    la = os.getloadavg()
    return f"load average {la[0]:.2f} / {la[1]:.2f} / {la[2]:.2f} on {os.cpu_count()} cpus"


def error_relative_to_excursion(x, ref, x_eq) -> float:
    """max over time and states of |x - ref| / (the state's excursion max |ref - x_eq|), over states that move."""
    exc = np.max(np.abs(ref - x_eq), axis=0)
    keep = exc > 1e-12 * np.max(exc)
    return float(np.max(np.abs(x - ref)[:, keep] / exc[keep]))


def median_worst(values) -> tuple[float, float]:
    """(median, worst = minimum) of ratios where larger is better."""
    v = [float(x) for x in values]
    return statistics.median(v), min(v)


# ---------------------------------------------------------------- scenario sets
def initial_states(model, x_eq, count: int, seed: int = 1994) -> list[tuple[str, np.ndarray]]:
    """`count` initial states: the paper's perturbation, then seeded variants (each impulse scaled by U(0.5, 1.5)
    with a random sign)."""
    from tether_ocp.paper_data import PAPER_IMPULSE, paper_perturbed_state

    out = [("paper", paper_perturbed_state(model, x_eq))]
    rng = np.random.default_rng(seed)
    for k in range(1, count):
        f = rng.uniform(0.5, 1.5, 4) * rng.choice([-1.0, 1.0], 4)
        imp = PAPER_IMPULSE
        x0 = model.state(x_eq, theta_1_dot=f[0] * imp["theta1_dot"], phi_1_dot=f[1] * imp["phi1_dot"],
                         q=f[2] * imp["q"], r=f[3] * imp["r"])
        out.append((f"seed {k}", x0))
    return out


# ---------------------------------------------------------------- the scipy baselines
def casadi_rhs_and_jacobian(xdot, x, extra_inputs=(), extra_values=()):
    """(rhs(t, x), jac(t, x)) for scipy from a CasADi expression `xdot` of `x` (and constant extra inputs):
    the same compiled expression graph the package integrates, one CasADi call per evaluation."""
    import casadi as ca

    f = ca.Function("f", [x, *extra_inputs], [xdot])
    J = ca.Function("J", [x, *extra_inputs], [ca.jacobian(xdot, x)])
    vals = [np.asarray(v, float) for v in extra_values]

    def rhs(t, y):
        return np.array(f(y, *vals)).ravel()

    def jac(t, y):
        return np.array(J(y, *vals))

    return rhs, jac


def ivp_baseline(method: str, rhs, jac, x0, T, grid, ref, x_eq, target: float, atol_unit: np.ndarray,
                 cap: float, start: float = 1e-9) -> dict:
    """scipy ``solve_ivp(method)`` at the loosest rtol (a power of ten) whose error against `ref` is <= `target`.

    Absolute tolerances ``atol_unit * rtol / 1e-10`` (the package's relation between its rtol 1e-10 and its
    per-state absolute tolerances). The search starts at `start`, loosens while the target is met and tightens
    while it is not (down to 1e-13), and stops tightening after a run over `cap` s. Returns the rtol, the wall
    time of that run (one run: these take seconds), its error, its f-calls and whether it met `target`.
    """
    from scipy.integrate import solve_ivp

    kw = {"jac": jac} if method in ("LSODA", "BDF", "Radau") else {}

    def run(rtol):
        t0 = time.perf_counter()
        try:
            sol = solve_ivp(rhs, (0.0, T), x0, method=method, t_eval=grid, rtol=rtol, atol=atol_unit * (rtol / 1e-10), **kw)
            good = sol.success and sol.y.shape[1] == len(grid)
        except Exception:  # noqa: BLE001 - a baseline that breaks is reported as not meeting the target
            sol, good = None, False
        dt = time.perf_counter() - t0
        e = error_relative_to_excursion(sol.y.T, ref, x_eq) if good else np.inf
        return dict(method=method, rtol=rtol, time=dt, err=e, nfev=sol.nfev if sol is not None else 0, met=e <= target)

    out = run(start)
    if out["met"]:
        while out["rtol"] < 1e-5:
            looser = run(out["rtol"] * 10)
            if not looser["met"]:
                break
            out = looser
        return out
    while out["rtol"] > 1e-13 and out["time"] <= cap:
        out = run(out["rtol"] / 10)
        if out["met"]:
            break
    return out


# ---------------------------------------------------------------- independent references
def baseline_rows(n: int, label: str, t_ours: float, e_ours: float, rhs, jac, x0, T, grid, ref, x_eq, atol_unit: np.ndarray,
                  methods, cap: float) -> tuple[dict, str]:
    """(row, printed line) of one scenario: our time and error, then each `solve_ivp` method tuned to our error."""
    row = dict(n=n, label=label, t=t_ours, err=e_ours)
    line = f"n={n:2d} {label:7s}: ours {fmt_time(t_ours)} (err {e_ours:.1e})"
    for meth in methods:
        b = ivp_baseline(meth, rhs, jac, x0, T, grid, ref, x_eq, e_ours, atol_unit, cap)
        row[meth] = b
        line += (f" | {meth} {fmt_time(b['time'])} (rtol {b['rtol']:.0e}, err {b['err']:.1e}, {b['nfev']} f) "
                 f"{b['time'] / t_ours:5.1f}x{'' if b['met'] else ' (did not reach our error: lower bound)'}")
    return row, line


def bdf_reference(xdot, x, x0, grid, abstol: np.ndarray, rtol: float = 1e-13) -> np.ndarray:
    """(n_t, nx) reference states: CVODES BDF with Newton iteration (not the package's Adams), rtol 1e-13,
    per-state absolute tolerances `abstol` (give them 100x tighter than the timed run's), built here from the
    CasADi expression, not through ``simulate``. `xdot` may depend on `x` only (controls substituted)."""
    import casadi as ca

    scale = abstol / 1e-14
    z = ca.SX.sym("z", x.numel())
    ode = ca.substitute(xdot, x, z * scale) / scale
    F = ca.integrator("ref", "cvodes", {"x": z, "ode": ode}, 0.0, list(map(float, grid[1:])),
                      {"abstol": 1e-14, "reltol": rtol, "max_num_steps": 10**7, "linear_multistep_method": "bdf"})
    xf = np.array(F(x0=np.asarray(x0) / scale)["xf"]).T * scale
    return np.vstack([x0, xf])


def dop853_reference(rhs, x0, grid, abstol: np.ndarray) -> np.ndarray:
    """(n_t, nx) reference states by scipy DOP853 at rtol 1e-13 (a second, explicit reference)."""
    from scipy.integrate import solve_ivp

    sol = solve_ivp(rhs, (0.0, grid[-1]), x0, method="DOP853", t_eval=grid, rtol=1e-13, atol=abstol)
    return sol.y.T
