"""Benchmark: the stabilised OCP (issue 12) on maneuver 1 with limits that bind, slack and the angle-of-attack bound.

Faithful preset, n = 1, aerodynamic control, +1 deg in theta_1 and phi_1 in 2000 s, the study's weights (1e-3 x
Bryson Q, Bryson R, terminal S_f), deflection limits +-5 deg (they bind), eps >= 0 at every collocation point and
|alpha|, |beta| <= 20 deg. The default discretization: N = 100 intervals, the LQR inner gain (Bryson weights) inside
the dynamics, u = u_eq - K (x - x_eq) + c with the correction c continuous and piecewise linear (``control_hold=
"linear"``), two 3-point Radau IIA steps per 20 s interval (``--substeps 1 --degree 4``: the cheaper setting that
passes on maneuver 1 but not on maneuver 2 at +-20 deg, rates 2.2 %). Warm start: the saturated terminal-LQ closed loop sampled at
the nodes. Prints, per solver (Ipopt, fatrop, and the same discretization written as a plain CasADi ``Opti`` direct
collocation solved by Ipopt), the median of 3 solves: success, iterations, cost, build time (transcription, solver
construction, initial guess; for Opti the graph and nlpsol's construction), solve time (Ipopt's own wall time) and its
split by oracle (nlp_f, nlp_g, nlp_grad_f, nlp_jac_g, nlp_hess_l, and the rest: the KKT factorizations and Ipopt's
own work), the active constraints; then the one-interval defects of the plan (each interval replayed by CVODES from
the plan's node under the plan's law, as a share of each state's excursion) and PASS/FAIL against the targets:
attitude and rate defects <= 1 %, tether <= 0.1 %; solve <= 10 s with the default solver on the 2-core machine;
>= 3x faster than the Opti baseline. The Ipopt row uses ``derivatives="interval"`` (the default: the Jacobian and Hessian
assembled from each interval's own derivatives, seconds of build) and the toolbox's MUMPS settings (pivot tolerance 1e-4,
AMD ordering); ``--expand`` adds one solve with ``"expand"`` (the whole NLP expanded before differentiation: 14 s of build
on the 2-core machine, minutes on a loaded one) for the comparison of build times and iterates. The Opti baseline gets
the same tolerance and pivot tolerance and MUMPS' own ordering (what a user of Opti gets); a second Opti row, reported,
gets our AMD ordering too, so that the ratio's share from the ordering alone is on the page.
The Ipopt rows (ours and Opti's) use ``--mu`` (default ``monotone``, the toolbox's; ``adaptive`` cut the KKT work on
this problem tenfold, 20.6 to 2.2 s of CPU, mostly inertia corrections, in 70 iterations against 58, but took 136
against 28 on ``--quick``) and ours evaluates its interval derivatives on ``--threads`` threads (default 2, the
machine's cores; the same numbers as serially).
Run: python bench/ocp.py [--quick] [--step S] [--solver ipopt|fatrop|all] [--substeps K] [--degree D] [--limit DEG] [--repeats R]
[--mu adaptive|monotone] [--threads T] [--expand]
(--quick: a 200 s move at N = 10, Ipopt and Opti only, one solve each; under a minute.)
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # MUMPS' BLAS calls are tiny; a second thread only spins

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

from tether_ocp import ActuatorLimits, TimeVaryingFeedback, build_model, find_equilibrium, finite_horizon_lq, linearize, paper_1994, simulate  # noqa: E402
from tether_ocp.ocp import (AngleOfAttackBounds, ControlBounds, OCPOptions, OCPSpec, TetherSlack, interval_defects,  # noqa: E402
                            radau_iia, resolve_inner_gain, solve_ocp)
from tether_ocp.ocp.inner import inner_law  # noqa: E402
from tether_ocp.weights import TERMINAL_LIMITS, maneuver_weights, max_control_vector, max_state_vector  # noqa: E402

ATTITUDE = ("Phi", "Theta", "Psi", "p", "q", "r")


def problem(t_f, angle_deg, N, limit_deg, options):
    """(model, spec) of the benchmark maneuver, warm-started from the saturated terminal-LQ closed loop."""
    # the paper's massless tether (the model these timings were first measured on; with the tether's mass lumped on
    # the vehicle the saturated terminal-LQ warm start leaves the model's range at +-5 deg)
    m = build_model(paper_1994(), 1, "aero", tether_mass="none")
    eq = find_equilibrium(m)
    lin = linearize(m, eq)
    Qb, R, S_f = maneuver_weights(m, eq.x, TERMINAL_LIMITS)
    z_f = np.zeros(m.nx)
    z_f[m.idx_theta(1)] = z_f[m.idx_phi(1)] = np.radians(angle_deg)
    lq = finite_horizon_lq(lin.A, lin.B, 1e-3 * Qb, R, S_f=S_f, z_f=z_f, t_f=t_f, grid_step=t_f / 400)
    lim = ActuatorLimits.symmetric(np.radians([limit_deg] * 3))
    warm = simulate(m, eq.x, t_f, TimeVaryingFeedback.from_lq(lq, eq, limits=lim), t_eval=np.linspace(0.0, t_f, N + 1))
    spec = OCPSpec(t_f=t_f, n_intervals=N, x0=eq.x, x_eq=eq.x, u_eq=eq.u, Q=1e-3 * Qb, R=R, S_f=S_f, z_f=z_f,
                   constraints=(ControlBounds(lim.u_min, lim.u_max), TetherSlack(intermediate=True), AngleOfAttackBounds()),
                   state_scale=max_state_vector(m, eq.x), control_scale=max_control_vector(m),
                   warm_start=(warm.x, warm.u_applied[:-1]), inner_gain="lqr", options=options)
    return m, spec


def opti_baseline(m, spec, mu="monotone", ordering=None):
    """The same discretization (inner law, linear hold, Radau, constraints, scaling, warm start) as a plain CasADi Opti
    direct collocation: one symbolic expression per collocation point, Opti's defaults, Ipopt with the same tolerance."""
    opts, N, h = spec.options, spec.N, spec.t_f / spec.N
    K = resolve_inner_gain(m, spec)
    law = inner_law(m.f_t, m.nx, m.nu, spec.x_eq, spec.u_eq, K, opts.control_hold)
    tau, C, D, B = radau_iia(opts.degree)
    nxa, nu, d = law.nxa, m.nu, opts.degree
    Dx, Dv = law.scales(np.asarray(spec.state_scale, float), np.asarray(spec.control_scale, float), h)
    xe, ve = law.xe_a, law.ve
    Qa, Sa = np.pad(spec.Q, ((0, nxa - m.nx), (0, nxa - m.nx))), np.pad(spec.S_f, ((0, nxa - m.nx), (0, nxa - m.nx)))
    za = np.pad(spec.z_f, (0, nxa - m.nx))
    aoa = m.outputs
    eps = [i for i, n in enumerate(m.state_names) if n.startswith("eps_")]
    cb = next(c for c in spec.constraints if isinstance(c, ControlBounds))
    lim = next(c.limit for c in spec.constraints if isinstance(c, AngleOfAttackBounds))
    t_build = time.perf_counter()
    opti = ca.Opti()
    Xs, Vs = opti.variable(nxa, N + 1), opti.variable(nu, N)
    X, V = xe[:, None] + Dx[:, None] * Xs, ve[:, None] + Dv[:, None] * Vs
    xw, vw = law.to_decision(*spec.warm_start, h)
    opti.set_initial(Xs, ((xw - xe) / Dx).T)
    opti.set_initial(Vs, ((vw - ve) / Dv).T)
    J = 0
    opti.subject_to(X[:m.nx, 0] == spec.x0)

    def path(x, v, t):
        u = law.applied(x, v)
        opti.subject_to(opti.bounded(cb.u_min, u, cb.u_max))
        ab = aoa(x=x[:m.nx], u=u, t=t)
        opti.subject_to(opti.bounded(-lim, ca.vertcat(ab["alpha"], ab["beta"]), lim))
        opti.subject_to(x[eps] >= 0)
        return u

    path(X[:, 0], V[:, 0], 0.0)
    S = opts.substeps
    hs = h / S
    for k in range(N):
        xa = X[:, k]
        for i in range(S):  # S Radau steps of d points per interval, the stage values as variables
            Zs = opti.variable(nxa, d)
            Z = xe[:, None] + Dx[:, None] * Zs
            opti.set_initial(Zs, np.tile(((xw[k + 1] - xe) / Dx)[:, None], (1, d)))
            pts = [xa] + [Z[:, j] for j in range(d)]
            for j in range(d):
                t = (k + (i + tau[j]) / S) * h
                slope = sum(C[r, j] * pts[r] for r in range(d + 1))
                opti.subject_to((slope - hs * law.f_a(pts[j + 1], V[:, k], t)) / Dx == 0)
                u = path(pts[j + 1], V[:, k], t)
                dx = pts[j + 1] - xe
                J += hs * B[j + 1] * 0.5 * (ca.dot(dx, Qa @ dx) + ca.dot(u - spec.u_eq, spec.R @ (u - spec.u_eq)))
            xa = Z[:, d - 1]
        opti.subject_to((X[:, k + 1] - xa) / Dx == 0)
    miss = X[:, N] - xe - za
    opti.minimize(J + 0.5 * ca.dot(miss, Sa @ miss))
    opti.solver("ipopt", {"print_time": False, "record_time": True}, {"print_level": 0, "sb": "yes", "tol": opts.tol, "max_iter": opts.max_iter,
                                                 "mumps_pivtol": 1e-4, "mu_strategy": mu,
                                                 **({} if ordering is None else {"mumps_pivot_order": ordering})})
    t0 = time.perf_counter()
    build = t0 - t_build
    try:
        opti.solve()
        ok = True
    except RuntimeError:
        ok = False
    wall = time.perf_counter() - t0
    st = opti.stats()
    solve = float(st.get("t_wall_total", wall))  # Ipopt's own time; the rest of opti.solve() is nlpsol's construction
    g, lbg, ubg, lam = (np.array(opti.debug.value(e)).ravel() for e in (opti.g, opti.lbg, opti.ubg, opti.lam_g))
    lam_max = max(1.0, float(np.max(np.abs(lam), initial=0.0)))
    ineq = lbg < ubg
    near = np.minimum(np.abs(g - lbg), np.abs(g - ubg)) <= 1e-6 * np.where(np.isfinite(ubg - lbg), ubg - lbg, 1.0)
    active = int(np.sum(ineq & ((np.abs(lam) > 1e-8 * lam_max) | near)))
    return dict(success=ok and st.get("success", False), iterations=st.get("iter_count", -1), cost=float(opti.debug.value(opti.f)),
                build=build + wall - solve, solve=solve, phases=_phases(st), status=st.get("return_status", "?"),
                active=f"{active} of {int(ineq.sum())} inequality rows")


