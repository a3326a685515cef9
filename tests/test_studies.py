"""A quick run of every study in problems/: ``run(QUICK)`` returns a Summary; its figures and tables are written
into a temporary results folder."""

import json
import re

import numpy as np
import pytest

from tether_ocp.studies import Summary, to_jsonable, write_results

from conftest import PROBLEMS, load_problem



load = load_problem


@pytest.fixture
def results(tmp_path, monkeypatch):
    monkeypatch.setenv("TETHER_OCP_RESULTS", str(tmp_path))
    return tmp_path


def run_quick(name):
    """The study's quick run, its figures and tables written as its ``__main__`` does: (module, record, folder)."""
    mod = load(name)
    summary = mod.run(mod.QUICK)
    assert isinstance(summary, Summary) and summary.study == name
    tables = mod.tables(summary) if hasattr(mod, "tables") else None
    out = write_results(name, summary.with_provenance(), mod.figures(summary), tables)
    s = to_jsonable(summary.record)
    written = json.loads((out / "summary.json").read_text())
    assert list(written)[-1] == "provenance" and {k: v for k, v in written.items() if k != "provenance"} == s
    return mod, s, out


def test_every_problem_has_a_quick_test():
    tested = {n.removeprefix("test_study_") for n in globals() if n.startswith("test_study_")}
    assert {p.stem for p in PROBLEMS.glob("*.py")} <= tested


def test_study_paper_uncontrolled(results):
    mod, s, out = run_quick("paper_uncontrolled")
    assert s["simulation"]["success"] and s["equilibrium_success"]
    for f in ("in_plane.png", "out_of_plane.png", "pitch.png"):
        assert (out / f).stat().st_size > 10_000


def test_study_paper_table2(results):
    mod, s, out = run_quick("paper_table2")
    for key in ("x_km", "y_km", "z_km", "theta1_deg", "stretch_km", "tension_N", "altitude_km", "density_kg_m3",
                "dynamic_pressure_Pa", "pitch_rad"):
        assert key in s["equilibrium"] and key in s["calibration"]["equilibrium"]
    assert len(s["A"]) == 12 and len(s["A"][0]) == 12
    assert all({"mode", "re", "im"} <= set(e) for e in s["eigenvalues"])
    assert {"A", "eigenvalues", "equilibrium"} <= set(s["paper"])
    assert {"rho0_kg_m3", "H_m", "Cm_alpha"} <= set(s["calibration"]["parameters"]) and "residual" in s["calibration"]
    # every entry that differs from Table 2 beyond the printed precision carries an explanation
    for row in s["A_comparison"]:
        if row["faithful_differs"]:
            assert row["explanation_faithful"] and row["explanation_faithful"] != "UNEXPLAINED", row
        if row["calibrated_differs"]:
            assert row["explanation_calibrated"] and row["explanation_calibrated"] != "UNEXPLAINED", row
    md = (out / "table2.md").read_text()
    assert "-24.55" in md and "-98.73" in md and "## Calibration" in md
    # Table 2 is the massless, drag-free tether; the alternatives show the toolbox's default one (issue 16)
    alt = s["alternatives"]
    paper, default, no_drag = alt[mod.FAITHFUL], alt[mod.TETHER_DEFAULT], alt[mod.TETHER_NO_DRAG]
    assert [(a["tether_mass"], a["tether_drag"]) for a in (paper, default, no_drag)] == [("none", False), ("lumped", True), ("lumped", False)]
    assert paper["theta1_deg"] == pytest.approx(s["equilibrium"]["theta1_deg"], rel=1e-12)
    assert default["theta1_deg"] > paper["theta1_deg"] + 10.0 > no_drag["theta1_deg"] + 10.0  # the drag trails the vehicle, the mass alone barely
    assert "## The tether's mass and drag (n = 1)" in md
    for f in ("eigenvalues.png", "uncontrolled_faithful.png", "uncontrolled_calibrated.png"):
        assert (out / f).stat().st_size > 10_000


