"""Reproduction of the paper's Table 2 (system matrix and eigenvalues, n = 1) and its calibration.

Question: how close do Table 1's data, read faithfully, come to the A matrix and eigenvalues that
No & Cochran (1994) printed in Table 2 and to their equilibrium (x = -24.55 km, z = -98.73 km)?
Which values of the inputs the paper leaves open (the atmosphere near the vehicle) or that
Table 2 contradicts (the pitch stiffness Cm_alpha) reproduce them, found by a least-squares fit?

Setup: the paper's massless, drag-free tether (``tether_mass="none"``), equatorial circular orbit of
6578 km, still air, aerodynamic trim at zero deflection, exact CasADi linearization; the faithful
Table 1 preset and the calibrated preset. Among the alternatives, the toolbox's default tether at
n = 1 (1 kg/km lumped, half of it with its cross-flow drag on the vehicle), with and without drag.

Reproduces: Table 2 (A entry by entry, eigenvalues mode by mode) and, for both presets, the
linear-vs-nonlinear uncontrolled motion of Figs. 3-5. Writes ``results/paper_table2/``:
summary.json, table2.md, eigenvalue map and the uncontrolled histories.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from tether_ocp import (build_model, controllability, find_equilibrium, linearize, modal_analysis, paper_1994,
                        paper_1994_calibrated, simulate, simulate_linear)
from tether_ocp.calibration import (eigen_report, equilibrium_report, fit_table2, match_modes, paper_equilibrium_altitude,
                                    table2_residuals)
from tether_ocp.paper_data import (PAPER_EQUILIBRIUM_KM, TABLE2_A, TABLE2_EIGENVALUES, TABLE2_TYPOS, paper_perturbed_state,
                                   to_paper_units)
from tether_ocp.params import CALIBRATED_VALUES
from tether_ocp.plotting import Curve, Panel, eigenvalue_map, time_histories
from tether_ocp.studies import Progress, Summary, main

NAME = "paper_table2"
FAITHFUL = "faithful (Table 1, USSA76, cos(phi) in Eq. 5)"
TETHER_DEFAULT = "the toolbox's default tether: 1 kg/km lumped, half on the vehicle, with cross-flow drag"
TETHER_NO_DRAG = "the same massive tether without its drag (tether_drag=False)"
PAPER_NAMES = ("phi", "theta", "eps", "Phi", "Theta", "Psi", "v1", "v2", "v3", "p", "q", "r")
ZOOM_S, ZOOM_DT = 120.0, 0.25  # s: the finely sampled first two minutes of the pitch panels' insets (the calibrated pitch period is 63 s)
#: Units of the summary's values whose keys do not name them ("<key>": every key of that dict; [] every element of a list).
UNITS = {
    "A": "the paper's units: eps in km, v in km/s, angles rad, rates rad/s, time s (A_ij in [row]/s per [column])",
    "B_aero": "the paper's units as A, per rad of deflection",
    "eigenvalues[].re, eigenvalues[].im": "1/s and rad/s", "eigenvalue_comparison[].re, .im, .paper_re, .paper_im": "1/s and rad/s",
    "eigenvalue_comparison[].rel_diff_re, .rel_diff_im": "1 (relative to the paper)", "residuals_vs_paper.<key>": "1 (relative)",
    "controllability.<control>.measures[].pbh": "1 (PBH measure)", "paper.A": "as A", "paper.typos.<entry>": "as A",
    "A_comparison[].paper, .faithful, .calibrated": "as A", "calibration.parameters.rho0_kg_m3": "kg/m^3",
    "calibration.parameters.H_m, .h0_m": "m", "calibration.parameters.Cm_alpha": "1/rad", "calibration.residual, .residuals.<key>": "1 (relative)",
    "alternatives.<case>.q_dot_Theta": "1/s^2", "alternatives.<case>.q_dot_q": "1/s", "alternatives.<case>.<mode>": "1/s and rad/s",
    "linear_vs_nonlinear.<preset>.orbits": "orbits", "linear_vs_nonlinear.<preset>.max_difference_relative_to_excursion.<state>": "1 (ratio)",
    "alternatives_density_ussa": "kg/m^3", "alternatives_scale_height_ussa": "m", "faithful_rms": "1 (RMS of relative residuals)",
    "config.orbits": "orbits", "config.dt_output": "s",
}


@dataclass(frozen=True)
class Config:
    orbits: float = 2.0  # length of the linear-vs-nonlinear runs
    dt_output: float = 5.0
    fit: bool = True  # re-run the calibration fit (else use the preset's stored values)


QUICK = Config(orbits=0.1, dt_output=10.0, fit=False)


def run(cfg: Config = Config()) -> Summary:
    started = time.perf_counter()
    prog = Progress(NAME, 4)
    # --- the faithful preset: equilibrium, exact A and B, modes
    prog.step("faithful Table 1 preset: equilibrium, exact A and B, modes")
    faithful = paper_1994()
    m_f, eq_f, lin_f, modes_f, ctrl_f = analyse(faithful)
    # --- the calibrated preset (and, in the full run, the fit that made it)
    prog.step("calibration fit to Table 2" if cfg.fit else "calibrated preset (stored fit)")
    fit_info = calibration_fit(faithful, cfg.fit)
    faithful_res = table2_residuals(faithful)[0]
    m_c, eq_c, lin_c, modes_c, ctrl_c = analyse(paper_1994_calibrated())
    # --- both against Table 2: entries, equilibrium, eigenvalues
    A_f, B_f = to_paper_units(lin_f)
    A_c, _ = to_paper_units(lin_c)
    rep_f, rep_c = equilibrium_report(m_f, eq_f), equilibrium_report(m_c, eq_c)
    comp = a_comparison(A_f, A_c, rep_f["dynamic_pressure_Pa"] / 14.8, rep_c["dynamic_pressure_Pa"] / 14.8)
    modes_cmp_f, extra_f = mode_comparison(modes_f)
    modes_cmp_c, _ = mode_comparison(modes_c)
    # --- the readings not chosen, and the linear model against the nonlinear one
    prog.step("alternative readings of the paper")
    alts = alternatives(faithful)
    prog.step(f"linear vs nonlinear uncontrolled runs, {cfg.orbits} orbits, both presets")
    histories = {"faithful": linear_vs_nonlinear(m_f, eq_f, lin_f, cfg), "calibrated": linear_vs_nonlinear(m_c, eq_c, lin_c, cfg)}
    atm, h0 = faithful.atmosphere, paper_equilibrium_altitude()
    record = {
        "equilibrium": rep_f,
        "A": A_f,
        "B_aero": B_f,
        "state_order": list(m_f.state_names),
        "units": UNITS,
        "eigenvalues": eigen_report(modes_f),
        "eigenvalue_comparison": modes_cmp_f,
        "eigenvalues_not_printed_in_paper": extra_f,
        "residuals_vs_paper": faithful_res,
        "controllability": {k: {"weak_modes": c.weak, "measures": [{"mode": lbl, "re": ev.real, "im": ev.imag, "pbh": mu} for lbl, ev, mu in c.measures]}
                            for k, c in ctrl_f.items()},
        "paper": {"A": TABLE2_A, "eigenvalues": [{"re": z.real, "im": z.imag} for z in TABLE2_EIGENVALUES],
                  "equilibrium": PAPER_EQUILIBRIUM_KM, "typos": {f"{PAPER_NAMES[i]}_dot/{PAPER_NAMES[j]}": {"printed": a, "probable": b}
                                                             for (i, j), (a, b) in TABLE2_TYPOS.items()}},
        "calibration": {**fit_info, "preset": "paper_1994_calibrated()", "preset_values": CALIBRATED_VALUES,
                        "equilibrium": rep_c, "A": A_c, "eigenvalues": eigen_report(modes_c), "eigenvalue_comparison": modes_cmp_c,
                        "controllability": {k: {"weak_modes": c.weak} for k, c in ctrl_c.items()}},
        "A_comparison": comp,
        "alternatives": alts,
        "linear_vs_nonlinear": {k: {"orbits": cfg.orbits, "max_difference_relative_to_excursion": h["max_rel_diff"]} for k, h in histories.items()},
        "alternatives_density_ussa": float(atm.density(h0)),
        "alternatives_scale_height_ussa": float(1e3 / np.log(atm.density(h0 - 500) / atm.density(h0 + 500))),
        "faithful_rms": rms(faithful_res),
        "config": asdict(cfg),
    }
    return Summary(NAME, record, histories, started=started)



def analyse(params):
    model = build_model(params, 1, "aero", tether_mass="none")  # Table 2's tether: massless, drag-free
    eq = find_equilibrium(model)
    lin = linearize(model, eq)
    modes = modal_analysis(lin)
    thrust = build_model(params, 1, "thrust", tether_mass="none")
    lin_t = linearize(thrust, find_equilibrium(thrust))
    ctrl = {"aero": controllability(lin), "thrust": controllability(lin_t)}
    return model, eq, lin, modes, ctrl


def mode_comparison(modes):
    rows = []
    for i, m in match_modes(modes):
        lp, lo = TABLE2_EIGENVALUES[i], m.eigenvalue
        rows.append({"paper_index": i + 1, "mode": m.label, "paper_re": lp.real, "paper_im": lp.imag, "re": lo.real, "im": lo.imag,
                     "rel_diff_re": (lo.real - lp.real) / abs(lp.real), "rel_diff_im": (lo.imag - lp.imag) / abs(lp.imag) if lp.imag else 0.0})
    matched = {id(m) for _, m in match_modes(modes)}
    unmatched = [{"mode": m.label, "re": m.eigenvalue.real, "im": m.eigenvalue.imag} for m in modes if id(m) not in matched]
    return rows, unmatched


def explain_entry(i: int, j: int, qbar_ratio: float) -> str:
    """Why entry (i, j) of our A differs from Table 2 by more than the printed precision."""
    ri, cj = PAPER_NAMES[i], PAPER_NAMES[j]
    if (i, j) in TABLE2_TYPOS:
        printed, probable = TABLE2_TYPOS[(i, j)]
        return (f"printed {printed}, very likely a slip for {probable}: N_p/N_r = C_np/C_nr = 0.2/1.4, and Table 2's own "
                f"r-column entry -0.157 then gives -0.022")
    if ri == "q" and cj in ("Theta", "v3", "v1", "theta"):
        return ("pitch stiffness: Table 2's q_dot/Theta = -0.010 implies M_alpha/Iyy 12x smaller than Table 1's "
                "Cm_alpha = -0.5 gives (-0.12); the alpha-dependent entries (v1, v3, theta columns act through alpha) shrink with it")
    if ri in ("p", "q", "r"):
        return (f"proportional to the dynamic pressure: ours is {qbar_ratio:.3f} x the 14.8 Pa that Table 2's roll and yaw rows "
                "imply (C_lp, C_nr entries), i.e. the atmosphere's density at the vehicle")
    return "UNEXPLAINED"


def a_comparison(A_f, A_c, qbar_ratio_f: float, qbar_ratio_c: float) -> list[dict]:
    """Table 2's A entry by entry against the faithful and calibrated A, each difference with its explanation."""
    rows, tol = [], 0.5e-3 + 1e-12
    for i in range(12):
        for j in range(12):
            if TABLE2_A[i, j] == 0 and abs(A_f[i, j]) < 0.5e-3 and abs(A_c[i, j]) < 0.5e-3:
                continue
            paper = TABLE2_A[i, j]
            f_differs, c_differs = bool(abs(A_f[i, j] - paper) > tol), bool(abs(A_c[i, j] - paper) > tol)
            rows.append({"row": PAPER_NAMES[i] + "_dot", "col": PAPER_NAMES[j], "i": i, "j": j, "paper": paper,
                         "faithful": A_f[i, j], "calibrated": A_c[i, j], "faithful_differs": f_differs, "calibrated_differs": c_differs,
                         "explanation_faithful": explain_entry(i, j, qbar_ratio_f) if f_differs else "",
                         "explanation_calibrated": explain_entry(i, j, qbar_ratio_c) if c_differs else ""})
    return rows


