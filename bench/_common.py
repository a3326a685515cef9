"""Timing helpers shared by the benchmark scripts: medians of repeated runs in this process."""

from __future__ import annotations

import statistics
import time
from typing import Callable


def median_time(fn: Callable[[], object], repeat: int = 7, min_time: float = 0.2, max_number: int = 100000) -> float:
    """Median wall time (s) of one call of `fn`, from `repeat` batches of calls lasting >= `min_time` each."""
    fn()  # warm up (first-call setup, caches)
    number = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        dt = time.perf_counter() - t0
        if dt >= min_time or number >= max_number:
            break
        number = min(max_number, max(number * 2, int(number * min_time / max(dt, 1e-9))))
    samples = [dt / number]
    for _ in range(repeat - 1):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - t0) / number)
    return statistics.median(samples)


def fmt_time(s: float) -> str:
    return f"{s * 1e6:8.1f} us" if s < 1e-3 else f"{s * 1e3:8.2f} ms" if s < 1 else f"{s:8.2f} s "


def error_relative_to_excursion(x, ref, x_eq) -> float:
    """max over time and states of |x - ref| / (the state's excursion max |ref - x_eq|), over states that move."""
    import numpy as np

    exc = np.max(np.abs(ref - x_eq), axis=0)
    keep = exc > 1e-12 * np.max(exc)
    return float(np.max(np.abs(x - ref)[:, keep] / exc[keep]))
