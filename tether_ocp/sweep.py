"""The case runner: a study's cases on this process, a process pool or a Dask cluster, each record cached on disk.

In: a study's name and case version, a pure top-level function ``case -> record``, the list of cases
(frozen, hashable, JSON-serialisable dataclass instances) and :class:`~tether_ocp.studies.SweepOptions`.
Out: a :class:`SweepResult` with the records in case order (plain dicts of numbers, strings, bools,
None, lists and dicts, exactly as the JSON cache holds them, whichever backend made them) and what
the run did (for the summary's ``provenance``).

Nothing finished is lost: each record is written, as it arrives, to
``results/<cache>/cases/<key>.json`` (atomically), where the key hashes the study's name, its
``version``, the case's type and function names and the case's fields. A rerun takes what is there
and computes only the missing cases; a changed case or a new ``version`` recomputes just those
(bump the version when the case function, or anything it calls, changes its records). A case that
raises becomes ``{"completed": False, "error_type": ..., "error_message": ..., "case": {...}}``
(printed with its traceback, not cached, so a fix reruns it) and the sweep goes on; a completed
record gets no extra key. Progress: one line per case on stderr and in ``cases/sweep.log`` (case
k of N, its time, elapsed, ETA, the cases running, failures so far), and a bar when stderr is a
terminal (hand-written: the default path needs no new package).

Backends: ``"serial"``; ``"processes"`` (``concurrent.futures`` with spawned workers, default size
the machine's cores); ``"dask"`` (``pip install tether_ocp[dask]``): a ``LocalCluster`` of
single-threaded worker processes, or the running scheduler at ``--scheduler`` /
``$TETHER_OCP_SCHEDULER``. Every backend runs the same worker function on the case rebuilt from its
JSON, and returns the record as JSON text, so the records are identical (bit for bit: the
``LocalCluster``'s workers keep this process's BLAS thread settings, which Dask would pin to one
thread, since the thread count changes the last bits of large eigenproblems; on an existing cluster
records match when its workers' BLAS settings and machine match). Workers find the case
function by module name, else by the file it was defined in (a ``problems/`` script); on a remote
cluster the script is uploaded to the workers, which need ``tether_ocp`` installed. At most one
case per worker is in flight, so a kill loses only the running cases.

Example (a study, ``problems/<name>.py``)::

    from dataclasses import dataclass
    from tether_ocp.studies import Summary, SweepOptions, main
    from tether_ocp.sweep import run_cases

    NAME, VERSION = "my_study", 1          # bump VERSION when case_record's results change

    @dataclass(frozen=True)
    class Case:                             # everything the record depends on
        preset: str
        weight: float

    def case_record(case: Case) -> dict:    # top-level and pure: config in, record out
        return {"preset": case.preset, "weight": case.weight, "cost": ...}

    def run(cfg=Config(), options=SweepOptions()) -> Summary:
        started = time.perf_counter()
        cases = [Case(p, w) for p in cfg.presets for w in cfg.weights]
        sweep = run_cases(NAME, VERSION, case_record, cases, options, label=lambda c: f"{c.preset}, w = {c.weight:g}")
        record = {"config": asdict(cfg), "cases": sweep.completed, **failed_cases(sweep)}
        return Summary(NAME, record, started=started, sweep=sweep.info)

    if __name__ == "__main__":
        main(NAME, run, Config(), QUICK)   # --backend/--workers/--scheduler/--fresh reach run as `options`

Figures need trajectories that the summary should not hold: a case function returns the few
arrays a figure plots inside its record (under a key the study pops before the summary, e.g.
``"figure"``); they live in the cache, never in ``summary.json``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
import json
import multiprocessing
import os
import shutil
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ParameterError
from .studies import CASES_DIR, SCHEDULER_ENV, SweepOptions, append_text, results_dir, write_text

__all__ = ["run_cases", "SweepResult", "SweepOptions", "failed_cases", "case_key"]


@dataclass(frozen=True)
class SweepResult:
    """What :func:`run_cases` returns.

    Attributes
    ----------
    records : list of dict
        One record per case, in case order; a case that raised has ``completed = False`` and ``error_type`` (a
        study's own record may carry ``completed = False`` too, for a case that ran but did not finish its goal:
        the runner tells them apart by ``error_type``).
    info : dict
        Backend, workers, numbers of cases computed, cached and failed, and compute times (s), for
        ``Summary(..., sweep=info)``.
    """

    records: list
    info: dict

    @property
    def completed(self) -> list[dict]:
        """The records of the cases that finished."""
        return [r for r in self.records if "error_type" not in r]

    @property
    def failures(self) -> list[dict]:
        """The records of the cases that raised (``completed = False``, ``error_type``, ``error_message``, ``case``)."""
        return [r for r in self.records if "error_type" in r]


def failed_cases(result: SweepResult) -> dict:
    """``{"failed_cases": [...]}`` if any case failed, else ``{}``: to splice into a summary record.

    Parameters
    ----------
    result : SweepResult
    """
    return {"failed_cases": result.failures} if result.failures else {}


# --- cases: JSON in, dataclass back, a key from both -----------------------------------------------------------------


def _plain(obj: Any) -> Any:
    """numpy and tuples to plain JSON types, floats exact (NaN and inf kept as floats)."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj)
    if isinstance(obj, (complex, np.complexfloating)):
        return {"re": float(obj.real), "im": float(obj.imag)}
    if obj is None or isinstance(obj, str):
        return obj
    raise TypeError(f"a record holds numbers, strings, bools, None, lists and dicts; got {type(obj).__name__}: {obj!r:.80}")