def calibration_fit(faithful, fit: bool) -> dict:
    """The least-squares fit to Table 2 (or, with `fit` False, the stored preset values and their residuals)."""
    if fit:
        res = fit_table2(faithful)
        return {"parameters": res.parameters, "residual": res.residual, "residuals": res.residuals, "success": res.success,
                "message": res.message, "evaluations": res.evaluations}
    res = table2_residuals(paper_1994_calibrated())[0]
    return {"parameters": {**CALIBRATED_VALUES, "h0_m": paper_equilibrium_altitude()}, "residual": rms(res),
            "residuals": res, "success": True, "message": "stored preset values (fit not re-run in this configuration)", "evaluations": 0}


def rms(residuals: dict) -> float:
    return float(np.sqrt(np.mean(np.square(list(residuals.values())))))


def linear_vs_nonlinear(m, eq, lin, cfg: Config) -> dict:
    """The paper's uncontrolled motion on the nonlinear and the linear model, and their largest difference per state."""
    x0 = paper_perturbed_state(m, eq.x)
    t = np.arange(0.0, cfg.orbits * m.params.orbit.period + 1e-9, cfg.dt_output)
    tr = simulate(m, x0, t[-1], t_eval=t)
    xl = simulate_linear(lin, x0 - eq.x, t).x
    exc = np.max(np.abs(tr.x - eq.x), axis=0)
    t_zoom = np.arange(0.0, ZOOM_S + 1e-9, ZOOM_DT)  # for the figures only: the ~18 s pitch period is shorter than dt_output
    zoom = dict(t=t_zoom, x=simulate(m, x0, ZOOM_S, t_eval=t_zoom).x, x_lin=simulate_linear(lin, x0 - eq.x, t_zoom).x)
    return dict(t=t, x=tr.x, x_lin=xl, period=m.params.orbit.period, model=m, zoom=zoom,
                max_rel_diff={m.state_names[i]: float(np.max(np.abs(xl[:, i] - tr.x[:, i])) / exc[i]) for i in range(m.nx)})


