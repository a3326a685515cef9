"""Every study's quick figures, read back from the matplotlib objects: each has a title in words, each axes an x and
a y label, and every numeric axis label names its unit in brackets or parentheses (``θ₁ [deg]``, ``time (orbits)``);
no label or title shows a raw key (``theta_1``) outside math text.

An axes without its own x label passes if it shares its x axis with a labelled one (the stacked panels of a time
history); a categorical axis (text tick labels) needs a label but no unit; a color bar needs its label with a unit.
"""

import re
from dataclasses import replace

import matplotlib

matplotlib.use("Agg")  # the test renders to memory; the studies' own command line does the same

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from tether_ocp.plotting import Curve, Panel, png_bytes, time_histories  # noqa: E402

from conftest import PROBLEMS, load_problem  # noqa: E402

UNIT = re.compile(r"\[[^\]]+\]|\([^)]+\)")
RAW_KEY = re.compile(r"\b[A-Za-z]+[0-9]*_[A-Za-z0-9_]+\b")  # snake_case identifiers: theta_1, miss_at_t_f_deg


load = load_problem


def words(text: str) -> str:
    """The text outside math ($...$), where a raw key would show as typed."""
    return re.sub(r"\$[^$]*\$", "", text)


def categorical(axis) -> bool:
    """An axis whose tick labels are words (cases, controllers), not numbers."""
    return any(re.search(r"[A-Za-z]", words(t.get_text())) for t in axis.get_ticklabels())


def figure_problems(fname: str, fig) -> list[str]:
    """What a reader would miss in one figure: a title, axis labels, units; raw keys in labels and titles."""
    fig.canvas.draw()  # tick labels are made at drawing time
    out = []
    axes = [ax for ax in fig.axes if ax.get_visible() and ax.axison]  # (an axes turned off holds a legend or a note)
    titles = [fig._suptitle.get_text() if fig._suptitle is not None else ""] + [ax.get_title() for ax in axes]
    if not any(t.strip() for t in titles):
        out.append(f"{fname}: no title")
    out += [f"{fname}: raw key {m!r} in title {t!r}" for t in titles for m in RAW_KEY.findall(words(t))]
    for ax in axes:
        if ax.get_label() == "<colorbar>":
            label = ax.get_ylabel() or ax.get_xlabel()
            if not UNIT.search(label):
                out.append(f"{fname}: color bar label {label!r} has no unit")
            continue
        for which in ("x", "y"):
            axis = getattr(ax, f"{which}axis")
            label = axis.get_label_text()
            where = f"{fname}, axes {ax.get_title() or ax.get_ylabel()!r}, {which} label {label!r}"
            if not label.strip():
                shared = ax.get_shared_x_axes() if which == "x" else ax.get_shared_y_axes()
                if not any(o is not ax and getattr(o, f"get_{which}label")().strip() for o in shared.get_siblings(ax)):
                    out.append(f"{fname}: an axes ({ax.get_title() or ax.get_ylabel()!r}) has no {which} label")
                continue
            if not categorical(axis) and not UNIT.search(label):
                out.append(f"{where}: no unit in brackets or parentheses")
            out += [f"{where}: raw key {m!r}" for m in RAW_KEY.findall(words(label))]
    return out


def study_figures(name: str, **changes) -> list[str]:
    """Run the study's QUICK configuration (with `changes`), make its figures, render each, and list the problems."""
    mod = load(name)
    cfg = replace(mod.QUICK, **changes) if changes else mod.QUICK
    summary = mod.run(cfg)
    problems, count = [], 0
    for fname, fig in mod.figures(summary):
        problems += figure_problems(fname, fig)
        assert len(png_bytes(fig)) > 10_000, fname  # it renders (and png_bytes closes it)
        count += 1
    assert count, f"{name} made no figure"
    return problems


SLOW = {"robustness": "its quick run takes ~60 s on a loaded 2-core machine"}
STUDIES = [pytest.param(p.stem, marks=pytest.mark.slow) if p.stem in SLOW else p.stem
           for p in sorted(PROBLEMS.glob("*.py")) if p.stem != "constraint_ablation"]  # that one: below (its quick OCP is slow)


@pytest.mark.parametrize("name", STUDIES)
def test_quick_figures_have_titles_labels_and_units(name):
    problems = study_figures(name)
    assert not problems, "\n".join(problems)


def test_constraint_ablation_figures_with_two_fast_controllers():
    # the quick configuration's maneuver with its two fast controllers (its OCP takes ~30 s: the full QUICK is below)
    mod = load("constraint_ablation")
    keep = tuple(c for c in mod.QUICK.controllers if not c.startswith("OCP"))
    problems = study_figures("constraint_ablation", controllers=keep)
    assert not problems, "\n".join(problems)


@pytest.mark.slow
def test_constraint_ablation_quick_figures():
    problems = study_figures("constraint_ablation")
    assert not problems, "\n".join(problems)


def test_the_check_catches_a_missing_unit_a_raw_key_and_a_missing_title():
    # the check itself can fail: a figure with the defects the issue names
    t = [0.0, 1.0]
    bad = time_histories([Panel([Curve(t, t, "a")], "theta_1"), Panel([Curve(t, t, "b")], r"$\theta_1$ [deg]")], "", xlabel="time")
    found = "\n".join(figure_problems("bad.png", bad))
    plt.close(bad)
    assert "no title" in found and "'theta_1'" in found and "no unit" in found and "x label 'time'" in found
    good = time_histories([Panel([Curve(t, t, "a")], r"$\theta_1 - \theta_{1,e}$ [deg]")], "In-plane motion", xlabel="time (orbits)")
    assert figure_problems("good.png", good) == []
    plt.close(good)