def _tuples(obj: Any) -> Any:
    """JSON lists back to the tuples a frozen config holds."""
    if isinstance(obj, list):
        return tuple(_tuples(v) for v in obj)
    if isinstance(obj, dict):
        return {k: _tuples(v) for k, v in obj.items()}
    return obj


def _ref(obj: Any, what: str) -> tuple[str, str, str]:
    """(module, file, qualified name) by which a worker finds a top-level function or class."""
    module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", "")
    file = getattr(sys.modules.get(module), "__file__", None)
    if not module or not qualname or "<" in qualname or file is None:
        raise ParameterError(f"`{what}` must be a function or class defined at the top level of a module or script; got {obj!r}.")
    return module, os.path.realpath(file), qualname


def _fields(case: Any) -> dict:
    """The case's fields as JSON values, checked to come back as the same case."""
    if not (dataclasses.is_dataclass(case) and not isinstance(case, type) and type(case).__dataclass_params__.frozen):
        raise ParameterError(f"`cases` must hold frozen dataclass instances; got {case!r:.120}.")
    try:
        hash(case)
        fields = json.loads(json.dumps(_plain(dataclasses.asdict(case)), allow_nan=False))
    except (TypeError, ValueError) as err:
        raise ParameterError(f"`cases` must be hashable and JSON-serialisable (numbers, strings, bools, None, tuples); "
                             f"got {case!r:.120}: {err}") from None
    if type(case)(**_tuples(fields)) != case:
        raise ParameterError(f"`cases` must come back equal from JSON (fields of numbers, strings, tuples; no nested dataclasses); "
                             f"got {case!r:.120}.")
    return fields


