"""The row type of tests/test_bad_input.py and shared fixtures for the row files (tests/bad_input_rows_*.py)."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Callable

from tether_ocp import build_model, find_equilibrium, linearize, paper_1994


@dataclass(frozen=True)
class Row:
    """One public entry called with one bad input, and the outcome it must give.

    entry: the name in ``tether_ocp.__all__`` (or ``module.name`` for a submodule's public name) under test.
    case: what is bad, in words. call: makes the call (no arguments). error: the expected exception type, or
    None when the entry must return a result with ``success = False``. match: a regular expression the error's
    message must match, or (for a result) a fragment its ``message`` must contain.
    """

    entry: str
    case: str
    call: Callable[[], Any]
    error: type[BaseException] | None = None
    match: str = ""


@functools.cache
def n1(control: str = "aero"):
    """(model, equilibrium, linear system) of the paper's n = 1 system."""
    m = build_model(paper_1994(), 1, control, tether_mass="none")  # the paper's massless, drag-free tether
    eq = find_equilibrium(m)
    return m, eq, linearize(m, eq)
