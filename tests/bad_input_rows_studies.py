"""Bad-input rows of the result writers (tether_ocp.studies): names that would leave results/<study>/."""

import os
import tempfile

from bad_input_table import Row
from tether_ocp import ParameterError
from tether_ocp.studies import write_results


def _in_scratch(fn):
    """Run `fn` with TETHER_OCP_RESULTS pointing at a fresh scratch folder (nothing outside it is touched)."""
    def call():
        old = os.environ.get("TETHER_OCP_RESULTS")
        with tempfile.TemporaryDirectory() as d:
            os.environ["TETHER_OCP_RESULTS"] = d
            try:
                return fn()
            finally:
                if old is None:
                    os.environ.pop("TETHER_OCP_RESULTS", None)
                else:
                    os.environ["TETHER_OCP_RESULTS"] = old
    return call


ROWS = [
    Row("studies.write_results", "study name escaping results/", _in_scratch(lambda: write_results("../escape", {})), ParameterError,
        "`name` must be a plain file name"),
    Row("studies.write_results", "text file name escaping the study folder",
        _in_scratch(lambda: write_results("s", {}, texts={"../../x.md": "x"})), ParameterError, "`texts` must be a plain file name"),
    Row("studies.write_results", "hidden file name", _in_scratch(lambda: write_results("s", {}, texts={".x": ""})), ParameterError,
        "not hidden"),
    Row("studies.write_results", "summary not JSON-serialisable", _in_scratch(lambda: write_results("s", {"a": object()})), TypeError,
        "not JSON serializable"),
]
