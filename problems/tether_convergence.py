"""Beyond the paper: convergence of the equilibrium and the low spectrum with tether discretization.

Question: with a massive, drag-carrying tether, how many lumped masses does the tether need before
the equilibrium shape and the lowest modes stop changing?

Setup: Table 1's vehicle, tether EA = 1e4 N, 100 km, 1 kg/km, 1 mm diameter, cross-flow
C_D = 2.2; US Standard Atmosphere 1976; n = 1, 2, 5, 10, 20, 50 segments, every one with the same
physics, ``build_model``'s default tether (``tether_mass="lumped"``, drag on): its mass and cross-flow
drag lumped at the nodes, for n = 1 half of it on the vehicle.

Reproduces: no figure of the paper; it checks how far one segment (n = 1) is from a converged
massive tether. The paper's own tether is massless and drag-free (``tether_mass="none"``, the
paper_table2 study, whose alternatives include this study's n = 1 case).
Writes ``results/tether_convergence/`` (summary.json, table.md, shape and spectrum figure). Each n is
one case of the case runner (``tether_ocp.sweep``); its record carries the tether shape the figure
plots (n + 1 points), which ``run`` moves out of the summary.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tether_ocp import build_model, find_equilibrium, linearize, modal_analysis, paper_1994
from tether_ocp.calibration import equilibrium_report
from tether_ocp.plotting import Axes, Curve, xy_figure
from tether_ocp.studies import Summary, SweepOptions, main
from tether_ocp.sweep import failed_cases, run_cases

NAME = "tether_convergence"
VERSION = 1  # of converge_case's records: bump it when they change
TRACKED = ("in-plane libration", "out-of-plane libration", "in-plane transverse 1", "out-of-plane transverse 1",
           "tether longitudinal", "pitch")

#: Units of the summary's values whose keys do not name them ("<key>": every key of that dict; [] every element of a list).
UNITS = {"config.n_values[], cases[].n_segments": "1 (segments)", "cases[].modes.<mode>": "re in 1/s, im in rad/s",
         "cases[].difference_to_finest.<key>": "1 (relative to the finest n: vehicle x, or the mode's frequency)",
         "cases[].n_unstable_modes": "1 (count)", "tether.drag_coefficient": "1"}


@dataclass(frozen=True)
class Config:
    n_values: tuple[int, ...] = (1, 2, 5, 10, 20, 50)


QUICK = Config(n_values=(1, 2, 5))


@dataclass(frozen=True)
class Case:
    """One discretization of Table 1's tether (paper_1994 preset, lumped tether mass and drag, aerodynamic control)."""

    n_segments: int


def run(cfg: Config = Config(), options: SweepOptions = SweepOptions()) -> Summary:
    started = time.perf_counter()
    params = paper_1994()
    # --- every discretization: equilibrium, shape, lowest modes (one case each)
    sweep = run_cases(NAME, VERSION, converge_case, [Case(n) for n in cfg.n_values], options,
                      label=lambda c: f"n = {c.n_segments}: build, equilibrium, linearization, modes")
    cases = [{k: v for k, v in r.items() if k != "shape_km"} for r in sweep.completed]
    shapes = {r["n_segments"]: np.array(r["shape_km"]) for r in sweep.completed if "shape_km" in r}
    # --- each against the finest
    difference_to_finest(cases)
    tether = params.tether
    record = {"config": {"n_values": list(cfg.n_values)},
              "tether": {"linear_density_kg_m": tether.linear_density, "diameter_m": tether.diameter,
                         "drag_coefficient": tether.drag_coefficient, "EA_N": tether.EA, "length_m": tether.length},
              "cases": cases, **failed_cases(sweep), "units": UNITS}
    return Summary(NAME, record, shapes, started=started, sweep=sweep.info)


def converge_case(case: Case) -> dict:
    """One discretization: equilibrium, shape (``shape_km``: x, y, z of nodes m_1..m_n and P) and the first mode of each tracked kind."""
    params, n = paper_1994(), case.n_segments
    model = build_model(params, n, "aero", tether_mass="lumped", tether_drag=True)  # build_model's default, said explicitly
    eq = find_equilibrium(model)
    rec = {"n_segments": n, "equilibrium_success": eq.success, "equilibrium_message": eq.message}
    if not eq.success:
        return rec
    rep = equilibrium_report(model, eq)
    out = model.evaluate_outputs(eq.x)
    modes = modal_analysis(linearize(model, eq))
    first = {}
    for md in modes:
        first.setdefault(md.label, md)
    rec.update({
        "vehicle_x_km": rep["x_km"], "vehicle_z_km": rep["z_km"], "vehicle_altitude_km": rep["altitude_km"],
        "theta_1_deg": rep["theta1_deg"], "total_stretch_km": rep["stretch_km"],
        "tension_at_vehicle_N": float(out["tensions"][0]), "tension_at_main_satellite_N": float(out["tensions"][-1]),
        "tether_mass_kg": float(np.sum(model.masses) - params.vehicle.mass),
        "modes": {lbl: ({"re": first[lbl].eigenvalue.real, "im": first[lbl].eigenvalue.imag} if lbl in first else None) for lbl in TRACKED},
        "n_unstable_modes": int(sum(1 for md in modes if md.eigenvalue.real > 0)),
        "shape_km": np.hstack([out["positions"], np.zeros((3, 1))]) / 1e3,
    })
    return rec


