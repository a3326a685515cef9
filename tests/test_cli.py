"""The command line (issue 16): ``tether-ocp list`` (the console script), ``python -m tether_ocp run paper_table2
--quick`` writing into a temporary results folder, ``info``, argument pass-through and the errors."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tether_ocp import cli

ROOT = Path(__file__).resolve().parents[1]
STUDIES = sorted(p.stem for p in (ROOT / "problems").glob("*.py"))


def test_console_script_lists_every_study_with_what_it_reproduces():
    script = Path(sys.executable).parent / "tether-ocp"  # the [project.scripts] entry, installed by pip install -e .
    assert script.is_file(), "reinstall the package (pip install -e '.[test]') to get the tether-ocp script"
    out = subprocess.run([str(script), "list"], capture_output=True, text=True, check=True).stdout
    for name in STUDIES:
        title = ast.get_docstring(ast.parse((ROOT / "problems" / f"{name}.py").read_text())).splitlines()[0]
        assert f"{name}  " in out and title in out, name
    assert "reproduces: Table 2 (A entry by entry" in out and "reproduces: Figs. 6-11" in out


def test_run_quick_study_in_a_temporary_results_folder(tmp_path):
    env = {**os.environ, "TETHER_OCP_RESULTS": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-m", "tether_ocp", "run", "paper_table2", "--quick"], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "paper_table2-quick" / "summary.json").read_text())
    assert "provenance" in summary and summary["equilibrium"]["success"] is True
    assert [row["paper_index"] for row in summary["eigenvalue_comparison"]] == [1, 2, 3, 4, 5, 6]  # every printed root matched
    assert "wrote" in proc.stdout + proc.stderr and str(tmp_path) in proc.stdout + proc.stderr


def test_info_prints_versions_and_presets(capsys):
    assert cli.main(["info"]) == 0
    out = capsys.readouterr().out
    import casadi
    import numpy
    for name, version in (("tether_ocp", cli.__version__), ("casadi", casadi.__version__), ("numpy", numpy.__version__)):
        assert any(line.split()[:2] == [name, version] for line in out.splitlines()), name
    for name in ("scipy", "osqp", "matplotlib", "python"):
        assert any(line.startswith(name) for line in out.splitlines()), name
    assert "paper_1994()" in out and "paper_1994_calibrated()" in out and "paper_1994 (Table 1)" in out


def test_run_passes_arguments_through(monkeypatch):
    calls = []
    monkeypatch.setattr(cli.subprocess, "call", lambda cmd: calls.append(cmd) or 7)
    assert cli.main(["run", "maneuvers", "--quick", "--extra", "1"]) == 7  # the study's exit code
    assert calls == [[sys.executable, str(ROOT / "problems" / "maneuvers.py"), "--quick", "--extra", "1"]]


def test_unknown_study_and_missing_problems_folder(monkeypatch, capsys, tmp_path):
    assert cli.main(["run", "table3"]) == 2
    assert "`STUDY` must be one of constraint_ablation, maneuvers" in capsys.readouterr().err
    monkeypatch.setenv("TETHER_OCP_PROBLEMS", str(tmp_path / "nowhere"))  # as in a wheel install: no problems/
    for argv in (["list"], ["run", "paper_table2"]):
        assert cli.main(argv) == 2
        assert "the studies are the scripts in problems/ of the tether_ocp source checkout" in capsys.readouterr().err
    assert cli.main(["info"]) == 0 and "studies: none" in capsys.readouterr().out


def test_no_command_is_a_usage_error():
    with pytest.raises(SystemExit) as exc:
        cli.main([])
    assert exc.value.code == 2