def alternatives(base):
    """Numbers for the readings we did not choose (see DESIGN.md), as pitch and tether-mode eigenvalues."""
    out = {}
    cases = {
        FAITHFUL: (base, {}),
        "Eq. 5 as printed (cos(theta)) [kinematically wrong]": (base, {"theta_kinematics": "paper_eq5"}),
        "pitch arm c instead of c/2 (Cm x 2)": (replace(base, aero=replace(base.aero, Cm_alpha=2 * base.aero.Cm_alpha, Cm_q=2 * base.aero.Cm_q)), {}),
        "Cm_alpha fitted only (USSA76 kept)": (replace(base, aero=replace(base.aero, Cm_alpha=CALIBRATED_VALUES["Cm_alpha"])), {}),
        TETHER_DEFAULT: (base, {"tether_mass": "lumped"}),
        TETHER_NO_DRAG: (base, {"tether_mass": "lumped", "tether_drag": False}),
    }
    for name, (p, kw) in cases.items():
        m = build_model(p, 1, "aero", **{"tether_mass": "none", **kw})  # the paper's massless, drag-free tether unless the case says
        eq = find_equilibrium(m)
        lin = linearize(m, eq)
        A, _ = to_paper_units(lin)
        eqr = equilibrium_report(m, eq)
        res = {"equilibrium_success": eq.success, "x_km": eqr["x_km"], "q_dot_Theta": A[10, 4], "q_dot_q": A[10, 10],
               "theta1_deg": eqr["theta1_deg"], "tether_mass": m.tether_mass, "tether_drag": m.tether_drag}
        for i, mode in match_modes(modal_analysis(lin)):
            res[f"#{i + 1} {mode.label}"] = {"re": mode.eigenvalue.real, "im": mode.eigenvalue.imag}
        out[name] = res
    return out


