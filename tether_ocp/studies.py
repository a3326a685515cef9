"""What problems/*.py share: the :class:`Summary` a study's ``run()`` returns, its command line, and the writers.

In: a study's name, its ``run(config) -> Summary``, its configurations and its figure and table
makers. Out: ``results/<name>/`` with ``summary.json`` (the summary's record plus a ``provenance``
key), the figures (PNG) and the tables (Markdown), each written to a temporary file and renamed
into place, so an interrupted run never leaves a half-written file and never destroys the previous
result. The only module that writes files.

Results are deterministic: what changes from run to run (commit, versions, time, wall time) goes under
the ``provenance`` key. A quick run (``--quick``) writes to ``results/<name>-quick/``, never over the full results.

A study whose cases run on the case runner (:mod:`tether_ocp.sweep`) takes a second argument,
``run(config, options)``: the :class:`SweepOptions` that :func:`main` builds from the command line
(``--backend``, ``--workers``, ``--scheduler``, ``--fresh``), with the per-case cache in ``results/<name>/cases/``
(``results/<name>-quick/cases/`` for a quick run), which survives :func:`write_results` and is git-ignored.
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ParameterError

__all__ = ["Summary", "SweepOptions", "BACKENDS", "main", "results_dir", "to_jsonable", "write_json", "write_text", "append_text",
           "save_figure", "write_results", "Progress", "provenance"]

#: The case runner's backends (:mod:`tether_ocp.sweep`).
BACKENDS = ("serial", "processes", "dask")
#: The folder of a result set that holds the case runner's per-case cache; kept across result writes.
CASES_DIR = "cases"
#: The environment variable naming a Dask scheduler address (used by ``--backend dask`` without ``--scheduler``).
SCHEDULER_ENV = "TETHER_OCP_SCHEDULER"


@dataclass(frozen=True, eq=False)
class Summary:
    """What a study's ``run(config)`` returns: the record for ``summary.json`` and what its figures need.

    Attributes
    ----------
    study : str
        The study's name (its results folder).
    record : dict
        JSON-able content of ``summary.json`` (numbers in SI units unless a key names its unit).
    data : Any
        In-memory products the figures and tables are made from (trajectories, arrays); never written.
    wall_time_s : float
        Seconds the run took (s).
    sweep : dict, optional
        What the case runner reports (backend, workers, cases computed and taken from the cache, their
        compute times in s); written under ``provenance`` (it changes from run to run).
    """

    study: str
    record: dict
    data: Any = None
    wall_time_s: float = 0.0
    started: float = field(default=0.0, repr=False)
    sweep: dict | None = field(default=None, repr=False)

    def __getitem__(self, key: str) -> Any:
        """``summary[key]`` reads the record."""
        return self.record[key]

    def __contains__(self, key: str) -> bool:
        return key in self.record

    def with_provenance(self, config_name: str | None = None, command: list[str] | None = None) -> dict:
        """The record with the ``provenance`` key (:func:`provenance`; the case runner's report) last.

        Parameters
        ----------
        config_name, command : str, list of str, optional
            ``"quick"`` or ``"full"``; the command line (``sys.argv`` if None); dimensionless.
        """
        prov = {**provenance(self.started, config_name, command), **({"sweep": self.sweep} if self.sweep is not None else {})}
        return {**{k: v for k, v in self.record.items() if k != "provenance"}, "provenance": prov}


@dataclass(frozen=True)
class SweepOptions:
    """How a study's cases run (:func:`tether_ocp.sweep.run_cases`); :func:`main` builds it from the command line.

    Attributes
    ----------
    backend : str
        ``"serial"`` (in this process), ``"processes"`` (the standard library's process pool) or ``"dask"``
        (``dask.distributed``: a ``LocalCluster``, or the scheduler at `scheduler`).
    workers : int, optional
        Processes of the pool or workers of the ``LocalCluster`` (default: the machine's cores); not for
        ``"serial"`` nor with an existing scheduler.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); default ``$TETHER_OCP_SCHEDULER``,
        else a ``LocalCluster``. Only with ``backend="dask"``.
    fresh : bool
        Recompute every case, ignoring (and overwriting) the cache.
    cache : str, optional
        The results folder whose ``cases/`` holds the per-case records (``"maneuvers"``,
        ``"maneuvers-quick"``); None (the default when a study's ``run`` is called directly) keeps
        nothing on disk.
    """

    backend: str = "serial"
    workers: int | None = None
    scheduler: str | None = None
    fresh: bool = False
    cache: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.backend, str) or self.backend not in BACKENDS:
            raise ParameterError(f"`backend` must be one of {', '.join(map(repr, BACKENDS))}; got {self.backend!r}.")
        if self.workers is not None and (isinstance(self.workers, bool) or not isinstance(self.workers, (int, np.integer))
                                         or self.workers < 1):
            raise ParameterError(f"`workers` must be a positive integer or None; got {self.workers!r}.")
        if self.workers is not None and (self.backend == "serial" or self.scheduler):
            raise ParameterError(f"`workers` (the size of a process pool or LocalCluster) does not apply to backend {self.backend!r}"
                                 f"{' with a scheduler' if self.scheduler else ''}; got workers={self.workers!r}.")
        if self.scheduler is not None and (not isinstance(self.scheduler, str) or not self.scheduler or self.backend != "dask"):
            raise ParameterError(f"`scheduler` must be a Dask scheduler address (a non-empty string) with backend 'dask'; "
                                 f"got scheduler={self.scheduler!r} with backend {self.backend!r}.")
        if not isinstance(self.fresh, (bool, np.bool_)):
            raise ParameterError(f"`fresh` must be a bool (True or False); got {self.fresh!r}.")
        if self.cache is not None:
            _check_name("cache", self.cache)


def results_dir(name: str) -> Path:
    """``$TETHER_OCP_RESULTS/<name>`` if set, else ``<repo>/results/<name>`` (created).

    Parameters
    ----------
    name : str
        The study's results folder name.

    Returns
    -------
    Path
    """
    root = os.environ.get("TETHER_OCP_RESULTS")
    base = Path(root) if root else Path(__file__).resolve().parents[1] / "results"
    out = base / name
    out.mkdir(parents=True, exist_ok=True)
    return out


def to_jsonable(obj: Any, digits: int = 10) -> Any:
    """Convert numpy scalars/arrays, complex numbers, tuples and non-finite floats to JSON-safe values.

    Floats are rounded to `digits` significant digits so that reruns are byte-identical across
    last-bit floating-point noise; NaN and inf become the strings "nan", "inf", "-inf".

    Parameters
    ----------
    obj : Any
        Nested dicts, lists, tuples, numpy arrays and scalars.
    digits : int
        Significant digits kept of each float.

    Returns
    -------
    Any
        The JSON-safe value.
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v, digits) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v, digits) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist(), digits)
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (complex, np.complexfloating)):
        return {"re": to_jsonable(float(obj.real), digits), "im": to_jsonable(float(obj.imag), digits)}
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return ("nan" if math.isnan(x) else "inf" if x > 0 else "-inf") if not math.isfinite(x) else float(f"{x:.{digits}g}")
    return obj