def case_key(study: str, version: int | str, fn: Callable, case: Any) -> str:
    """The cache key of one case: a SHA-256 of the study, its version, the names of the case's type and function, its fields.

    Parameters
    ----------
    study : str
        The study's name.
    version : int or str
        The study's case version (dimensionless).
    fn : callable
        The case function.
    case : frozen dataclass
        The case.

    Returns
    -------
    str
        32 hexadecimal digits.
    """
    material = {"study": study, "version": version, "function": fn.__qualname__, "case_type": type(case).__qualname__,
                "case": _fields(case)}
    return hashlib.sha256(json.dumps(material, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:32]


# --- the worker: the same on every backend --------------------------------------------------------------------------


def _module(module: str, file: str):
    """The module a case function lives in: already loaded, importable by name, or loaded from its file."""
    mod = sys.modules.get(module)
    if mod is not None and os.path.realpath(getattr(mod, "__file__", "") or "") == file:
        return mod
    if module != "__main__":
        try:
            mod = importlib.import_module(module)
            if os.path.realpath(getattr(mod, "__file__", "") or "") == file or not os.path.exists(file):
                return mod
        except ImportError:
            pass
    if not os.path.exists(file):  # a remote worker: the script was uploaded and is importable by its stem
        return importlib.import_module(Path(file).stem)
    alias = f"_sweep_{Path(file).stem}_{hashlib.sha256(file.encode()).hexdigest()[:8]}"
    if alias not in sys.modules:
        spec = importlib.util.spec_from_file_location(alias, file)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[alias] = mod  # dataclasses look their module up there
        spec.loader.exec_module(mod)
    return sys.modules[alias]


def _resolve(ref: tuple[str, str, str]) -> Any:
    obj = _module(ref[0], ref[1])
    for part in ref[2].split("."):
        obj = getattr(obj, part)
    return obj


def _execute(task: dict) -> tuple[bool, str, float]:
    """Run one case: (completed, the record as JSON text or the error as JSON text, seconds)."""
    t0 = time.perf_counter()
    try:
        fn, cls = _resolve(task["fn"]), _resolve(task["cls"])
        record = fn(cls(**_tuples(task["fields"])))
        if not isinstance(record, dict):
            raise TypeError(f"a case function returns a dict (the record); got {type(record).__name__}")
        return True, json.dumps(_plain(record)), time.perf_counter() - t0
    except Exception as err:  # noqa: BLE001 -- the sweep goes on; the failure is the record
        error = {"error_type": type(err).__name__, "error_message": str(err), "traceback": traceback.format_exc()}
        return False, json.dumps(error), time.perf_counter() - t0


# --- the runner -------------------------------------------------------------------------------------------------------


def run_cases(study: str, version: int | str, fn: Callable[[Any], dict], cases: Sequence[Any], options: SweepOptions = SweepOptions(),
              *, label: Callable[[Any], str] | None = None) -> SweepResult:
    """Run ``fn(case)`` for every case on the backend of `options`, taking and storing records in the cache.

    Parameters
    ----------
    study : str
        The study's name (part of every key; prefix of the progress lines).
    version : int or str
        The study's case version (dimensionless): a new one recomputes every case.
    fn : callable case -> dict
        The case function: defined at the top level of a module or script, pure (its record depends on
        the case only); the record holds numbers, strings, bools, None, lists and dicts (numpy allowed).
    cases : sequence of frozen dataclass
        The cases (hashable, JSON-serialisable fields: numbers, strings, bools, None, tuples).
    options : SweepOptions
        Backend, workers, scheduler, ``fresh`` and the results folder of the cache (None: no cache).
    label : callable case -> str, optional
        The case's name in the progress lines (default its repr).

    Returns
    -------
    SweepResult
        The records in case order, and what the run did.
    """
    if not isinstance(study, str) or not study:
        raise ParameterError(f"`study` must be a non-empty string; got {study!r}.")
    if isinstance(version, bool) or not isinstance(version, (int, str)) or version == "":
        raise ParameterError(f"`version` must be an int or a non-empty string; got {version!r}.")
    if not isinstance(options, SweepOptions):
        raise ParameterError(f"`options` must be a tether_ocp.studies.SweepOptions; got {options!r:.80}.")
    cases = list(cases)
    fn_ref = _ref(fn, "fn")
    tasks = [{"fn": fn_ref, "fields": _fields(c), "cls": _ref(type(c), "cases")} for c in cases]
    keys = [case_key(study, version, fn, c) for c in cases]
    names = [(label or repr)(c) for c in cases]
    folder = None if options.cache is None else results_dir(options.cache) / CASES_DIR
    records: list[dict | None] = [None] * len(cases)
    cached_time = 0.0
    if folder is not None and not options.fresh:
        for i, key in enumerate(keys):
            hit = _read(folder / f"{key}.json", key, tasks[i]["fields"])
            if hit is not None:
                records[i], t = hit
                cached_time += t
    todo = [i for i, r in enumerate(records) if r is None]
    meter = _Meter(study, len(cases), len(cases) - len(todo), folder)
    times: list[float] = []

    def finish(i: int, completed: bool, text: str, seconds: float) -> None:
        payload = json.loads(text)
        if completed:
            records[i] = payload
            times.append(seconds)
            if folder is not None:
                write_text(folder / f"{keys[i]}.json", json.dumps({"key": keys[i], "study": study, "version": version,
                                                                   "case": tasks[i]["fields"], "elapsed_s": seconds,
                                                                   "record": payload}) + "\n")
        else:
            records[i] = {"completed": False, "error_type": payload["error_type"], "error_message": payload["error_message"],
                          "case": tasks[i]["fields"]}
            meter.note(f"case {names[i]} failed:\n{payload['traceback'].rstrip()}")
        meter.done(names[i], seconds, completed)

    workers = _BACKENDS[options.backend](options, [tasks[i] for i in todo], todo, names, meter, finish) if todo else 0
    meter.close()
    info = {"backend": options.backend, "workers": workers, "cases": len(cases), "computed": len(times),
            "from_cache": len(cases) - len(todo), "failed": sum(1 for r in records if "error_type" in r),
            "compute_time_s": round(sum(times), 2), "cached_compute_time_s": round(cached_time, 2)}
    return SweepResult(records, info)


def _read(path: Path, key: str, fields: dict) -> tuple[dict, float] | None:
    """A cached (record, seconds), or None if missing, unreadable or for another case."""
    try:
        payload = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(payload, dict) or payload.get("key") != key or payload.get("case") != fields or "record" not in payload:
        return None
    return payload["record"], float(payload.get("elapsed_s", 0.0))


def _serial(options, tasks, index, names, meter, finish) -> int:
    for task, i in zip(tasks, index):
        meter.running([names[i]])
        finish(i, *_execute(task))
    return 1


def _processes(options, tasks, index, names, meter, finish) -> int:
    n = options.workers or os.cpu_count() or 1
    pending = list(zip(tasks, index))
    with ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn")) as pool:
        running: dict = {}
        try:
            while pending or running:
                while pending and len(running) < n:  # one case per worker in flight: a kill loses only those
                    task, i = pending.pop(0)
                    running[pool.submit(_execute, task)] = i
                meter.running([names[i] for i in running.values()])
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    i = running.pop(fut)
                    finish(i, *_outcome(fut))
        except BaseException:
            for fut in running:
                fut.cancel()
            raise
    return n


def _outcome(future) -> tuple[bool, str, float]:
    """A finished future's (completed, text, seconds); a worker that died is a failed case."""
    try:
        return future.result()
    except Exception as err:  # noqa: BLE001 -- e.g. BrokenProcessPool, a worker lost on the cluster
        return False, json.dumps({"error_type": type(err).__name__, "error_message": str(err), "traceback": repr(err)}), 0.0


def _dask(options, tasks, index, names, meter, finish) -> int:
    try:
        import dask
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ParameterError("backend 'dask' needs dask.distributed: pip install 'tether_ocp[dask]'") from None
    address = options.scheduler or os.environ.get(SCHEDULER_ENV) or None
    cluster = None
    if address is None:
        # Dask's nannies pin BLAS to one thread by default; the other backends run with this process's setting, and a
        # different thread count changes the last bits of large eigenproblems: the workers get this process's setting
        environ = {k: v for k, v in dask.config.get("distributed.nanny.pre-spawn-environ").items() if k not in _BLAS_THREADS}
        environ.update({k: os.environ[k] for k in _BLAS_THREADS if k in os.environ})
        with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
            cluster = LocalCluster(n_workers=options.workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
    client = Client(address or cluster)
    try:
        if address is not None:
            for module, file, _ in sorted({t["fn"] for t in tasks} | {t["cls"] for t in tasks}):
                if module in ("__main__", Path(file).stem):  # a script or top-level module; packages must be installed
                    client.upload_file(file)
        slots = max(1, sum(client.nthreads().values()))
        meter.note(f"dask: {'scheduler ' + address if address else 'LocalCluster'}, {slots} worker threads")
        pending = list(zip(tasks, index))
        running, stream = {}, as_completed()
        while pending or running:
            while pending and len(running) < slots:
                task, i = pending.pop(0)
                fut = client.submit(_execute, task, pure=False)
                running[fut.key] = i
                stream.add(fut)
            meter.running([names[i] for i in running.values()])
            fut = next(stream)
            finish(running.pop(fut.key), *_outcome(fut))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return slots


_BACKENDS = {"serial": _serial, "processes": _processes, "dask": _dask}
_BLAS_THREADS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


class _Meter:
    """Progress of one sweep: a line per case on stderr and in the cache's log, a bar on a terminal."""

    def __init__(self, study: str, total: int, cached: int, folder: Path | None) -> None:
        self.study, self.total, self.k, self.failed, self.folder = study, total, cached, 0, folder
        self.start, self.computed, self.now = time.perf_counter(), 0, []
        self.bar = sys.stderr.isatty()
        where = f" in {folder}" if folder is not None else ""
        self.line(f"{total} cases: {cached} from the cache{where}, {total - cached} to compute")

    def line(self, text: str) -> None:
        stamp = f"[{self.study}] {text}"
        if self.bar:
            sys.stderr.write("\r\033[K")
        print(stamp, file=sys.stderr, flush=True)
        if self.folder is not None:
            append_text(self.folder / "sweep.log", f"{time.strftime('%Y-%m-%d %H:%M:%S')} {stamp}\n")
        self.draw()

    def note(self, text: str) -> None:
        self.line(text)

    def running(self, names: list[str]) -> None:
        self.now = names
        self.draw()

    def done(self, name: str, seconds: float, completed: bool) -> None:
        self.k += 1
        self.computed += 1
        self.failed += 0 if completed else 1
        elapsed = time.perf_counter() - self.start
        eta = elapsed / self.computed * (self.total - self.k)
        self.now = [n for n in self.now if n != name]
        self.line(f"case {self.k} of {self.total} {'done' if completed else 'FAILED'} in {seconds:.1f} s: {name} | elapsed "
                  f"{_clock(elapsed)}, ETA {_clock(eta)} | running: {'; '.join(self.now) or '-'} | failures so far: {self.failed}")

    def draw(self) -> None:
        if not self.bar:
            return
        width, frac = 30, self.k / max(self.total, 1)
        fill = "#" * int(width * frac) + "." * (width - int(width * frac))
        elapsed = time.perf_counter() - self.start
        eta = f", ETA {_clock(elapsed / self.computed * (self.total - self.k))}" if self.computed else ""
        text = f"[{self.study}] [{fill}] {self.k}/{self.total} ({_clock(elapsed)}{eta}) {'; '.join(self.now)}"
        sys.stderr.write("\r\033[K" + text[:shutil.get_terminal_size().columns - 1])  # one line, so \r redraws it
        sys.stderr.flush()

    def close(self) -> None:
        if self.bar:
            sys.stderr.write("\r\033[K")
            self.bar = False
        self.line(f"{self.total} cases in {_clock(time.perf_counter() - self.start)}, {self.failed} failed")