def tables(summary: Summary) -> dict[str, str]:
    return {"table2.md": table_markdown(summary.record)}


def table_markdown(s: dict) -> str:
    f, c, p = s["equilibrium"], s["calibration"]["equilibrium"], s["paper"]["equilibrium"]
    L = ["# Table 2 of No & Cochran (1994), reproduced", "",
         "Faithful = Table 1 read as printed, US Standard Atmosphere 1976, still air, Eq. 5 with cos(phi), the paper's "
         "massless, drag-free tether (`tether_mass=\"none\"`). "
         "Calibrated = `paper_1994_calibrated()`: the same with an exponential atmosphere and Cm_alpha fitted to Table 2. "
         "Units as in Table 2: eps in km, v in km/s, angles in rad, rates in rad/s.", "",
         "## Equilibrium", "", "| quantity | paper | faithful | calibrated |", "|---|---|---|---|",
         f"| x (km) | {p['x_km']} | {f['x_km']:.3f} | {c['x_km']:.3f} |",
         f"| z (km) | {p['z_km']} | {f['z_km']:.3f} | {c['z_km']:.3f} |",
         f"| theta_1 (deg) | {np.degrees(np.arctan2(-p['x_km'], -p['z_km'])):.3f} | {f['theta1_deg']:.3f} | {c['theta1_deg']:.3f} |",
         f"| stretch (km) | {np.hypot(p['x_km'], p['z_km']) - 100:.3f} | {f['stretch_km']:.4f} | {c['stretch_km']:.4f} |",
         f"| tension (N) | - | {f['tension_N']:.2f} | {c['tension_N']:.2f} |",
         f"| altitude (km) | {paper_equilibrium_altitude() / 1e3:.3f} | {f['altitude_km']:.3f} | {c['altitude_km']:.3f} |",
         f"| density (kg/m^3) | - | {f['density_kg_m3']:.4e} | {c['density_kg_m3']:.4e} |",
         f"| dynamic pressure (Pa) | ~14.8 (implied by Table 2's C_lp, C_nr entries) | {f['dynamic_pressure_Pa']:.3f} | {c['dynamic_pressure_Pa']:.3f} |",
         f"| pitch Theta (rad) | tan = -0.004 (Table 2, Phi_dot/r) | {f['pitch_rad']:.5f} | {c['pitch_rad']:.5f} |", "",
         f"The faithful equilibrium trails {100 * (1 - f['x_km'] / p['x_km']):.1f} % less far than the paper's (x = {f['x_km']:.2f} "
         f"vs {p['x_km']} km) because USSA76's density at {f['altitude_km']:.1f} km gives a drag about 5 % lower than the paper's "
         "atmosphere did; the stretch, set by the gravity-gradient tension, matches to 0.1 %.", "",
         "## Eigenvalues, mode by mode", "", "| # | mode | paper | faithful | rel. diff (re, im) | calibrated | rel. diff (re, im) |",
         "|---|---|---|---|---|---|---|"]
    for rf, rc in zip(s["eigenvalue_comparison"], s["calibration"]["eigenvalue_comparison"]):
        L.append(f"| {rf['paper_index']} | {rf['mode']} | {rf['paper_re']:.4e} {rf['paper_im']:+.4e}i | {rf['re']:.4e} {rf['im']:+.4e}i | "
                 f"{rf['rel_diff_re']:+.3f}, {rf['rel_diff_im']:+.4f} | {rc['re']:.4e} {rc['im']:+.4e}i | {rc['rel_diff_re']:+.3f}, {rc['rel_diff_im']:+.4f} |")
    for e in s["eigenvalues_not_printed_in_paper"]:
        L.append(f"| - | {e['mode']} | (not in the OCR'd text) | {e['re']:.4e} {e['im']:+.4e}i | | | |")
    L += ["", "The paper prints eigenvalues to five digits. Differences above that precision, faithful preset:",
          "- tether modes (out-of-plane, in-plane, longitudinal): within 1-5 % in the real parts and 0.01-1 % in the "
          "frequencies; the real parts are set by drag and its altitude gradient, i.e. by the atmosphere, which the paper does not specify.",
          "- lateral roll-yaw pair and real root: scale with the dynamic pressure (ours 4.5 % lower, see above).",
          "- pitch: frequency 0.347 rad/s vs the paper's 0.100 rad/s, a factor 3.5 = sqrt(12): Table 2's pitch row uses a "
          "pitch stiffness 12x smaller than Table 1's Cm_alpha = -0.5 (see the A comparison); its damping (-0.0121 vs -0.0127) "
          "matches, so Iyy, q_bar and Cm_q agree with Table 1.",
          "- calibrated: the fit leaves 1-7 % in the lateral real parts and 1 % in x: one density cannot match both the "
          "trailing distance and the lateral damping exactly, and the lateral real root depends on Table 1 derivatives we did not fit.", "",
          "## A matrix, entry by entry", "",
          "Entries nonzero in the paper or in either of ours (|a| >= 0.0005); 'differs' means beyond the printed precision (0.0005).", "",
          "| row | column | paper | faithful | calibrated | rel. diff (faithful) | why (faithful) | why (calibrated) |", "|---|---|---|---|---|---|---|---|"]
    for r in s["A_comparison"]:
        rel = (r["faithful"] - r["paper"]) / abs(r["paper"]) if r["paper"] else float("inf")
        L.append(f"| {r['row']} | {r['col']} | {r['paper']:g} | {r['faithful']:.4f} | {r['calibrated']:.4f} | {rel:+.3f} | "
                 f"{r['explanation_faithful'] or 'agrees'} | {r['explanation_calibrated'] or 'agrees'} |")
    cal = s["calibration"]
    pr = cal["parameters"]
    L += ["", "## Calibration", "",
          "Fitted by nonlinear least squares (`tether_ocp.calibration.fit_table2`, scipy TRF) to the paper's equilibrium (x, z) and "
          "the real and imaginary parts of its eleven printed eigenvalues (13 relative residuals, 3 unknowns):", "",
          "| input | Table 1 / USSA76 | fitted |", "|---|---|---|",
          f"| density at h0 = {pr['h0_m'] / 1e3:.3f} km (kg/m^3) | {s['alternatives_density_ussa']:.4e} | {pr['rho0_kg_m3']:.4e} |",
          f"| scale height H at h0 (km) | {s['alternatives_scale_height_ussa'] / 1e3:.3f} | {pr['H_m'] / 1e3:.3f} |",
          f"| Cm_alpha (1/rad) | -0.5 | {pr['Cm_alpha']:.4f} |", "",
          f"Fit residual (RMS of the relative residuals): {cal['residual']:.4f} (faithful preset: {s['faithful_rms']:.4f}). "
          f"{cal['message']}", "",
          "The fitted density is 13 % above USSA76 at that altitude, well within the spread of real upper-atmosphere density "
          "with solar activity, so the paper's atmosphere was most likely a different model (or an exponential one). "
          "The Cm_alpha is not a plausible physical reading of Table 1 (no factor of 12 arises from c versus c/2 or from units); "
          "it is what Table 2's pitch row says the authors computed with. Scaling Iyy by 12 instead would also lower the pitch "
          "frequency, but it would break the q_dot/q entry, which matches Table 1 as printed, and Iyy = 1060 kg m^2 with "
          "Ixx = 17.4 and Izz = 97.5 is not a rigid body (it violates the triangle inequality; `VehicleParams` refuses it). "
          "Doubling the pitch arm (c instead of c/2) moves the frequency the wrong way (numbers below).", "",
          "## Alternatives (numbers for the readings not chosen)", ""]
    for name, a in s["alternatives"].items():
        modes = "; ".join(f"{k}: {v['re']:.3e}{v['im']:+.3e}i" for k, v in a.items() if isinstance(v, dict))
        L.append(f"- **{name}**: x = {a['x_km']:.3f} km, theta_1 = {a['theta1_deg']:.3f} deg, q_dot/Theta = {a['q_dot_Theta']:.4f}, q_dot/q = {a['q_dot_q']:.4f}; {modes}")
    alt = s["alternatives"]
    key_f, key_5 = FAITHFUL, "Eq. 5 as printed (cos(theta)) [kinematically wrong]"
    w_f, w_5 = alt[key_f]["#6 in-plane libration"]["im"], alt[key_5]["#6 in-plane libration"]["im"]
    L += ["", f"Eq. 5 as printed (cos(theta)) moves the in-plane libration frequency from {w_f:.4e} to {w_5:.4e} rad/s "
          f"({100 * (w_5 / w_f - 1):+.1f} %; the paper's {TABLE2_EIGENVALUES[5].imag:.4e} lies between) and leaves the out-of-plane one "
          "unchanged (phi = 0 at the equilibrium). It is kinematically inconsistent with phi_dot = -v2/(sigma + eps) and the "
          "segment frame (the angle it integrates is not the one whose rate v1 describes), so it stays a reported alternative only.", "",
          *tether_paragraph(alt), ""]
    return "\n".join(L)


