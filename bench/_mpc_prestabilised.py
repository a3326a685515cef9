"""The pre-stabilised MPC part of bench/mpc.py (issue 12 item 4): step time and input accuracy on the aero cases.

In: the six aero cases of the constraint-ablation study (maneuver_1, maneuver_2, fast_2deg at +-10 and +-20 deg).
Out: a printed table and one dict per case. Flown on the *nonlinear* model, u = u_eq - K (x - x_eq) + c sampled
every 2 s (K: the sampled LQR of Bryson's weights on attitude and body rates, the index's on the tether states),
with the correction c held over 30 blocks per maneuver (block = t_f / 30: 66.7 s, 100 s, 33.3 s), terminal weight 2 x S_f with 5 x more on theta_1 and phi_1, bounds on the
total input at every block start, OSQP at the defaults (eps 1e-5, polishing): the setup of
problems/constraint_ablation.py ``fly_mpc``. Per QP step: thread CPU time (median, p95; the least of R identical
runs, which the deterministic settings make identical) and the applied input's error against the same QP solved
at eps 1e-10 with polishing (% of the bound range; polishing solves the KKT system of the converged active set,
so this reference is the exact QP solution whenever the polish succeeds), next to the closed loop's miss and
cost and the saturated terminal LQ law's. Targets: median <= 5 ms, input error <= 1 %, in every case.
"""

from __future__ import annotations

import numpy as np

ACCURACY_TARGET = 0.01  # of the input bound range
# ---------------------------------------------------------------- the pre-stabilised MPC (issue 12)
PRE_CASES = tuple((mv, lim) for mv in ("maneuver_1", "maneuver_2", "fast_2deg") for lim in (10.0, 20.0))
PRE_QUICK = (("maneuver_1", 10.0), ("fast_2deg", 10.0))
PRE_MANEUVERS = {"maneuver_1": (1.0, 2000.0), "maneuver_2": (2.0, 3000.0), "fast_2deg": (2.0, 1000.0)}  # deg, t_f s
PRE_DT, PRE_BLOCKS, PRE_TIME_TARGET = 2.0, 30, 5e-3
PRE_TERMINAL_SCALE = 2.0  # the MPC's terminal weight / S_f, the ablation's (Config.mpc_terminal_scale); the index keeps S_f
PRE_TARGET_SCALE = 5.0  # and x this more on the target states theta_1, phi_1 (Config.mpc_target_scale)


def _pre_setup(maneuver: str, limit_deg: float):
    from tether_ocp import ActuatorLimits, build_model, find_equilibrium, linearize, paper_1994
    from tether_ocp.weights import TERMINAL_LIMITS, maneuver_weights

    model = build_model(paper_1994(), 1, "aero", tether_mass="none")  # the ablation's model: the paper's massless tether
    eq = find_equilibrium(model)
    lin = linearize(model, eq)
    Qb, R, S_f = maneuver_weights(model, eq.x, TERMINAL_LIMITS)
    deg, t_f = PRE_MANEUVERS[maneuver]
    z_f = np.zeros(model.nx)
    z_f[[model.state_names.index("theta_1"), model.state_names.index("phi_1")]] = np.radians(deg)
    x_min = np.full(model.nx, -np.inf)
    x_min[model.idx_eps_all] = 0.0
    # the inner gain: the sampled LQR of Bryson's weights on the attitude and body rates (a stiff attitude loop)
    # and the index's 1e-3 x Bryson on the tether states (measured: with 1e-3 x Bryson everywhere fast_2deg at
    # +-20 deg pitches the vehicle over within 110 s; with Bryson everywhere maneuver_2 at +-10 deg misses 0.37 deg)
    Q_inner = 1e-3 * Qb
    attitude = [model.state_names.index(s) for s in ("Phi", "Theta", "Psi", "p", "q", "r")]
    Q_inner[attitude, attitude] = Qb[attitude, attitude]
    return (model, eq, lin, 1e-3 * Qb, R, S_f, z_f, t_f, ActuatorLimits.symmetric(np.radians([limit_deg] * 3)), x_min,
            (Q_inner, R))


def _closed_loop_metrics(model, eq, traj, Q, R, S_f, z_f) -> tuple[float, float]:
    from tether_ocp.metrics import quadratic_index

    dx = traj.x - eq.x
    miss = max((np.degrees(dx[-1, i] - z_f[i]) for i in (model.state_names.index("theta_1"), model.state_names.index("phi_1"))), key=abs)
    return quadratic_index(traj.t, dx, traj.u_applied - eq.u, Q, R, S_f, z_f), float(miss)