def test_study_tether_convergence(results):
    mod, s, out = run_quick("tether_convergence")
    assert [c["n_segments"] for c in s["cases"]] == list(mod.QUICK.n_values)
    assert all(c["equilibrium_success"] for c in s["cases"])
    # one physics at every n: the tether's 100 kg less P's half segment on the nodes
    assert [c["tether_mass_kg"] for c in s["cases"]] == pytest.approx([100.0 * (1 - 0.5 / n) for n in mod.QUICK.n_values], rel=1e-12)
    assert (out / "table.md").exists() and (out / "convergence.png").stat().st_size > 10_000


def test_study_station_keeping(results):
    mod, s, out = run_quick("station_keeping")
    runs = s["runs"]
    assert {(r["preset"], r["control"]) for r in runs} >= {("faithful", "aero"), ("faithful", "thrust"), ("faithful", "none")}
    for r in runs:
        if r["control"] != "none":
            assert r["simulation_success"] and "Q_diag" in r["weights"] and "R_diag" in r["weights"]
            assert all(e["re"] < 0 for e in r["closed_loop_eigenvalues"])
            assert "damped_within_two_orbits" in r["verdict"] and "worst_ratio_last_quarter_to_first_orbit" in r["verdict"]
            assert {"peak_deviation", "peak_control", "control_effort", "libration_decay", "settling_time_s"} <= set(r["metrics"])
    sat = [r for r in runs if r.get("variant")]
    assert sat and all(abs(v) <= np.radians(20.0) + 1e-9 for v in sat[0]["metrics"]["peak_control"].values())  # JSON keeps 10 digits
    assert s["weight_sweep"] and s["finding"]
    for f in ("in_plane.png", "out_of_plane.png", "pitch.png", "yaw.png", "tether_longitudinal.png", "control_activity.png", "weight_tradeoff.png"):
        assert (out / f).stat().st_size > 10_000


def test_study_maneuvers(results):
    mod, s, out = run_quick("maneuvers")
    assert s["runs"] and s["terminal_vs_tracking"]
    for r in s["runs"]:
        assert {"S_f_diag", "Q_diag", "R_diag", "how"} <= set(r["weights"])
        assert "u" in r["trim"] and "within_default_limits" in r["trim"]
        if r["simulation_success"]:
            assert {"theta_1", "phi_1"} <= set(r["miss_at_t_f_deg"]) and "reproduced" in r["forward_then_rearward"]
            assert r["peak_control"] and r["peak_attitude_deg"] and np.isfinite(r["cost_nonlinear"])
    assert (out / "table.md").exists() and (out / "maneuver_1.png").stat().st_size > 10_000


def test_study_constraint_ablation(results):
    # the quick configuration: the radial reel-in by thrust (the slack case), the unconstrained law against the
    # OCP and the MPC with both constraints
    mod, s, out = run_quick("constraint_ablation")
    cases = {c["controller"]: c for c in s["cases"]}
    assert set(cases) == set(mod.QUICK.controllers)
    for c in s["cases"]:
        assert {"controller", "maneuver", "control", "control_kind", "limits", "active_constraints", "solver", "success"} <= set(c)
        assert {"success", "status", "message", "solve_time_s"} <= set(c["solver"])
    # the linear law flies the reel-in with a slack tether; the constrained OCP keeps it taut on the nonlinear model
    lq, ocp = cases["LQ ideal"], cases["OCP limits+slack"]
    assert lq["metrics"]["min_eps_m"] < 0 and lq["metrics"]["slack_violation_m_s"] > 0
    assert ocp["success"], ocp["solver"]["message"]
    assert ocp["metrics"]["min_eps_m"] > -1.0 and ocp["metrics"]["slack_violation_m_s"] < 0.05 * lq["metrics"]["slack_violation_m_s"]
    assert "slack" in " ".join(ocp["active_constraints"])
    assert max(ocp["metrics"]["max_abs_u"].values()) <= 200.0 * (1 + 1e-6)
    assert (out / "table.md").exists() and (out / "cost_and_miss.png").stat().st_size > 10_000


def test_main_keeps_the_case_cache_beside_the_quick_results_and_reuses_it(results):
    # the command line of a study on the case runner: a quick run caches its cases in results/<name>-quick/cases/,
    # a rerun takes all of them from there and writes the same summary
    from tether_ocp.studies import main

    mod = load("tether_convergence")
    quick = mod.Config(n_values=(1, 2))

    def cli(*argv):
        main(mod.NAME, mod.run, mod.Config(), quick, tables=mod.tables, argv=["--quick", *argv])
        return json.loads((results / "tether_convergence-quick" / "summary.json").read_text())

    first = cli()
    cases = sorted((results / "tether_convergence-quick" / "cases").glob("*.json"))
    assert len(cases) == len(quick.n_values) and not (results / "tether_convergence").exists()
    assert first["provenance"]["sweep"]["computed"] == len(cases) and "shape_km" not in first["cases"][0]
    stamps = [p.stat().st_mtime_ns for p in cases]
    again = cli()  # the result set is replaced whole, the cache survives and is used
    assert again["provenance"]["sweep"]["from_cache"] == len(cases) and again["provenance"]["sweep"]["computed"] == 0
    assert [p.stat().st_mtime_ns for p in cases] == stamps
    assert {k: v for k, v in again.items() if k != "provenance"} == {k: v for k, v in first.items() if k != "provenance"}
    fresh = cli("--fresh")
    assert fresh["provenance"]["sweep"]["computed"] == len(cases)
    assert {k: v for k, v in fresh.items() if k != "provenance"} == {k: v for k, v in first.items() if k != "provenance"}


def test_main_passes_the_options_only_to_studies_on_the_case_runner(results):
    from tether_ocp.studies import SweepOptions, main

    seen = []

    def plain(cfg):
        return Summary("plain", {"config": cfg})

    def on_runner(cfg, options=SweepOptions()):
        seen.append(options)
        return Summary("runner", {"config": cfg})

    main("plain", plain, 1, 2, argv=["--backend", "processes", "--workers", "3"])  # ignored, with a note
    assert json.loads((results / "plain" / "summary.json").read_text())["config"] == 1
    main("runner", on_runner, 1, 2, argv=["--quick", "--backend", "dask", "--scheduler", "tcp://h:8786", "--fresh"])
    assert seen == [SweepOptions("dask", None, "tcp://h:8786", True, cache="runner-quick")]
    with pytest.raises(SystemExit):
        main("runner", on_runner, 1, 2, argv=["--workers", "2"])  # a pool size for the serial backend


def test_study_robustness():
    # the quick run end to end is tests/test_robustness.py::test_quick_config_end_to_end (about 35 s); here its size
    assert load("robustness").QUICK.n_samples == 10


def test_the_ablations_tvlqr_reference_leaves_a_replay_that_drifts_off_the_plan():
    # the TVLQR's reference is the plan replayed from x0 under its own law, unless that replay leaves the plan's nodes by
    # more than REPLAY_DRIFT of a state's excursion (maneuver 2 at +-10 deg with the alpha-beta bound: 10.9 x, |alpha| 109
    # deg); then it is integrated from each node. A plan whose nodes after the first are moved by 10 % of the excursion
    # must switch; the plan itself must not (its tether states replay to ~1e-5 of their excursion)
    from dataclasses import replace

    from tether_ocp.ocp import solve_ocp

    mod = load("constraint_ablation")
    s = mod.setup("radial_reel_in", "thrust_200N")
    knobs = mod.Case("radial_reel_in", "thrust_200N", "OCP limits+slack", 1.0, 20, "radau", 3, 2, 300, mpc_dt=2.0, mpc_blocks=30,
                     dt_output=0.25, mpc_terminal_scale=2.0, mpc_target_scale=5.0)
    res = solve_ocp(s.model, mod.ocp_spec(s, knobs, mod.ocp_constraints(s, True, True, False), warm=mod.warm_start(s, knobs, True)))
    assert res.success, res.message
    law, note = mod.tracking_law(s, res, s.limits)
    assert law is not None and note == ""
    x = res.x.copy()
    x[1:] += 0.1 * np.ptp(res.x, axis=0)
    law, note = mod.tracking_law(s, replace(res, x=x), s.limits)
    assert law is not None and re.search(r"reference from the OCP's nodes \(the replay from x0: 0\.[01]\d* x an excursion", note), note