PHASES = ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l")


def _phases(stats: dict) -> dict:
    """Ipopt's wall time per oracle (s) and the rest (the KKT factorizations and Ipopt's own work)."""
    ph = {k: float(stats.get(f"t_wall_{k}", 0.0)) for k in PHASES}
    ph["rest"] = float(stats.get("t_wall_total", 0.0)) - sum(ph.values())
    return ph


def _row(name, runs):
    """Print the run with the median solve time; the build and each phase are medians over the runs too."""
    r = dict(runs[int(np.argsort([x["solve"] for x in runs])[len(runs) // 2])])
    r["build"] = float(np.median([x["build"] for x in runs]))
    ph = {k: float(np.median([x["phases"][k] for x in runs])) for k in (*PHASES, "rest")}
    print(f"| {name} | {r['success']} | {r['status']} | {r['iterations']} | {r['cost']:.12g} | {r['build']:.1f} s | {r['solve']:.2f} s | "
          + " | ".join(f"{ph[k]:.2f}" for k in (*PHASES, "rest")) + f" | {r['active']} |", flush=True)
    return r


def _ocp_runs(m, spec, reps):
    runs = []
    for _ in range(reps):
        r = solve_ocp(m, spec)
        runs.append(dict(success=r.success, status=r.status, iterations=r.iterations, cost=r.cost, build=r.timing["build_s"],
                         solve=r.timing.get("t_wall_total", r.solve_time), phases=_phases(r.timing), result=r,
                         active=", ".join(f"{c.name} {c.n_active}/{c.n_total}" for c in r.reports)))
    return runs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a 200 s move at N = 10, Ipopt and Opti, one solve each")
    ap.add_argument("--step", type=float, default=20.0, help="interval length, s (default 20: N = 100)")
    ap.add_argument("--substeps", type=int, default=2, help="Radau steps per interval (default 2)")
    ap.add_argument("--degree", type=int, default=3, help="Radau points per step (default 3)")
    ap.add_argument("--limit", type=float, default=5.0, help="deflection limit, deg (default 5: binds)")
    ap.add_argument("--solver", default="all", choices=("ipopt", "fatrop", "all"))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--mu", default="monotone", choices=("adaptive", "monotone"),
                    help="Ipopt barrier update, for our Ipopt rows and Opti alike (default monotone, the toolbox default)")
    ap.add_argument("--threads", type=int, default=2, help="threads of the interval derivatives (default 2: the machine's cores)")
    ap.add_argument("--expand", action="store_true",
                    help="also one Ipopt solve with derivatives='expand' (the whole NLP expanded: 14 s to minutes of build)")
    args = ap.parse_args()
    t_f, angle = (200.0, 0.1) if args.quick else (2000.0, 1.0)
    N = 10 if args.quick else max(1, int(round(t_f / args.step)))
    reps = 1 if args.quick else args.repeats
    solvers = ("ipopt",) if args.quick or args.solver == "ipopt" else ("fatrop",) if args.solver == "fatrop" else ("ipopt", "fatrop")
    print(f"maneuver +{angle:g} deg in {t_f:g} s, N = {N}, +-{args.limit:g} deg, slack, |alpha|, |beta| <= 20 deg; "
          f"inner LQR gain, linear hold, Radau {args.degree} points, {args.substeps} steps per interval; medians of {reps}")
    print("| solver | success | status | iterations | cost | build | solve (Ipopt wall) | " + " | ".join(PHASES)
          + " | rest (KKT, Ipopt) | active |")
    print("|---" * (9 + len(PHASES)) + "|")
    res = {}

    def options(solver, **kw):
        return OCPOptions(integrator="radau", substeps=args.substeps, degree=args.degree, control_hold="linear", solver=solver,
                          max_iter=300, **kw)
    ipopt_kw = {"derivatives": "interval", "threads": args.threads, "ipopt_options": {"mu_strategy": args.mu}}
    for solver in solvers:
        m, spec = problem(t_f, angle, N, args.limit, options(solver, **(ipopt_kw if solver == "ipopt" else {})))
        res[solver] = _row(solver + (f" (derivatives='interval', {args.threads} threads, mu {args.mu})" if solver == "ipopt" else " (expanded NLP)"),
                           _ocp_runs(m, spec, reps))
    if args.expand:
        m, spec = problem(t_f, angle, N, args.limit, options("ipopt", derivatives="expand", ipopt_options={"mu_strategy": args.mu}))
        res["expand"] = _row("ipopt (derivatives='expand')", _ocp_runs(m, spec, 1))
    m, spec = problem(t_f, angle, N, args.limit, options("ipopt"))  # Opti reads the discretization only
    res["opti"] = _row(f"Opti (Ipopt, mu {args.mu})", [opti_baseline(m, spec, args.mu) for _ in range(reps)])
    res["opti_amd"] = _row(f"Opti (Ipopt, mu {args.mu}, our AMD ordering; reported)", [opti_baseline(m, spec, args.mu, 0) for _ in range(reps)])
    if "ipopt" in res:
        for k in ("expand", "opti", "opti_amd"):
            if k in res:
                rel = abs(res[k]["cost"] - res["ipopt"]["cost"]) / abs(res["ipopt"]["cost"])
                print(f"{k} vs ipopt: cost relative difference {rel:.1e}, iterations {res[k]['iterations']} vs {res['ipopt']['iterations']}")
    plan = res[solvers[0]]["result"]
    t0 = time.perf_counter()
    d = interval_defects(m, spec, plan)
    print(f"\none-interval defects of the {solvers[0]} plan (share of each state's excursion; {time.perf_counter() - t0:.1f} s):")
    print(" ".join(f"{k} {v:.2e}" for k, v in d.items()))
    att, teth = max(d[k] for k in ATTITUDE), max(v for k, v in d.items() if k not in ATTITUDE)
    print(f"attitude and rates <= 1 %: {att:.2%} -> {'PASS' if att <= 1e-2 else 'FAIL'}; "
          f"tether <= 0.1 %: {teth:.3%} -> {'PASS' if teth <= 1e-3 else 'FAIL'}")
    if "ipopt" in res:
        t = res["ipopt"]["solve"]
        tb = res["ipopt"]["build"] + t
        print(f"solve <= 10 s (Ipopt, default): {t:.2f} s -> {'PASS' if t <= 10.0 else 'FAIL'}; build + solve {tb:.2f} s -> "
              f"{'PASS' if tb <= 10.0 else 'FAIL'}")
        ratio = res["opti"]["solve"] / t
        print(f">= 3x faster than the Opti baseline: {ratio:.1f}x (Opti {res['opti']['solve']:.2f} s, {res['opti']['iterations']} iterations) "
              f"-> {'PASS' if ratio >= 3 else 'FAIL'}; build + solve: "
              f"{(res['opti']['build'] + res['opti']['solve']) / tb:.1f}x; against Opti with our AMD ordering (reported): "
              f"{res['opti_amd']['solve'] / t:.1f}x")
    print(f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores: scale the times by the machine's business)")


if __name__ == "__main__":
    main()