def prestabilised_case(maneuver: str, limit_deg: float, repeats: int) -> dict:
    """One aero case: the pre-stabilised MPC with its accuracy reference, timing repeats, and the saturated LQ law."""
    from tether_ocp import TimeVaryingFeedback, finite_horizon_lq, simulate
    from tether_ocp.prestabilised_mpc import PrestabilisedMPC
    from tether_ocp.weights import target_weighted

    model, eq, lin, Q, R, S_f, z_f, t_f, limits, x_min, inner_weights = _pre_setup(maneuver, limit_deg)
    block = int(round(t_f / PRE_DT / PRE_BLOCKS))
    S_mpc = PRE_TERMINAL_SCALE * target_weighted(S_f, z_f != 0.0, PRE_TARGET_SCALE)
    make = lambda **kw: PrestabilisedMPC(lin, Q, R, S_mpc, z_f, eq, t_f, PRE_DT, limits, x_min, block=block,
                                         inner_weights=inner_weights, **kw)
    mpc, ref, err = make(), make(eps_abs=1e-10, eps_rel=1e-10, polish=True, max_iter=200_000), []
    solve = mpc._solve_block

    def with_reference(j, x):  # the same QP at the same state, solved accurately (its own warm start)
        solve(j, x)
        ref._solve_block(j, x)
        ref._block = j
        err.append(np.max(np.abs(mpc.steps[-1].u - ref.steps[-1].u)) / (2 * np.radians(limit_deg)))

    mpc._solve_block = with_reference
    traj = simulate(model, eq.x, t_f, mpc, dt_output=5.0, limits=limits)
    cpu = [np.array(mpc.cpu_times)]
    for _ in range(repeats - 1):  # identical runs (deterministic): each step's time is the least of them
        again = make()
        rerun = simulate(model, eq.x, t_f, again, dt_output=5.0, limits=limits)
        assert np.array_equal(rerun.x, traj.x), "a rerun differs: the MPC is not deterministic"
        cpu.append(np.array(again.cpu_times))
    cpu = np.min(cpu, axis=0)
    J, miss = _closed_loop_metrics(model, eq, traj, Q, R, S_f, z_f)
    lq = finite_horizon_lq(lin.A, lin.B, Q, R, S_f=S_f, z_f=z_f, t_f=t_f, grid_step=t_f / 400)
    lq_traj = simulate(model, eq.x, t_f, TimeVaryingFeedback.from_lq(lq, eq, limits=limits), dt_output=5.0)
    J_lq, miss_lq = _closed_loop_metrics(model, eq, lq_traj, Q, R, S_f, z_f)
    its = np.array([s.iterations for s in mpc.steps])
    return dict(maneuver=maneuver, limit_deg=limit_deg, block_s=block * PRE_DT, n_blocks=mpc.n_blocks, success=traj.success,
                solved=all(s.success for s in mpc.steps), cpu_median=float(np.median(cpu)), cpu_p95=float(np.percentile(cpu, 95)),
                wall_median=float(np.median([s.solve_time for s in mpc.steps])), its_median=int(np.median(its)), its_max=int(its.max()),
                max_err=float(max(err)), miss=miss, cost=J, max_u_deg=float(np.degrees(np.abs(traj.u_applied).max())),
                lq_miss=miss_lq, lq_cost=J_lq, lq_success=lq_traj.success, setup_s=mpc.setup_time)


def run_prestabilised(cases, repeats: int) -> list[dict]:
    """The table of the pre-stabilised MPC on the aero cases, with PASS/FAIL against the targets."""
    print(f"\n== pre-stabilised MPC (u = u_eq - K dx + c, K the sampled LQR, Bryson on attitude and rates), nonlinear closed loop: dt = {PRE_DT:g} s,"
          f" c held over {PRE_BLOCKS} blocks per maneuver, bounds at block starts, OSQP eps 1e-5 + polish; step = one QP (CPU, least of"
          f" {repeats} identical runs); error = |u - u_accurate|inf / bound range, accurate = eps 1e-10 + polish")
    print("maneuver    limit  block s | CPU med   p95 ms | wall med | its med/max | max err % | miss deg (LQ sat.)"
          "     | cost (LQ sat.)        | max|u| deg | time  err")
    rows = []
    for mv, lim in cases:
        r = prestabilised_case(mv, lim, repeats)
        ok_t, ok_e = r["cpu_median"] <= PRE_TIME_TARGET, r["max_err"] <= ACCURACY_TARGET
        miss_ok = abs(r["miss"]) <= abs(r["lq_miss"])
        print(f"{mv:10s} {lim:5.0f}  {r['block_s']:7.1f} | {1e3 * r['cpu_median']:7.2f} {1e3 * r['cpu_p95']:6.2f} | {1e3 * r['wall_median']:8.2f}"
              f" | {r['its_median']:4d}/{r['its_max']:5d} | {100 * r['max_err']:9.3f} | {r['miss']:+.4f} ({r['lq_miss']:+.4f}{'' if r['lq_success'] else '*'})"
              f" {'<=' if miss_ok else '> '} | {r['cost']:9.4g} ({r['lq_cost']:9.4g}) | {r['max_u_deg']:10.2f} |"
              f" {'PASS' if ok_t else 'FAIL'}  {'PASS' if ok_e else 'FAIL'}{'' if r['success'] and r['solved'] else '  (run or QP failed)'}")
        rows.append(r)
    print("  (* the LQ law's run stopped early; its miss is at the last state reached)")
    med, err = [r["cpu_median"] for r in rows], [r["max_err"] for r in rows]
    print(f"  over the {len(rows)} cases: median step CPU median {1e3 * np.median(med):.2f} ms, worst {1e3 * max(med):.2f} ms;"
          f" p95/median worst {max(r['cpu_p95'] / r['cpu_median'] for r in rows):.2f}; input error median"
          f" {100 * np.median(err):.3f} %, worst {100 * max(err):.3f} %")
    print(f"  {'PASS' if max(med) <= PRE_TIME_TARGET else 'FAIL'}  median step <= {1e3 * PRE_TIME_TARGET:g} ms in every case"
          f" (block {PRE_BLOCKS} per maneuver, dt {PRE_DT:g} s, OSQP eps 1e-5 + polish)")
    print(f"  {'PASS' if max(err) <= ACCURACY_TARGET else 'FAIL'}  applied input within 1 % of the accurate QP's in every case")
    return rows


