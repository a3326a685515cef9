"""A result set appears whole or not at all (tether_ocp.studies.write_results)."""

import json
import os

import pytest

from tether_ocp import ParameterError
from tether_ocp.studies import write_results


@pytest.fixture
def base(tmp_path, monkeypatch):
    monkeypatch.setenv("TETHER_OCP_RESULTS", str(tmp_path))
    return tmp_path


def test_a_new_set_replaces_the_old_one_whole(base):
    write_results("s", {"a": 1.0}, texts={"t.md": "x", "stale.md": "y"})
    out = write_results("s", {"a": 2.0}, texts={"t.md": "z"})
    assert sorted(os.listdir(out)) == ["summary.json", "t.md"]  # the earlier run's extra file is gone
    assert json.loads((out / "summary.json").read_text()) == {"a": 2.0}
    assert sorted(os.listdir(base)) == ["s"]  # no temporary folder left
    mask = os.umask(0)
    os.umask(mask)
    assert (out / "t.md").stat().st_mode & 0o777 == 0o666 & ~mask


def test_a_failure_while_serialising_leaves_the_old_set_untouched(base):
    write_results("s", {"a": 1.0}, texts={"t.md": "x"})
    with pytest.raises(TypeError):
        write_results("s", {"a": object()}, texts={"t.md": "new"})
    assert (base / "s" / "t.md").read_text() == "x"
    assert json.loads((base / "s" / "summary.json").read_text()) == {"a": 1.0}
    assert sorted(os.listdir(base)) == ["s"]


def test_leftovers_of_a_killed_write_are_cleared_and_the_old_set_restored(base):
    write_results("s", {"a": 1.0})
    # a kill between the two renames: the old set aside, the new one never moved in
    os.rename(base / "s", base / ".s.old-123")
    (base / ".s.new-abc").mkdir()
    write_results("other", {})
    out = write_results("s", {"a": 3.0})
    assert json.loads((out / "summary.json").read_text()) == {"a": 3.0}
    assert sorted(os.listdir(base)) == ["other", "s"]


@pytest.mark.parametrize("name", ["../escape", ".hidden", "a/b", "", ".."])
def test_names_that_leave_the_results_folder_are_refused(base, name):
    with pytest.raises(ParameterError, match="plain file name"):
        write_results(name, {})
    with pytest.raises(ParameterError, match="plain file name"):
        write_results("s", {}, texts={f"{name}/x.md" if name else "": "x"})
    assert not (base.parent / "escape").exists()
