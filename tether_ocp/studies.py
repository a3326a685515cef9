"""The helper that problems/*.py use to report: progress lines, JSON-safe summaries, atomic writes.

In: a study's name, its summary (nested dicts of numbers, strings, numpy arrays) and its figures
and tables. Out: ``results/<name>/summary.json`` plus the figures (PNG) and tables (Markdown),
each written to a temporary file and renamed into place, so an interrupted run never leaves a
half-written file and never destroys the previous result. The only module that writes files.

Results are deterministic: everything that changes from run to run (wall times, versions) goes
under the ``provenance`` key of the summary.
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["results_dir", "to_jsonable", "write_json", "write_text", "save_figure", "write_results", "Progress", "provenance"]


def results_dir(name: str) -> Path:
    """``$TETHER_OCP_RESULTS/<name>`` if set, else ``<repo>/results/<name>`` (created)."""
    root = os.environ.get("TETHER_OCP_RESULTS")
    base = Path(root) if root else Path(__file__).resolve().parents[1] / "results"
    out = base / name
    out.mkdir(parents=True, exist_ok=True)
    return out


def to_jsonable(obj: Any, digits: int = 10) -> Any:
    """Convert numpy scalars/arrays, complex numbers, tuples and non-finite floats to JSON-safe values.

    Floats are rounded to `digits` significant digits so that reruns are byte-identical across
    last-bit floating-point noise; NaN and inf become the strings "nan", "inf", "-inf".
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
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return float(f"{x:.{digits}g}")
    return obj


def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json(path: Path, summary: dict) -> Path:
    _atomic_write(Path(path), (json.dumps(to_jsonable(summary), indent=2, sort_keys=False) + "\n").encode())
    return Path(path)


def write_text(path: Path, text: str) -> Path:
    _atomic_write(Path(path), text.encode())
    return Path(path)


def save_figure(fig, path: Path, dpi: int = 130) -> Path:
    """Save a matplotlib figure atomically as PNG (deterministic metadata) and close it."""
    from .plotting import png_bytes

    _atomic_write(Path(path), png_bytes(fig, dpi=dpi))
    return Path(path)


def provenance(started: float) -> dict:
    import casadi
    import scipy

    from . import __version__

    return {
        "tether_ocp": __version__,
        "casadi": casadi.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "python": sys.version.split()[0],
        "machine": platform.machine(),
        "wall_time_s": round(time.perf_counter() - started, 2),
    }


class Progress:
    """Prints 'case k of N' lines with elapsed time to stderr."""

    def __init__(self, study: str, total: int | None = None) -> None:
        self.study, self.total, self.start, self.k = study, total, time.perf_counter(), 0

    def step(self, what: str) -> None:
        self.k += 1
        of = f" of {self.total}" if self.total else ""
        print(f"[{self.study}] case {self.k}{of} ({time.perf_counter() - self.start:6.1f} s): {what}", file=sys.stderr, flush=True)

    def note(self, what: str) -> None:
        print(f"[{self.study}] ({time.perf_counter() - self.start:6.1f} s) {what}", file=sys.stderr, flush=True)


def write_results(name: str, summary: dict, figures=(), texts: dict[str, str] | None = None, progress: Progress | None = None) -> Path:
    """Write one study's results into ``results/<name>/``: each (file name, figure) of `figures` as PNG,
    each (file name, text) of `texts`, and `summary.json` last (so a complete summary means complete results)."""
    out = results_dir(name)
    for fname, fig in figures:
        save_figure(fig, out / fname)
    for fname, text in (texts or {}).items():
        write_text(out / fname, text)
    write_json(out / "summary.json", summary)
    if progress is not None:
        progress.note(f"wrote {out}")
    return out
