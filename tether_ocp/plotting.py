"""Figures from results: time histories and eigenvalue maps. The only module importing matplotlib.

In: numpy arrays already in the units to show (studies convert SI to the paper's units first) and
labels. Out: matplotlib ``Figure`` objects; :func:`png_bytes`
renders one to PNG bytes with deterministic metadata for :mod:`tether_ocp.studies` to write.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from typing import Sequence

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

__all__ = ["use_file_backend", "Curve", "Panel", "Axes", "time_histories", "xy_figure", "eigenvalue_map", "png_bytes", "bar_chart", "BarPanel", "bar_grid"]

def use_file_backend() -> None:
    """Select matplotlib's Agg backend (figures to files, no screen), whatever ``MPLBACKEND`` says.

    Importing this module chooses no backend (notebooks and interactive sessions keep theirs);
    scripts that only write figures, such as the studies, call this before their first figure.
    """
    matplotlib.use("Agg")


COLORS = ("C0", "C3", "C2", "C1", "C4", "C5", "C6", "C7")


@dataclass(frozen=True)
class Curve:
    """One line of a plot.

    Attributes
    ----------
    x, y : ndarray
        The values, in the units the axis labels state.
    label : str
        Legend entry.
    style : str
        matplotlib line style (e.g. "-", "--", "o-").
    color : str or None
        matplotlib color; by position in the panel if None.
    """

    x: np.ndarray
    y: np.ndarray
    label: str
    style: str = "-"
    color: str | None = None


@dataclass(frozen=True)
class Panel:
    """One axes of a time-history figure.

    Attributes
    ----------
    curves : sequence of Curve
    ylabel : str
        y label with its unit.
    title : str
        Optional panel title.
    """

    curves: Sequence[Curve]
    ylabel: str
    title: str = ""


def time_histories(panels: Sequence[Panel], title: str, xlabel: str = "time (orbits)", ncols: int = 1, width: float = 8.0) -> plt.Figure:
    """A column (or grid) of time-history panels sharing the x axis.

    Parameters
    ----------
    panels : sequence of Panel
    title : str
        Figure title.
    xlabel : str
        x label with its unit.
    ncols : int
        Number of columns of panels.
    width : float
        Figure width (inches).

    Returns
    -------
    matplotlib.figure.Figure
    """
    nrows = int(np.ceil(len(panels) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(width, 2.3 * nrows + 0.8), sharex=True, squeeze=False)
    for ax, panel in zip(axes.flat, panels):
        for k, c in enumerate(panel.curves):
            ax.plot(c.x, c.y, c.style, color=c.color or COLORS[k % len(COLORS)], label=c.label, lw=1.2)
        ax.set_ylabel(panel.ylabel)
        if panel.title:
            ax.set_title(panel.title, fontsize=10)
        ax.grid(alpha=0.3)
        if len(panel.curves) > 1:
            ax.legend(fontsize=8, loc="best")
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel(xlabel)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def eigenvalue_map(sets: Sequence[tuple[str, np.ndarray, str]], title: str, labels: dict | None = None) -> plt.Figure:
    """Eigenvalues in the complex plane, two panels: all (symlog real axis) and the slow tether modes.

    Parameters
    ----------
    sets : sequence of (str, ndarray, str)
        (legend label, eigenvalues (1/s), marker) per set.
    title : str
        Figure title.
    labels : dict of (re, im) -> str, optional
        Annotations at points of the tether-mode panel (1/s).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    for k, (name, ev, marker) in enumerate(sets):
        ev = np.asarray(ev, dtype=complex)
        for ax in axes:
            ax.scatter(ev.real, ev.imag, marker=marker, s=60 if marker in "x+" else 40, label=name,
                       facecolors="none" if marker in "os^D" else None, edgecolors=COLORS[k] if marker in "os^D" else None,
                       color=COLORS[k] if marker not in "os^D" else None)
    axes[0].set_xscale("symlog", linthresh=1e-4)
    axes[0].set_title("all modes (real axis symlog, linear below 1e-4 1/s)", fontsize=10)
    slow = np.concatenate([np.asarray(ev)[np.abs(np.asarray(ev)) < 0.03] for _, ev, _ in sets])
    if slow.size:
        pad_r = max(1e-5, 1.3 * np.max(np.abs(slow.real)))
        axes[1].set_xlim(-pad_r, pad_r)
        axes[1].set_ylim(-0.002, 1.15 * np.max(np.abs(slow.imag)) + 1e-4)
    axes[1].set_title("tether modes (|lambda| < 0.03 1/s)", fontsize=10)
    if labels:
        for (re, im), text in labels.items():
            axes[1].annotate(text, (re, im), textcoords="offset points", xytext=(6, 4), fontsize=7)
    for ax in axes:
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set_xlabel("Re(lambda) (1/s)")
        ax.set_ylabel("Im(lambda) (rad/s)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def bar_chart(categories: Sequence[str], series: dict[str, Sequence[float]], ylabel: str, title: str, log: bool = False) -> plt.Figure:
    """Grouped bars: one group per category, one bar per series.

    Parameters
    ----------
    categories : sequence of str
    series : dict of str -> sequence of float
        Values per series (in the unit of `ylabel`).
    ylabel : str
        y label with its unit.
    title : str
        Figure title.
    log : bool
        Logarithmic y axis.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = plt.subplots(figsize=(max(6.0, 0.6 * len(categories) * max(1, len(series))), 4.2))
    x = np.arange(len(categories))
    w = 0.8 / max(1, len(series))
    for k, (name, vals) in enumerate(series.items()):
        ax.bar(x + (k - (len(series) - 1) / 2) * w, vals, w, label=name, color=COLORS[k % len(COLORS)])
    ax.set_xticks(x, categories, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel(ylabel)
    if log:
        ax.set_yscale("log")
    ax.set_title(title, fontsize=11)
    ax.grid(alpha=0.3, axis="y")
    if len(series) > 1:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


@dataclass(frozen=True)
class BarPanel:
    """One axes of bars: a value per category.

    Attributes
    ----------
    categories : sequence of str
    values : sequence of float
        One per category, in the unit of `ylabel` (NaN = no value; `missing` is written in its place).
    ylabel : str
        y label with its unit.
    title : str
    log : bool
        Logarithmic y axis.
    missing : str
        Text shown where a value is missing.
    """

    categories: Sequence[str]
    values: Sequence[float]
    ylabel: str
    title: str = ""
    log: bool = False
    missing: str = "failed"


def bar_grid(panels: Sequence[BarPanel], title: str, ncols: int = 4, panel_size: tuple[float, float] = (4.2, 3.2)) -> plt.Figure:
    """Small multiples of bar charts (one panel per case group), for many cases that one axis cannot hold.

    Parameters
    ----------
    panels : sequence of BarPanel
    title : str
        Figure title.
    ncols : int
        Panels per row.
    panel_size : (float, float)
        Width and height of one panel (inches).

    Returns
    -------
    matplotlib.figure.Figure
    """
    nrows = -(-len(panels) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(panel_size[0] * ncols, panel_size[1] * nrows + 0.6), squeeze=False)
    for ax, p in zip(axes.flat, panels):
        vals = np.asarray(p.values, dtype=float)
        x = np.arange(len(p.categories))
        ok = np.isfinite(vals) & ((vals > 0) if p.log else True)
        ax.bar(x[ok], vals[ok], 0.7, color=[COLORS[i % len(COLORS)] for i in x[ok]])
        if p.log:
            ax.set_yscale("log")
        lo = ax.get_ylim()[0]
        for i in x[~ok]:
            ax.text(i, lo, p.missing, rotation=90, ha="center", va="bottom", fontsize=7, color="0.4")
        ax.set_xticks(x, p.categories, rotation=40, ha="right", fontsize=7)
        ax.set_ylabel(p.ylabel, fontsize=8)
        ax.set_title(p.title, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    fig.suptitle(title, fontsize=12)
    fig.tight_layout()
    return fig


def png_bytes(fig: plt.Figure, dpi: int = 130) -> bytes:
    """Render `fig` to PNG bytes (no timestamp metadata) and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    dpi : int
        Resolution (dots per inch).

    Returns
    -------
    bytes
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


@dataclass(frozen=True)
class Axes:
    """One x-y axes.

    Attributes
    ----------
    curves : sequence of Curve
    xlabel, ylabel : str
        Axis labels with units.
    title : str
    logx, logy : bool
        Logarithmic axes.
    marker : str
        Unused marker hint (kept for compatibility).
    """

    curves: Sequence[Curve]
    xlabel: str
    ylabel: str
    title: str = ""
    logx: bool = False
    logy: bool = False
    marker: str = ""


def xy_figure(axes_specs: Sequence[Axes], title: str, width: float = 12.0, height: float = 5.0) -> plt.Figure:
    """Side-by-side x-y plots (each with its own axes labels).

    Parameters
    ----------
    axes_specs : sequence of Axes
    title : str
        Figure title.
    width, height : float
        Figure size (inches).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes = plt.subplots(1, len(axes_specs), figsize=(width, height), squeeze=False)
    for ax, spec in zip(axes[0], axes_specs):
        for k, c in enumerate(spec.curves):
            ax.plot(c.x, c.y, c.style, color=c.color or COLORS[k % len(COLORS)], label=c.label, ms=3, lw=1.2)
        ax.set_xlabel(spec.xlabel)
        ax.set_ylabel(spec.ylabel)
        if spec.logx:
            ax.set_xscale("log")
        if spec.logy:
            ax.set_yscale("log")
        if spec.title:
            ax.set_title(spec.title, fontsize=10)
        ax.grid(alpha=0.3, which="both")
        if len(spec.curves) > 1:
            ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig
