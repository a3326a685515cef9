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

__all__ = ["use_file_backend", "Curve", "Panel", "Axes", "time_histories", "xy_figure", "eigenvalue_map", "png_bytes", "ratio_table",
           "dot_rows", "symbol"]

def use_file_backend() -> None:
    """Select matplotlib's Agg backend (figures to files, no screen), whatever ``MPLBACKEND`` says.

    Importing this module chooses no backend (notebooks and interactive sessions keep theirs);
    scripts that only write figures, such as the studies, call this before their first figure.
    """
    matplotlib.use("Agg")


COLORS = ("C0", "C3", "C2", "C1", "C4", "C5", "C6", "C7")
_GREEK = {"theta", "phi", "Phi", "Theta", "Psi", "delta", "alpha", "beta", "lambda", "sigma"}


def symbol(name: str) -> str:
    """The math-text symbol of a state or input name: ``"theta_1"`` -> ``$\\theta_{1}$``, ``"Tx"`` -> ``$T_{x}$``.

    Parameters
    ----------
    name : str
        A state or input name of the model (dimensionless text).

    Returns
    -------
    str
    """
    base, _, sub = name.partition("_")
    if len(base) == 2 and base[0] == "T" and not sub:  # thrusts Tx, Ty, Tz and torques Tl, Tm, Tn
        base, sub = "T", base[1]
    elif base[:1] == "v" and base[1:].isdigit():
        base, sub = "v", f"{base[1:]},{sub}"
    base = "\\varepsilon" if base == "eps" else f"\\{base}" if base in _GREEK else base
    return f"${base}_{{{sub}}}$" if sub else f"${base}$"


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
    lines : sequence of (float, str)
        Horizontal reference lines (a limit, a target) at y, with their legend entry (an empty one: none, the style
        of the line before, for the lower of a +- pair), drawn dashed or dotted in grey.
    ylim : (float, float), optional
        The y range shown; what lies beyond is clipped, and its extremes are written in the panel.
    inset : sequence of Curve
        Curves of a zoomed inset (upper right), e.g. the first minute sampled finely.
    inset_xlabel : str
        x label of the inset, with its unit.
    """

    curves: Sequence[Curve]
    ylabel: str
    title: str = ""
    lines: Sequence[tuple[float, str]] = ()
    ylim: tuple[float, float] | None = None
    inset: Sequence[Curve] = ()
    inset_xlabel: str = "time [s]"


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
        k = -1
        for y, label in panel.lines:  # an unlabelled line (the lower limit of a +- pair) keeps the style of the one before
            k += bool(label) or k < 0
            ax.axhline(y, color="0.35", ls=(0, (4, 3)) if k % 2 == 0 else ":", lw=1.0, label=label)
        if panel.ylim is not None:
            _clip(ax, panel.curves, panel.ylim)
        if panel.inset:
            _inset(ax, panel)
        ax.set_ylabel(panel.ylabel)
        if panel.title:
            ax.set_title(panel.title, fontsize=10)
        ax.grid(alpha=0.3)
        if len(panel.curves) + len(panel.lines) > 1:
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for col in range(ncols):  # the lowest panel shown in each column carries the time axis
        shown = [ax for ax in axes[:, col] if ax.get_visible()]
        if shown:
            shown[-1].xaxis.set_tick_params(labelbottom=True)
            shown[-1].set_xlabel(xlabel)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def _clip(ax, curves: Sequence[Curve], ylim: tuple[float, float]) -> None:
    """Show only `ylim`; write the extremes of the curves that leave it (so nothing is hidden silently)."""
    ax.set_ylim(*ylim)
    beyond = []
    for c in curves:
        y = np.asarray(c.y, dtype=float)
        lo, hi = np.nanmin(y), np.nanmax(y)
        if lo < ylim[0] or hi > ylim[1]:
            beyond.append(f"{c.label}: {lo:.3g} to {hi:.3g}")
    if beyond:
        ax.text(0.99, 0.03, "clipped, full range " + "; ".join(beyond), transform=ax.transAxes, ha="right", va="bottom", fontsize=7,
                color="0.25", bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.7", alpha=0.9))


def _inset(ax, panel: Panel) -> None:
    """A zoomed copy of the panel's subject in its upper right corner."""
    sub = ax.inset_axes([0.58, 0.5, 0.4, 0.45])
    for k, c in enumerate(panel.inset):
        sub.plot(c.x, c.y, c.style, color=c.color or COLORS[k % len(COLORS)], lw=0.9)
    sub.set_xlabel(panel.inset_xlabel, fontsize=7, labelpad=1)
    sub.set_ylabel(panel.ylabel, fontsize=7, labelpad=1)
    sub.tick_params(labelsize=6, pad=1)
    sub.grid(alpha=0.3)
    sub.set_facecolor((1, 1, 1, 0.92))


