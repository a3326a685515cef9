"""The case runner (tether_ocp.sweep): nothing finished is lost, only what is missing or changed is recomputed, a
failing case is a record, and every backend gives the same records."""

import importlib.util
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from tether_ocp import ParameterError
from tether_ocp.studies import SweepOptions
from tether_ocp.sweep import case_key, failed_cases, run_cases

TESTS = Path(__file__).resolve().parent
PROBLEMS = TESTS.parent / "problems"


@dataclass(frozen=True)
class Square:
    """A toy case: i squared, after `sleep` seconds; every call leaves a line in `log` (to count recomputations)."""

    i: int
    log: str
    sleep: float = 0.0
    fail: bool = False
    tags: tuple = ("a", 1)


def square(case: Square) -> dict:
    with open(case.log, "a") as fh:
        fh.write(f"{case.i}\n")
    time.sleep(case.sleep)
    if case.fail:
        raise ZeroDivisionError(f"case {case.i} divides by zero")
    return {"i": case.i, "square": np.float64(case.i) ** 2, "roots": np.sqrt(np.arange(3.0)), "z": 1 + 2j, "tags": case.tags}


def calls(log: Path) -> list[int]:
    return [int(s) for s in log.read_text().split()] if log.exists() else []


@pytest.fixture
def results(tmp_path, monkeypatch):
    monkeypatch.setenv("TETHER_OCP_RESULTS", str(tmp_path / "results"))
    return tmp_path / "results"


def cached(results: Path, name: str = "toy") -> list[Path]:
    return sorted((results / name / "cases").glob("*.json"))


def test_records_are_plain_json_values_in_case_order(results, tmp_path):
    log = tmp_path / "calls.txt"
    out = run_cases("toy", 1, square, [Square(i, str(log)) for i in (3, 1, 2)], SweepOptions(cache="toy"))
    assert [r["i"] for r in out.records] == [3, 1, 2]
    assert out.records[0] == {"i": 3, "square": 9.0, "roots": [0.0, 1.0, np.sqrt(2.0)], "z": {"re": 1.0, "im": 2.0}, "tags": ["a", 1]}
    # what the cache holds is what was returned, exactly (floats round-trip through JSON)
    stored = {json.loads(p.read_text())["record"]["i"]: json.loads(p.read_text())["record"] for p in cached(results)}
    assert [stored[r["i"]] for r in out.records] == out.records
    assert out.info["computed"] == 3 and out.info["from_cache"] == 0 and out.info["failed"] == 0