def _umask_mode(directory: bool = False) -> int:
    """The mode a new file (or folder) gets under the process's umask (mkstemp and mkdtemp would give 0600, 0700)."""
    mask = os.umask(0)
    os.umask(mask)
    return (0o777 if directory else 0o666) & ~mask


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json(path: Path, summary: dict) -> Path:
    """Write `summary` (made JSON-safe by :func:`to_jsonable`) to `path` atomically.

    Parameters
    ----------
    path, summary : Path, dict
    """
    _atomic_write(Path(path), (json.dumps(to_jsonable(summary), indent=2, sort_keys=False) + "\n").encode())
    return Path(path)


def write_text(path: Path, text: str) -> Path:
    """Write `text` to `path` atomically (a temporary file beside it, fsynced, renamed into place).

    Parameters
    ----------
    path, text : Path, str
    """
    _atomic_write(Path(path), text.encode())
    return Path(path)


def append_text(path: Path, text: str) -> Path:
    """Append `text` to the file at `path` (created with its folder if missing): a log, never a result.

    Parameters
    ----------
    path, text : Path, str
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a", encoding="utf-8") as fh:
        fh.write(text)
    return path


def save_figure(fig, path: Path, dpi: int = 130) -> Path:
    """Save a matplotlib figure atomically as PNG (deterministic metadata) and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : Path
    dpi : int
        Resolution (dots per inch).

    Returns
    -------
    Path
    """
    from .plotting import png_bytes

    _atomic_write(Path(path), png_bytes(fig, dpi=dpi))
    return Path(path)


def provenance(started: float, config_name: str | None = None, command: list[str] | None = None) -> dict:
    """What made a result: git commit and dirty tree (files outside ``results/`` differing from it; ``"unknown"``
    outside a git checkout), versions, machine, UTC time, command line, configuration and wall time.

    Parameters
    ----------
    started : float
        ``time.perf_counter()`` at the start of the run (s).
    config_name, command : str, list of str, optional
        ``"quick"`` or ``"full"`` (``"unknown"`` if None); the command line (``sys.argv`` if None); dimensionless.

    Returns
    -------
    dict
    """
    from datetime import datetime, timezone
    from importlib.metadata import PackageNotFoundError, version
    from ._version import __version__

    versions = {}
    for name in ("casadi", "numpy", "scipy", "osqp", "matplotlib"):
        try:
            versions[name] = version(name)
        except PackageNotFoundError:  # an optional or vendored install
            versions[name] = "not installed"
    root, git = Path(__file__).resolve().parents[1], {"git_commit": "unknown", "git_dirty": "unknown"}
    try:  # the checkout holding this package, if any
        if Path(_git(root, "rev-parse", "--show-toplevel")).resolve() == root:
            git = {"git_commit": _git(root, "rev-parse", "HEAD"), "git_dirty": bool(_git(root, "status", "--porcelain", "--", ".", ":(exclude)results"))}
    except (OSError, subprocess.SubprocessError):
        pass
    return {"tether_ocp": __version__, **git, **versions, "python": sys.version.split()[0], "machine": platform.machine(),
            "utc_time": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "command": " ".join(shlex.quote(a) for a in (sys.argv if command is None else command)),
            "config_name": config_name or "unknown", "wall_time_s": round(time.perf_counter() - started, 2)}


def _git(root: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=20, check=True).stdout.strip()


class Progress:
    """Prints 'case k of N' lines with elapsed time to stderr.

    Parameters
    ----------
    study : str
        The study's name (prefix of every line).
    total : int, optional
        Number of cases, when known.
    """

    def __init__(self, study: str, total: int | None = None) -> None:
        self.study, self.total, self.start, self.k = study, total, time.perf_counter(), 0

    def step(self, what: str) -> None:
        """Announce the next case."""
        self.k += 1
        of = f" of {self.total}" if self.total else ""
        print(f"[{self.study}] case {self.k}{of} ({time.perf_counter() - self.start:6.1f} s): {what}", file=sys.stderr, flush=True)

    def note(self, what: str) -> None:
        """A line of news without a case number."""
        print(f"[{self.study}] ({time.perf_counter() - self.start:6.1f} s) {what}", file=sys.stderr, flush=True)


def _check_name(what: str, name: str) -> str:
    """A plain file or folder name: no separator, not '.' or '..', not hidden."""
    if not isinstance(name, str) or not name or name in (".", "..") or name.startswith(".") or "/" in name or "\\" in name \
            or os.sep in name or "\0" in name:
        raise ParameterError(f"`{what}` must be a plain file name inside results/<study>/ (no path separator, not hidden, "
                             f"not '..'); got {name!r}.")
    return name


def _serialise(summary: dict, figures, texts: dict[str, str] | None) -> dict[str, bytes]:
    """Every file of a result set as bytes, made before anything is written (a failure leaves the disk untouched)."""
    from .plotting import png_bytes

    files: dict[str, bytes] = {}
    for fname, text in (texts or {}).items():
        files[_check_name("texts", fname)] = text.encode()
    for fname, fig in figures:
        files[_check_name("figures", fname)] = png_bytes(fig)
    files["summary.json"] = (json.dumps(to_jsonable(summary), indent=2, sort_keys=False, allow_nan=False) + "\n").encode()
    return files


def write_results(name: str, summary: dict, figures=(), texts: dict[str, str] | None = None, progress: Progress | None = None) -> Path:
    """Write one study's result set into ``results/<name>/``, whole or not at all.

    Everything is serialised first (a bad summary or figure raises before any file is touched); the files go
    into a fresh temporary folder beside the target, fsynced, swapped in by rename (old set aside, new one in,
    old one removed), so an earlier run's files never mix with a new run's. Files get the umask's mode.
    Leftovers of an interrupted write (``.<name>.new-*``, ``.<name>.old-*``) are cleared first, the old set
    restored if a kill came between the renames. The case cache (``cases/``) moves from the old set to the new.

    Parameters
    ----------
    name : str
        The results folder: a plain name (``"station_keeping"``, ``"station_keeping-quick"``).
    summary : dict
        Content of ``summary.json``.
    figures : iterable of (str, Figure)
        PNG file names (plain names) and their figures.
    texts : dict of str -> str, optional
        Text file names (plain names) and their contents.
    progress : Progress, optional
        Told where the results went.

    Returns
    -------
    Path
        The results folder.
    """
    _check_name("name", name)
    files = _serialise(summary, figures, texts)
    target = results_dir(name)
    base = target.parent
    _recover(base, name)
    new = Path(tempfile.mkdtemp(dir=base, prefix=f".{name}.new-"))
    try:
        os.chmod(new, _umask_mode(directory=True))
        for fname, data in files.items():
            _atomic_write(new / fname, data)
        _fsync_dir(new)
        old = base / f".{name}.old-{os.getpid()}"
        if target.exists():
            os.rename(target, old)
        os.rename(new, target)
        _fsync_dir(base)
    except BaseException:
        shutil.rmtree(new, ignore_errors=True)
        raise
    _keep_cases(old, target)
    shutil.rmtree(old, ignore_errors=True)
    if progress is not None:
        progress.note(f"wrote {target}")
    return target


def _recover(base: Path, name: str) -> None:
    """Clear leftovers of an interrupted write; restore the old set if the new one never arrived."""
    target = base / name
    for left in base.glob(f".{name}.old-*"):
        if not target.exists() or not any(target.iterdir()):
            if target.exists():
                target.rmdir()
            os.rename(left, target)
        else:
            _keep_cases(left, target)
            shutil.rmtree(left, ignore_errors=True)
    for left in base.glob(f".{name}.new-*"):
        shutil.rmtree(left, ignore_errors=True)


def _keep_cases(old: Path, target: Path) -> None:
    """Move the per-case cache of the set renamed aside (`old`) into the new set, unless that has one."""
    if (old / CASES_DIR).is_dir() and not (target / CASES_DIR).exists():
        os.rename(old / CASES_DIR, target / CASES_DIR)


def main(study: str, run: Callable[..., Summary], config: Any, quick: Any, *,
         figures: Callable[[Summary], Iterable] | None = None, tables: Callable[[Summary], dict[str, str]] | None = None,
         argv: list[str] | None = None) -> Summary:
    """The command line every study shares: ``python problems/<study>.py [--quick] [--backend B] [--workers K] [--scheduler ADDR] [--fresh]``.

    Runs ``run(config)`` (``run(quick)`` with ``--quick``) and writes ``results/<study>/`` (``-quick/``): ``summary.json``
    with :func:`provenance`, ``figures(summary)`` and ``tables(summary)``. A `run` with a parameter ``options`` gets
    the :class:`SweepOptions` of the command line; other studies ignore the case runner's flags (with a note).

    Parameters
    ----------
    study : str
        The study's name.
    run : callable Config -> Summary, or (Config, SweepOptions) -> Summary
        The study's computation (writes nothing but its case cache).
    config, quick : Config
        The full and the quick configuration.
    figures : callable Summary -> iterable of (file name, Figure), optional
    tables : callable Summary -> dict of file name -> Markdown text, optional
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    Summary
    """
    parser = argparse.ArgumentParser(prog=f"problems/{study}.py", description=f"Run the {study} study and write results/{study}/.")
    parser.add_argument("--quick", action="store_true", help=f"the quick configuration, written to results/{study}-quick/")
    parser.add_argument("--backend", choices=BACKENDS, default="serial",
                        help="where the cases run: this process (default), a process pool, or Dask")
    parser.add_argument("--workers", type=int, default=None, help="size of the process pool or of the Dask LocalCluster (default: cores)")
    parser.add_argument("--scheduler", default=None, help=f"address of a running Dask scheduler (default ${SCHEDULER_ENV}, else a LocalCluster)")
    parser.add_argument("--fresh", action="store_true", help=f"recompute every case, ignoring the cache in results/{study}/{CASES_DIR}/")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    from .plotting import use_file_backend
    use_file_backend()  # a study writes its figures to files: Agg, whatever MPLBACKEND says
    name = f"{study}-quick" if args.quick else study
    try:
        options = SweepOptions(args.backend, args.workers, args.scheduler, args.fresh, cache=name)
    except ParameterError as err:
        parser.error(str(err))
    cfg, prog, started = (quick if args.quick else config), Progress(study), time.perf_counter()
    if "options" in inspect.signature(run).parameters:
        summary = run(cfg, options=options)
    else:
        if options != SweepOptions(cache=name):
            prog.note("this study does not run on the case runner: --backend, --workers, --scheduler and --fresh are ignored")
        summary = run(cfg)
    summary = replace(summary, started=summary.started or started)  # a run that did not start the clock: main's
    record = summary.with_provenance("quick" if args.quick else "full", sys.argv if argv is None else [f"problems/{study}.py", *argv])
    write_results(name, record, figures(summary) if figures is not None else (), tables(summary) if tables is not None else None, prog)
    return summary