def dot_rows(rows: Sequence[str], series: dict[str, Sequence[float]], xlabel: str, title: str,
             failures: dict[str, Sequence[str]] | None = None, ylabel: str = "case") -> plt.Figure:
    """A dot plot: one row per case, one marker per series on a linear x axis; a failed value is marked and named.

    Parameters
    ----------
    rows : sequence of str
        Row labels, written in full (no truncation).
    series : dict of str -> sequence of float
        Values per series, one per row (in the unit of `xlabel`); NaN where the series has no value.
    xlabel : str
        x label with its unit.
    title : str
        Figure title.
    failures : dict of str -> sequence of str, optional
        Per series, one text per row: why the value is missing ("" where it is not). A missing value is
        drawn as a red cross at the right edge, its text beside the axes.
    ylabel : str
        What the rows are.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = plt.subplots(figsize=(12.0, 0.6 * len(rows) + 1.8))
    y = np.arange(len(rows))[::-1]
    finite = [v for vals in series.values() for v in np.asarray(vals, dtype=float) if np.isfinite(v)]
    right = 1.15 * max(finite) if finite else 1.0
    markers = "os^D"
    for k, (name, vals) in enumerate(series.items()):
        vals = np.asarray(vals, dtype=float)
        off = (k - (len(series) - 1) / 2) * 0.3
        ok = np.isfinite(vals)
        ax.plot(vals[ok], y[ok] + off, markers[k % 4], color=COLORS[k % len(COLORS)], ms=7, label=name, ls="none")
        for i in np.flatnonzero(~ok):
            why = (failures or {}).get(name, [""] * len(rows))[i] or "no value"
            ax.plot([right], [y[i] + off], "x", color="C3", ms=9, mew=2)
            ax.annotate(f"{name}: {why}", (1.0, y[i] + off), xycoords=("axes fraction", "data"), xytext=(6, 0),
                        textcoords="offset points", ha="left", va="center", fontsize=8, color="C3")
    if any(not np.all(np.isfinite(np.asarray(v, dtype=float))) for v in series.values()):
        ax.plot([], [], "x", color="C3", ms=9, mew=2, label="failed (reason written)")
    ax.set_xlim(0.0, right * 1.04)
    ax.set_yticks(y, rows, fontsize=9)
    ax.set_ylim(-0.7, len(rows) - 0.3)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, axis="x")
    ax.legend(fontsize=8, loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=len(series) + 1, borderaxespad=0.2)
    fig.suptitle(title, fontsize=11, x=0.02, ha="left")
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
    axes[1].set_title(r"tether modes ($|\lambda|$ < 0.03 1/s)", fontsize=10)
    if labels:
        for (re, im), text in labels.items():
            axes[1].annotate(text, (re, im), textcoords="offset points", xytext=(6, 4), fontsize=7)
    for ax in axes:
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set_xlabel(r"real part Re $\lambda$ [1/s]")
        ax.set_ylabel(r"imaginary part Im $\lambda$ [rad/s]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def ratio_table(rows: Sequence[str], columns: Sequence[str], ratio: np.ndarray, notes: Sequence[Sequence[str]], title: str,
                colorbar_label: str) -> plt.Figure:
    """A heat table: one cell per row and column, colored by a ratio on a log scale (1 = the reference), with a note.

    Parameters
    ----------
    rows, columns : sequence of str
        Row labels (e.g. maneuver and control set) and column labels (e.g. controllers).
    ratio : ndarray, shape (len(rows), len(columns))
        The ratio shown by color (dimensionless, > 0); NaN: no value (a failed or absent case, hatched).
    notes : sequence of sequence of str
        Text written in each cell (e.g. the ratio and the miss, or why the case failed).
    title : str
        Figure title.
    colorbar_label : str
        Label of the color bar (what the ratio is).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.colors import LogNorm

    ratio = np.asarray(ratio, dtype=float)
    fig, ax = plt.subplots(figsize=(1.55 * len(columns) + 3.2, 0.55 * len(rows) + 1.8))
    finite = ratio[np.isfinite(ratio) & (ratio > 0)]
    span = max(2.0, float(np.max(np.abs(np.log10(finite))))) if finite.size else 2.0
    im = ax.imshow(np.where(np.isfinite(ratio) & (ratio > 0), ratio, np.nan), cmap="RdYlGn_r", aspect="auto",
                   norm=LogNorm(vmin=10 ** -min(span, 1.0), vmax=10 ** span))
    for i in range(len(rows)):
        for j in range(len(columns)):
            if not (np.isfinite(ratio[i, j]) and ratio[i, j] > 0):
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="///", color="0.6", lw=0))
            ax.text(j, i, notes[i][j], ha="center", va="center", fontsize=7)
    ax.set_xticks(range(len(columns)), columns, rotation=30, ha="right", fontsize=8)
    ax.set_yticks(range(len(rows)), rows, fontsize=8)
    ax.set_xlabel("controller")
    ax.set_ylabel("maneuver, control set")
    fig.colorbar(im, ax=ax, label=colorbar_label, shrink=0.8)
    ax.set_title(title, fontsize=10)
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
    lines : sequence of (float, str)
        Horizontal reference lines (a limit, a threshold) at y, with their legend entry.
    ylim : (float, float), optional
        The y range shown; points beyond it are drawn on its edge as hollow triangles (nothing hidden).
    xticks : sequence of float, optional
        x tick positions, labelled with their values (e.g. the swept values).
    legend : str
        matplotlib legend location, or ``"outside"`` (right of the axes, never over the data).
    """

    curves: Sequence[Curve]
    xlabel: str
    ylabel: str
    title: str = ""
    logx: bool = False
    logy: bool = False
    lines: Sequence[tuple[float, str]] = ()
    ylim: tuple[float, float] | None = None
    xticks: Sequence[float] | None = None
    legend: str = "best"


def xy_figure(axes_specs: Sequence[Axes], title: str, width: float = 12.0, height: float = 5.0, ncols: int | None = None,
              shared_legend: bool = False) -> plt.Figure:
    """Side-by-side x-y plots (each with its own axes labels), in one row or a grid of `ncols` columns.

    Parameters
    ----------
    axes_specs : sequence of Axes
    title : str
        Figure title.
    width, height : float
        Figure size (inches).
    ncols : int, optional
        Columns of the grid (default: all in one row).
    shared_legend : bool
        One legend below the axes for every distinct entry, instead of one per axes.

    Returns
    -------
    matplotlib.figure.Figure
    """
    ncols = ncols or len(axes_specs)
    fig, axes = plt.subplots(-(-len(axes_specs) // ncols), ncols, figsize=(width, height), squeeze=False)
    for ax, spec in zip(axes.flat, axes_specs):
        clipped = False
        for k, c in enumerate(spec.curves):
            color = c.color or COLORS[k % len(COLORS)]
            y = np.asarray(c.y, dtype=float)
            if spec.ylim is not None:
                over = y > spec.ylim[1]
                if over.any():  # (an empty unclipped line would stretch the layout to the figure's origin)
                    ax.plot(np.asarray(c.x)[over], np.full(over.sum(), spec.ylim[1]), "^", color=color, mfc="none", ms=8, clip_on=False)
                y, clipped = np.where(over, spec.ylim[1], y), clipped or bool(over.any())
            ax.plot(c.x, y, c.style, color=color, label=c.label, ms=4, lw=1.2)
        for k, (y, label) in enumerate(spec.lines):
            ax.axhline(y, color="0.35", ls=(0, (4, 3)) if k % 2 == 0 else ":", lw=1.0, label=label)
        ax.set_xlabel(spec.xlabel)
        ax.set_ylabel(spec.ylabel)
        if spec.logx:
            ax.set_xscale("log")
        if spec.logy:
            ax.set_yscale("log")
        if spec.ylim is not None:
            ax.set_ylim(*spec.ylim)
        if clipped:
            ax.plot([], [], "^", color="0.4", mfc="none", ms=8, label="beyond the axis (drawn at its edge)")
        if spec.xticks is not None:
            ax.set_xticks(list(spec.xticks), [f"{v:g}" for v in spec.xticks])
            ax.minorticks_off()
        if spec.title:
            ax.set_title(spec.title, fontsize=10)
        ax.grid(alpha=0.3, which="both")
        if len(spec.curves) + len(spec.lines) + clipped > 1 and not shared_legend:
            out = spec.legend == "outside"
            ax.legend(fontsize=8, loc="upper left" if out else spec.legend, bbox_to_anchor=(1.01, 1.0) if out else None)
    for ax in axes.flat[len(axes_specs):]:
        ax.set_visible(False)
    fig.suptitle(title, fontsize=11)
    if shared_legend:
        entries = {}
        for ax in axes.flat:
            for h, lab in zip(*ax.get_legend_handles_labels()):
                entries.setdefault(lab, h)
        rows = -(-len(entries) // 3)
        fig.legend(list(entries.values()), list(entries), loc="lower center", ncol=3, fontsize=9, frameon=False)
        fig.tight_layout(rect=(0, min(0.4, 0.03 + 0.3 * rows / height), 1, 1))
    else:
        fig.tight_layout()
    return fig