def test_the_ablations_mpc_misses_no_more_than_the_saturated_lq_law_beyond_reach():
    # issue 12 item 4 on its hardest case: the fast maneuver at +-10 deg, beyond reach (0.28 of its 2 deg is reachable within
    # the alpha-beta bound). With the index's S_f (x2) on every state the MPC missed 1.457 deg against the saturated LQ
    # law's 1.451 (S_f's end attitude and rates hold it back); with the target states weighted 5 x more it misses less.
    # Both flown on the nonlinear model (~2 s)
    from dataclasses import replace

    mod = load("constraint_ablation")
    cfg = mod.Config()
    knobs = {k: getattr(cfg, k) for k in ("N", "ocp_integrator", "ocp_degree", "ocp_substeps", "ocp_max_iter", "mpc_dt", "mpc_blocks",
                                          "dt_output", "mpc_terminal_scale", "mpc_target_scale")}
    case = mod.Case("fast_2deg", "aero_10deg", "MPC limits+slack", 1.0, **knobs)
    mpc, lq = mod.case_record(case), mod.case_record(replace(case, controller="LQ saturated"))
    assert mpc["completed"] and lq["completed"] and not mpc["success"] and "missed theta_1" in mpc["message"]
    assert mpc["metrics"]["max_limit_share"] <= 1 + 1e-9 and mpc["metrics"]["min_eps_m"] > 0
    assert 1.40 < mod.case_miss(mpc) < mod.case_miss(lq) < 1.46, (mod.case_miss(mpc), mod.case_miss(lq))
    unweighted = mod.case_record(replace(case, mpc_target_scale=1.0))  # the former weight: worse than the LQ law here
    assert mod.case_miss(unweighted) > mod.case_miss(lq)


def test_the_ablations_mpc_comparison_counts_a_tumbled_lq_run_as_no_final_miss():
    # issue 12 item 4: the MPC misses by no more than the saturated LQ law; a law whose run did not finish (tumbled) has
    # no final miss to compare with, so a finished MPC is not worse than it; a finished LQ run with a smaller miss is
    mod = load("constraint_ablation")

    def rec(controller, miss_deg, completed, scale=1.0):
        return {"maneuver": "fast_2deg", "scale": scale, "control": "aero_20deg", "controller": controller, "control_kind": "aero",
                "completed": completed, "cost": 1.0, "metrics": {"final_miss": {"theta_1": np.radians(miss_deg), "phi_1": 0.0}}}

    rows = mod.mpc_vs_lq([rec("LQ saturated", 0.936, False), rec("MPC limits+slack", 0.948, True)], {("fast_2deg", "aero_20deg")})
    assert rows[0]["mpc_not_worse"] and rows[0]["beyond_reach"] and not rows[0]["lq_saturated_completed"]
    rows = mod.mpc_vs_lq([rec("LQ saturated", 0.936, True, 0.5), rec("MPC limits+slack", 0.948, True, 0.5)], {("fast_2deg", "aero_20deg")})
    assert not rows[0]["mpc_not_worse"] and not rows[0]["beyond_reach"] and abs(rows[0]["mpc_miss"] - 0.948) < 1e-12