def difference_to_finest(cases: list[dict]) -> None:
    """Add to each converged case its relative difference to the finest converged one (vehicle x, mode frequencies)."""
    finest = [c for c in cases if "modes" in c][-1]
    for c in cases:
        if "modes" not in c:
            continue
        c["difference_to_finest"] = {
            "vehicle_x_rel": (c["vehicle_x_km"] - finest["vehicle_x_km"]) / abs(finest["vehicle_x_km"]),
            **{lbl: (c["modes"][lbl]["im"] - finest["modes"][lbl]["im"]) / finest["modes"][lbl]["im"]
               for lbl in TRACKED if c["modes"].get(lbl) and finest["modes"].get(lbl) and finest["modes"][lbl]["im"]},
        }


def tables(summary: Summary) -> dict[str, str]:
    s = summary.record
    L = ["# Tether discretization convergence (massive, drag-carrying tether)", "",
         f"Tether: {s['tether']['length_m'] / 1e3:.0f} km, EA = {s['tether']['EA_N']:.0f} N, {s['tether']['linear_density_kg_m'] * 1e3:.2f} kg/km, "
         f"d = {s['tether']['diameter_m'] * 1e3:.1f} mm, cross-flow C_D = {s['tether']['drag_coefficient']}. Frequencies in rad/s; "
         "relative differences to the finest n in brackets.", "",
         "| n | vehicle x (km) | vehicle z (km) | theta_1 (deg) | " + " | ".join(TRACKED) + " | unstable modes |",
         "|---|---|---|---|" + "---|" * len(TRACKED) + "---|"]
    for c in s["cases"]:
        if "modes" not in c:
            L.append(f"| {c['n_segments']} | equilibrium failed: {c['equilibrium_message']} |")
            continue
        d = c["difference_to_finest"]
        cells = []
        for lbl in TRACKED:
            m = c["modes"].get(lbl)
            cells.append("-" if m is None else f"{m['im']:.4e} ({d.get(lbl, 0.0):+.1e})")
        L.append(f"| {c['n_segments']} | {c['vehicle_x_km']:.3f} ({d['vehicle_x_rel']:+.1e}) | {c['vehicle_z_km']:.3f} | {c['theta_1_deg']:.2f} | "
                 + " | ".join(cells) + f" | {c['n_unstable_modes']} |")
    L += ["", "theta_1 is the angle of the lowest segment: with drag on the tether the tether bows, so theta_1 at the "
          "vehicle is smaller than the chord angle and converges more slowly than the vehicle's position.", ""]
    return {"table.md": "\n".join(L)}


def figures(summary: Summary):
    s, shapes = summary.record, summary.data
    ok = [c for c in s["cases"] if "modes" in c]
    finest = ok[-1]["n_segments"] if ok else 0
    coarser = [c for c in ok if c["n_segments"] != finest]
    ns = np.array([c["n_segments"] for c in coarser], dtype=float)
    shape_curves = [Curve(pts[0], pts[2], f"n = {n}", "o-" if n <= 10 else "-") for n, pts in shapes.items()]
    err_curves = [Curve(ns, np.abs([c["difference_to_finest"]["vehicle_x_rel"] for c in coarser]), "vehicle position x", "o-", color="k")]
    for lbl in TRACKED[:-1]:
        err = np.abs([c["difference_to_finest"].get(lbl, np.nan) for c in coarser])
        err_curves.append(Curve(ns, np.where(err > 0, err, np.nan), f"{lbl} frequency", "o-"))
    yield "convergence.png", xy_figure(
        [Axes(shape_curves, "along-track position x [km]", "radial position z [km]", "equilibrium shape of the tether (P at the origin)"),
         Axes(err_curves, "number of tether segments n [–]", f"relative difference to n = {finest} [–]",
              f"convergence: |value(n) - value({finest})| / |value({finest})|", logx=True, logy=True,
              xticks=[float(n) for n in ns], legend="outside")],
        "Massive, drag-carrying tether: convergence of the shape and the lowest modes with the number of lumped masses", width=15)


if __name__ == "__main__":
    main(NAME, run, Config(), QUICK, figures=figures, tables=tables)