def test_a_killed_sweep_resumes_and_computes_only_the_missing_cases(results, tmp_path):
    log = tmp_path / "calls.txt"
    n = 8
    script = tmp_path / "sweep_job.py"
    script.write_text(textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(TESTS)!r})
        from test_sweep import Square, square
        from tether_ocp.studies import SweepOptions
        from tether_ocp.sweep import run_cases
        run_cases("toy", 1, square, [Square(i, {str(log)!r}, sleep=0.4) for i in range({n})], SweepOptions(cache="toy"))
    """))
    job = subprocess.Popen([sys.executable, str(script)], env={**os.environ, "TETHER_OCP_RESULTS": str(results)},
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120.0
        while len(cached(results)) < 3 and time.monotonic() < deadline and job.poll() is None:
            time.sleep(0.05)
    finally:
        job.send_signal(signal.SIGKILL)
        job.wait()
    done_before = len(cached(results))
    assert 3 <= done_before < n, "the job finished before it was killed, or never started"
    started_before = calls(log)
    assert started_before[:done_before] == list(range(done_before))  # serial: the first cases finished
    out = run_cases("toy", 1, square, [Square(i, str(log), sleep=0.4) for i in range(n)], SweepOptions(cache="toy"))
    # the resumed run computes exactly the cases without a record: the one the kill interrupted and those never started
    assert calls(log)[len(started_before):] == list(range(done_before, n))
    assert out.info["from_cache"] == done_before and out.info["computed"] == n - done_before
    assert [r["square"] for r in out.records] == [float(i * i) for i in range(n)]
    assert len(cached(results)) == n


def test_a_changed_case_or_version_recomputes_only_what_changed(results, tmp_path):
    log = tmp_path / "calls.txt"
    cases = [Square(i, str(log)) for i in range(4)]
    run_cases("toy", 1, square, cases, SweepOptions(cache="toy"))
    assert calls(log) == [0, 1, 2, 3]
    run_cases("toy", 1, square, cases, SweepOptions(cache="toy"))
    assert calls(log) == [0, 1, 2, 3]  # all from the cache
    changed = cases[:2] + [Square(2, str(log), tags=("b", 2))] + cases[3:]
    out = run_cases("toy", 1, square, changed, SweepOptions(cache="toy"))
    assert calls(log) == [0, 1, 2, 3, 2] and out.records[2]["tags"] == ["b", 2] and out.info["from_cache"] == 3
    run_cases("toy", 2, square, changed, SweepOptions(cache="toy"))  # a new study version: every case again
    assert calls(log)[5:] == [0, 1, 2, 3]
    run_cases("toy", 2, square, changed, SweepOptions(cache="toy", fresh=True))  # --fresh: every case again
    assert calls(log)[9:] == [0, 1, 2, 3]
    # the key depends on the study, the version and the case, and on nothing else
    assert case_key("toy", 1, square, cases[0]) == case_key("toy", 1, square, Square(0, str(log)))
    assert len({case_key("toy", 1, square, cases[0]), case_key("toy", 2, square, cases[0]), case_key("other", 1, square, cases[0]),
                case_key("toy", 1, square, cases[1])}) == 4


def test_a_failing_case_is_a_record_and_the_sweep_goes_on(results, tmp_path, capsys):
    log = tmp_path / "calls.txt"
    cases = [Square(0, str(log)), Square(1, str(log), fail=True), Square(2, str(log))]
    out = run_cases("toy", 1, square, cases, SweepOptions(cache="toy"), label=lambda c: f"i = {c.i}")
    assert out.records[1] == {"completed": False, "error_type": "ZeroDivisionError", "error_message": "case 1 divides by zero",
                              "case": {"i": 1, "log": str(log), "sleep": 0.0, "fail": True, "tags": ["a", 1]}}
    assert [r["square"] for r in out.completed] == [0.0, 4.0] and out.failures == [out.records[1]]
    assert failed_cases(out) == {"failed_cases": [out.records[1]]} and out.info["failed"] == 1
    err = capsys.readouterr().err
    assert "case 2 of 3 FAILED" in err and "failures so far: 1" in err and "ETA" in err and "ZeroDivisionError" in err
    assert "case 3 of 3 done" in err and "i = 2" in err
    assert len(cached(results)) == 2  # the failure is not cached: a fix reruns it
    assert (results / "toy" / "cases" / "sweep.log").read_text().count(" of 3 ") == 3  # the log file: a line per case
    run_cases("toy", 1, square, cases, SweepOptions(cache="toy"))
    assert calls(log) == [0, 1, 2, 1]


def load(name):
    """A study script as a module (cached: the workers of a backend load it once)."""
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, PROBLEMS / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return sys.modules[name]


@dataclass(frozen=True)
class Discretization:
    """A case of the tether-convergence study, plus a seeded eigenproblem large enough that multithreaded BLAS
    changes its last bits with the thread count (a backend that ran with other BLAS settings would show)."""

    n_segments: int
    blas_size: int = 400


def tether_and_eigenvalues(case: Discretization) -> dict:
    import scipy.linalg

    tc = load("tether_convergence")
    rec = tc.converge_case(tc.Case(case.n_segments))
    A = np.random.default_rng(case.n_segments).standard_normal((case.blas_size, case.blas_size))
    return {**rec, "eigenvalue_abs_sum": float(np.sum(np.abs(scipy.linalg.eigvals(A))))}


def test_backends_give_identical_records():
    # real cases (equilibrium by Newton, eigenvalues) of a study script; the workers find them by module or file
    pytest.importorskip("dask.distributed")
    cases = [Discretization(1), Discretization(2)]

    def records(**options):
        out = run_cases("tether_convergence", 1, tether_and_eigenvalues, cases, SweepOptions(**options))
        assert out.info["computed"] == 2 and not out.failures, out.failures
        return json.dumps(out.records)

    serial = records(backend="serial")
    assert json.loads(serial)[1]["equilibrium_success"] and len(json.loads(serial)[1]["shape_km"][0]) == 3
    assert records(backend="processes", workers=2) == serial
    assert records(backend="dask", workers=2) == serial  # a 2-worker LocalCluster


@pytest.mark.parametrize("options, match", [
    (dict(backend="threads"), "`backend` must be one of"),
    (dict(backend="processes", workers=0), "`workers` must be a positive integer"),
    (dict(backend="processes", workers=1.5), "`workers` must be a positive integer"),
    (dict(backend="serial", workers=2), "does not apply to backend 'serial'"),
    (dict(backend="processes", scheduler="tcp://host:8786"), "with backend 'dask'"),
    (dict(fresh="yes"), "`fresh` must be a bool"),
    (dict(cache="../elsewhere"), "`cache` must be a plain file name"),
])
def test_bad_options_are_refused(options, match):
    with pytest.raises(ParameterError, match=match):
        SweepOptions(**options)


@dataclass
class Mutable:
    i: int


@dataclass(frozen=True)
class WithArray:
    a: object


def test_bad_cases_and_functions_are_refused(tmp_path):
    ok = [Square(0, str(tmp_path / "log"))]
    with pytest.raises(ParameterError, match="`cases` must hold frozen dataclass instances"):
        run_cases("toy", 1, square, [Mutable(1)])
    with pytest.raises(ParameterError, match="`cases` must hold frozen dataclass instances"):
        run_cases("toy", 1, square, [{"i": 1}])
    with pytest.raises(ParameterError, match="`cases` must be hashable and JSON-serialisable"):
        run_cases("toy", 1, square, [WithArray(np.zeros(2))])
    with pytest.raises(ParameterError, match="`fn` must be a function or class defined at the top level"):
        run_cases("toy", 1, lambda c: {}, ok)
    with pytest.raises(ParameterError, match="`version` must be an int or a non-empty string"):
        run_cases("toy", True, square, ok)
    with pytest.raises(ParameterError, match="`options` must be a tether_ocp.studies.SweepOptions"):
        run_cases("toy", 1, square, ok, "processes")
    assert not (tmp_path / "log").exists()  # refused before any work


def test_the_cache_survives_result_writes_also_interrupted_ones(results, tmp_path):
    from tether_ocp.studies import write_results

    run_cases("toy", 1, square, [Square(i, str(tmp_path / "log")) for i in range(2)], SweepOptions(cache="toy"))
    write_results("toy", {"a": 1})
    assert len(cached(results)) == 2 and sorted(os.listdir(results / "toy")) == ["cases", "summary.json"]
    # a kill after the new set moved in, before the cache moved over from the old set renamed aside
    os.rename(results / "toy", results / ".toy.old-1")
    (results / "toy").mkdir()
    (results / "toy" / "summary.json").write_text("{}")
    write_results("toy", {"a": 2})
    assert len(cached(results)) == 2 and sorted(os.listdir(results)) == ["toy"]
