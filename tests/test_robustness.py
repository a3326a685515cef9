"""The Monte Carlo robustness study (problems/robustness.py): deterministic sampling, perturbed truth models, quick run end to end."""

import json
from dataclasses import replace

import numpy as np
import pytest

from tether_ocp import build_model, find_equilibrium, paper_1994
from tether_ocp.params import paper_equilibrium_altitude_m
from tether_ocp.studies import write_results

from conftest import load_problem



def load():
    return load_problem("robustness")


R = load()
NOMINAL = {"density_factor": 1.0, "scale_height_factor": 1.0, "Cm_alpha": -0.5, "lift_slope_factor": 1.0, "drag_factor": 1.0,
           "EA_factor": 1.0, "mass_factor": 1.0, "inertia_factor": 1.0, "impulse_size": 1.0,
           "impulse_tether_dir": np.pi / 4, "impulse_body_dir": np.pi / 4}


def test_sampling_is_deterministic_for_a_seed_and_follows_the_distributions():
    cfg = R.Config(n_samples=400)
    a, b = R.draw_samples(cfg), R.draw_samples(cfg)
    assert a == b
    assert R.draw_samples(replace(cfg, seed=cfg.seed + 1)) != a
    assert R.draw_samples(replace(cfg, n_samples=5)) == a[:5]  # the list grows sample by sample
    log_rho = np.log([s["density_factor"] for s in a])
    assert abs(np.std(log_rho) - np.log(1.3)) < 0.15 * np.log(1.3) and abs(np.mean(log_rho)) < 0.05
    cm = np.array([s["Cm_alpha"] for s in a])
    assert cm.min() >= -0.5 and cm.max() <= -0.04 and cm.max() - cm.min() > 0.4
    # every case carries its own draw
    cases = R.study_cases(replace(cfg, n_samples=3))
    assert len(cases) == 3 * len(cfg.controllers) and dict(cases[0].values) == a[0]


def test_truth_model_differs_from_nominal_by_the_drawn_factors():
    base = paper_1994()
    h0 = paper_equilibrium_altitude_m(base.orbit)
    same = R.truth_params(base, NOMINAL)
    for h in (h0 - 30e3, h0, h0 + 50e3):
        assert same.atmosphere.density(h) == pytest.approx(base.atmosphere.density(h), rel=1e-12)
    v = dict(NOMINAL, density_factor=1.3, scale_height_factor=1.1, Cm_alpha=-0.1, EA_factor=0.9, mass_factor=1.05, drag_factor=0.8)
    t = R.truth_params(base, v)
    assert t.atmosphere.density(h0) == pytest.approx(1.3 * base.atmosphere.density(h0), rel=1e-12)
    # the local scale height -1 / (d ln rho / dh) grows by the factor
    H = lambda atm: 2e3 / np.log(atm.density(h0 - 1e3) / atm.density(h0 + 1e3))
    assert H(t.atmosphere) == pytest.approx(1.1 * H(base.atmosphere), rel=1e-6)
    assert (t.aero.Cm_alpha, t.tether.EA, t.vehicle.mass, t.aero.CD) == pytest.approx((-0.1, 0.9e4, 420.0, 1.76))
    # the truth's equilibrium moves: more density, more drag, the tether trails further back
    eq_n = find_equilibrium(build_model(base, 1, "aero", tether_mass="none"))
    eq_t = find_equilibrium(build_model(t, 1, "aero", tether_mass="none"))
    assert eq_n.success and eq_t.success
    assert abs(eq_t.x[0] - eq_n.x[0]) > 1e-4 or abs(eq_t.x[1] - eq_n.x[1]) > 1e-4