def _by_label(alt: dict, label: str) -> complex:
    """The eigenvalue of the mode labelled `label` in one alternative (its Table 2 index may differ between cases)."""
    v = next(v for k, v in alt.items() if isinstance(v, dict) and k.split(" ", 1)[1] == label)
    return complex(v["re"], v["im"])


def tether_paragraph(alt: dict) -> list[str]:
    """How the equilibrium and Table 2's roots move when the n = 1 tether gets its mass, then its drag."""
    if TETHER_DEFAULT not in alt:
        return []
    f, d, nd = alt[FAITHFUL], alt[TETHER_DEFAULT], alt[TETHER_NO_DRAG]
    rows = [f"| {lbl} | {_by_label(f, lbl):.4e} | {_by_label(nd, lbl):.4e} | {_by_label(d, lbl):.4e} |"
            for lbl in ("in-plane libration", "out-of-plane libration", "tether longitudinal", "pitch")]
    return ["## The tether's mass and drag (n = 1)", "",
            "Table 2 is the paper's massless, drag-free tether (`tether_mass=\"none\"`). The toolbox's default tether "
            "(`build_model`'s default at every n) has 1 kg/km lumped at the nodes, at n = 1 half of it (50 kg) with the "
            "cross-flow drag of its 50 km on the vehicle:", "",
            "| | massless, drag-free (Table 2's) | massive, no drag | massive with drag (default) |", "|---|---|---|---|",
            f"| theta_1 (deg) | {f['theta1_deg']:.3f} | {nd['theta1_deg']:.3f} | {d['theta1_deg']:.3f} |",
            f"| x (km) | {f['x_km']:.3f} | {nd['x_km']:.3f} | {d['x_km']:.3f} |", *rows, "",
            f"The drag, not the mass, moves the equilibrium (theta_1 {f['theta1_deg']:.2f} -> {nd['theta1_deg']:.2f} deg with the mass "
            f"alone, {d['theta1_deg']:.2f} deg with its drag): at n = 1 the drag of the lower half of the tether acts at the vehicle's "
            "density, the highest along it, so one segment overstates it; the tether_convergence study (its n = 1 row is this case) "
            "shows the vehicle's trailing distance converging as n grows. Eigenvalues in 1/s and rad/s."]


