"""One table of bad inputs over every public entry (issue 13): each row names the entry, what is bad, and the
outcome: the error type with a fragment of its message, or a result with ``success = False`` and a message.

The rows live in ``tests/bad_input_rows_*.py`` (one file per area, each a list ``ROWS``). A public name in
``tether_ocp.__all__`` without a row fails ``test_every_public_entry_has_rows``: add rows with the entry, or add the
name to ``EXEMPT`` with the reason it takes no input that could be bad.
"""

import importlib
import inspect
import re
from pathlib import Path

import pytest

import tether_ocp
from bad_input_table import Row

ROW_FILES = sorted(p.stem for p in Path(__file__).parent.glob("bad_input_rows_*.py"))
ROWS: list[Row] = [row for name in ROW_FILES for row in importlib.import_module(name).ROWS]

#: names of tether_ocp.__all__ that take no input a user could get wrong, with the reason
EXEMPT = {
    "__version__": "a string",
    "OUTPUT_NAMES": "a tuple of names",
    "TetherOCPError": "an exception class", "ParameterError": "an exception class", "ShapeError": "an exception class",
    "ControlDesignError": "an exception class", "SolverError": "an exception class",
    "SampledController": "a typing protocol",
    "paper_1994": "takes no argument", "paper_1994_calibrated": "takes no argument",
    "LQRResult": "built by lqr only", "FiniteHorizonLQ": "built by finite_horizon_lq only",
    "PolynomialTrackingLQ": "built by polynomial_tracking_lq only", "Equilibrium": "built by find_equilibrium only",
    "OCPResult": "built by solve_ocp only", "Mode": "built by modal_analysis only", "TetherModel": "built by build_model only",
    "LinearSystem": "built by linearize only",
}


def test_every_public_entry_has_rows():
    public = {n for n in tether_ocp.__all__ if callable(getattr(tether_ocp, n)) or n in EXEMPT}
    covered = {r.entry for r in ROWS}
    missing = sorted(public - covered - set(EXEMPT))
    assert not missing, f"public entries without bad-input rows: {missing}"
    stale = sorted(n for n in EXEMPT if n not in tether_ocp.__all__)
    assert not stale, f"EXEMPT names not in __all__: {stale}"


@pytest.mark.parametrize("row", ROWS, ids=[f"{r.entry}: {r.case}" for r in ROWS])
def test_bad_input(row: Row):
    if row.error is not None:
        with pytest.raises(row.error, match=row.match):
            row.call()
        return
    result = row.call()
    assert getattr(result, "success", None) is False, f"{row.entry} ({row.case}) reported success"
    message = getattr(result, "message", "")
    assert message and re.search(row.match, message), f"{row.entry} ({row.case}): message {message!r} lacks {row.match!r}"