def test_initial_state_is_the_papers_impulse_at_the_nominal_draw():
    from tether_ocp.paper_data import paper_perturbed_state
    m = build_model(paper_1994(), 1, "aero", tether_mass="none")
    eq = find_equilibrium(m)
    np.testing.assert_allclose(R.initial_state(m, eq.x, NOMINAL), paper_perturbed_state(m, eq.x), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(R.initial_state(m, eq.x, NOMINAL, 0.5) - eq.x, 0.5 * (paper_perturbed_state(m, eq.x) - eq.x), rtol=1e-9, atol=1e-15)


def nominal_record(controller: str) -> dict:
    """The record of the study's first case flown by `controller` on the nominal truth (a 1 % impulse)."""
    case = R.study_cases(R.Config(n_samples=1))[0]
    return R.case_record(replace(case, controller=controller, values=tuple(NOMINAL.items())))


def test_maneuver_case_nominal_truth_meets_the_target():
    # the saturated terminal LQ law on the nominal truth (a 1 % impulse) meets maneuver 1 (the ablation's case, ~0.04 deg miss)
    rec = nominal_record("M1 LQ saturated")
    assert rec["completed"] and rec["success"], rec["message"]
    assert rec["miss"] < 0.1 and rec["peak_u"] == pytest.approx(10.0)


def test_mpc_case_nominal_truth_meets_the_target():
    # the ablation's pre-stabilised MPC (its terminal weight with the target states 5 x more) on the nominal truth (a 1 %
    # impulse) meets maneuver 1 within the limits and eps >= 0 (the ablation flies it from the equilibrium with a 0.005 deg miss)
    rec = nominal_record("M1 MPC")
    assert rec["completed"] and rec["success"], rec["message"]
    assert rec["miss"] < 0.1 and rec["peak_u"] <= 10.0 + 1e-9 and rec["min_eps_m"] > 0.0


def test_ocp_law_builds_the_ablations_case():
    # the robustness OCP law reuses the ablation's Case and spec: a field added there must be given here (a missing one
    # failed all 200 OCP samples of a full run with a TypeError). A coarse, short solve is enough to reach the spec
    law, info = R.ocp_law(4, "radau", 3, 1, 3)
    assert set(info) >= {"success", "status", "message", "iterations"} and info["iterations"] <= 3


@pytest.mark.slow
def test_ocp_tvlqr_case_nominal_truth_meets_the_target():
    # the ablation's "OCP limits+slack" plan of maneuver 1 at +-10 deg, flown by its TVLQR on the nominal truth (a 1 %
    # impulse): on target (the ablation flies it from the equilibrium with a 0.029 deg miss) and within its limits
    rec = nominal_record("M1 OCP + TVLQR")
    assert rec["completed"] and rec["success"], rec["message"]
    assert rec["miss"] < 0.1 and rec["peak_u"] <= 10.0 + 1e-9 and rec["min_eps_m"] > 0.0


def test_quick_config_end_to_end(tmp_path, monkeypatch):
    monkeypatch.setenv("TETHER_OCP_RESULTS", str(tmp_path))
    summary = R.run(R.QUICK, R.SweepOptions(cache="robustness-quick"))
    s = summary.record
    assert s["n_samples"] == R.QUICK.n_samples == 10
    assert len(s["cases"]) == 10 * len(R.QUICK.controllers)
    for c in R.QUICK.controllers:
        st = s["controllers"][c]
        assert st["n"] == 10 and 0.0 <= st["p_success"] <= 1.0
        assert st["p_success"] == pytest.approx(np.mean([r["success"] for r in s["cases"] if r["controller"] == c]))
        assert set(st["rank_correlation_with_miss"]) == {u.name for u in R.UNCERTAINTIES}
    # reaction LQR damps the short quarter orbit better than the aero LQR on every drawn truth (its ratio is far smaller)
    by = {c: {r["sample"]: r for r in s["cases"] if r["controller"] == c} for c in R.QUICK.controllers}
    assert all(r["completed"] for r in by["SK reaction LQR"].values())
    both = [k for k, r in by["SK aero LQR"].items() if r["completed"]]
    assert all(by["SK reaction LQR"][k]["miss"] < by["SK aero LQR"][k]["miss"] for k in both)
    out = write_results("robustness-quick", summary.with_provenance(), R.figures(summary), R.tables(summary))
    assert json.loads((out / "summary.json").read_text())["n_samples"] == 10
    assert (out / "miss_cdf.png").stat().st_size > 10_000 and (out / "success_vs_parameter.png").stat().st_size > 10_000
    assert "| SK aero LQR | 10 |" in (out / "table.md").read_text()
