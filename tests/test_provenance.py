"""Provenance in every summary.json (issue 16): the code (git commit, dirty tree), the versions, when, how (command
line, quick or full configuration) and the wall time, all under the one ``provenance`` key; and the units maps."""

import json
import re
import shutil
import subprocess
from datetime import datetime, timezone
from pathlib import Path

import pytest

from tether_ocp.studies import Summary, main, provenance

from conftest import load_problem

ROOT = Path(__file__).resolve().parents[1]
KEYS = {"tether_ocp", "git_commit", "git_dirty", "casadi", "numpy", "scipy", "osqp", "matplotlib", "python", "machine", "utc_time",
        "command", "config_name", "wall_time_s"}


@pytest.fixture
def results(tmp_path, monkeypatch):
    monkeypatch.setenv("TETHER_OCP_RESULTS", str(tmp_path))
    return tmp_path


def plain(cfg):
    return Summary("plain", {"config": {"orbits": cfg}})


def test_a_study_run_records_commit_versions_time_command_and_configuration(results):
    before = datetime.now(timezone.utc).replace(microsecond=0)
    main("plain", plain, 2.0, 0.1, argv=["--quick"])
    written = json.loads((results / "plain-quick" / "summary.json").read_text())
    prov = written["provenance"]
    assert set(prov) >= KEYS and list(written) == ["config", "provenance"]  # the study's record untouched, provenance last
    assert prov["config_name"] == "quick" and written["config"] == {"orbits": 0.1}
    assert prov["command"] == "problems/plain.py --quick"
    assert before <= datetime.fromisoformat(prov["utc_time"]) <= datetime.now(timezone.utc) and prov["utc_time"].endswith("+00:00")
    assert 0.0 <= prov["wall_time_s"] < 60.0
    assert all(re.fullmatch(r"\d+(\.\w+)+", prov[k]) for k in ("casadi", "numpy", "scipy", "osqp", "matplotlib", "python"))
    if shutil.which("git") and (ROOT / ".git").exists():  # this checkout: the commit git names, and a bool for the tree
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        assert prov["git_commit"] == head and isinstance(prov["git_dirty"], bool)
    main("plain", plain, 2.0, 0.1, argv=[])
    full = json.loads((results / "plain" / "summary.json").read_text())
    assert full["provenance"]["config_name"] == "full" and full["config"] == {"orbits": 2.0}


def test_without_git_the_commit_is_unknown_not_an_error(monkeypatch):
    monkeypatch.setenv("PATH", "")  # no git executable to be found
    prov = provenance(0.0, "full", ["x"])
    assert prov["git_commit"] == "unknown" and prov["git_dirty"] == "unknown" and prov["command"] == "x"


def test_the_units_maps_name_the_models_units():
    from tether_ocp import build_model, paper_1994

    mod = load_problem("station_keeping")
    aero, thrust = build_model(paper_1994(), 1, "aero"), build_model(paper_1994(), 1, "thrust")
    assert mod.UNITS["state_units"] == dict(zip(aero.state_names, aero.state_units))
    assert mod.UNITS["input_units"] == {**dict(zip(aero.input_names, aero.input_units)), **dict(zip(thrust.input_names, thrust.input_units))}