def figures(summary: Summary):
    s, histories = summary.record, summary.data
    f_ev = [complex(e["re"], e["im"]) for e in s["eigenvalues"]]
    c_ev = [complex(e["re"], e["im"]) for e in s["calibration"]["eigenvalues"]]
    p_ev = list(TABLE2_EIGENVALUES)
    both = lambda v: np.concatenate([v, np.conj(v)])  # noqa: E731
    labels = {(e["re"], e["im"]): e["mode"] for e in s["eigenvalues"] if abs(complex(e["re"], e["im"])) < 0.03}
    yield "eigenvalues.png", eigenvalue_map([("faithful (Table 1, USSA76)", both(f_ev), "o"), ("calibrated preset", both(c_ev), "s"),
                                             ("paper, Table 2", both(p_ev), "x")],
                                            "Eigenvalues of A, n = 1: faithful Table 1 vs calibrated vs the paper's Table 2", labels)
    for key, h in histories.items():
        m, t, x, xl, z = h["model"], h["t"] / h["period"], h["x"], h["x_lin"], h["zoom"]

        def pair(i, fn, t=t, x=x, xl=xl):
            return [Curve(t, fn(x[:, i]), "nonlinear"), Curve(t, fn(xl[:, i]), "linear (exact A)", "--")]

        deg, km, pitch = np.degrees, (lambda v: v / 1e3), m.idx_euler.start + 1
        yield f"uncontrolled_{key}.png", time_histories(
            [Panel(pair(m.idx_theta(1), deg), r"$\theta_1$ [deg]", "in-plane angle"), Panel(pair(m.idx_eps(1), km), r"$\varepsilon_1$ [km]", "tether stretch"),
             Panel(pair(m.idx_phi(1), deg), r"$\phi_1$ [deg]", "out-of-plane angle"),
             Panel(pair(pitch, deg), r"$\Theta$ [deg]", f"pitch (inset: the first {ZOOM_S:g} s, sampled every {ZOOM_DT:g} s)",
                   inset=pair(pitch, deg, z["t"], z["x"], z["x_lin"]))],
            f"Uncontrolled motion after the paper's impulses, {key} preset: linear vs nonlinear (cf. Figs. 3-5)", ncols=2, width=12)


if __name__ == "__main__":
    main(NAME, run, Config(), QUICK, figures=figures, tables=tables)
