"""Comparison with the paper's Table 2 and the fit of the inputs the paper leaves open.

In: a parameter set (Table 1 by default). Out: equilibrium and eigenvalue reports in the paper's
units, a mode-by-mode matching with Table 2, and :func:`fit_table2`, a least-squares fit of

* the atmosphere near the vehicle, as an exponential atmosphere anchored at the paper's
  equilibrium altitude: the density ``rho0`` there and the scale height ``H`` (the paper does not
  say which atmosphere it used), and
* the pitch stiffness ``Cm_alpha``, the one Table 1 entry that Table 2 contradicts (Table 2's
  q_dot row and pitch eigenvalue imply M_alpha / Iyy = -0.010 1/s^2, Table 1's -0.5 gives -0.12),

to the paper's printed equilibrium (x, z) and its eleven printed eigenvalues. The fitted values
feed the named preset :func:`tether_ocp.params.paper_1994_calibrated`; a test re-runs the fit and
checks the preset against it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares, linear_sum_assignment

from .equilibrium import Equilibrium, find_equilibrium
from .linearization import LinearSystem, Mode, linearize, modal_analysis
from .model import TetherModel, build_model
from .paper_data import PAPER_EQUILIBRIUM_KM, TABLE2_EIGENVALUES
from .params import SystemParams, calibrated_params, paper_1994, paper_equilibrium_altitude_m

__all__ = ["equilibrium_report", "eigen_report", "match_modes", "fit_table2", "CalibrationResult", "paper_equilibrium_altitude", "table2_residuals", "calibrated_params"]


def paper_equilibrium_altitude(params: SystemParams | None = None) -> float:
    """Altitude (m) of the paper's printed equilibrium (x = -24.55 km, z = -98.73 km) over the spherical Earth.

    Parameters
    ----------
    params : SystemParams, optional
        Gives the orbit (``paper_1994()`` by default).
    """
    return paper_equilibrium_altitude_m((params or paper_1994()).orbit)


def equilibrium_report(model: TetherModel, eq: Equilibrium) -> dict:
    """The vehicle's equilibrium in the paper's units (km, deg) and SI where the paper gives none.

    Parameters
    ----------
    model : TetherModel
        The model the equilibrium belongs to.
    eq : Equilibrium
        The equilibrium.

    Returns
    -------
    dict
        Position (km), tether angle (deg), stretch (km), tension (N), altitude (km), density
        (kg/m^3), dynamic pressure (Pa), pitch (rad), residual and success.
    """
    out = model.evaluate_outputs(eq.x, eq.u)
    pos = out["positions"][:, 0]
    return {
        "x_km": pos[0] / 1e3,
        "y_km": pos[1] / 1e3,
        "z_km": pos[2] / 1e3,
        "theta1_deg": float(np.degrees(eq.x[model.idx_theta(1)])),
        "stretch_km": float(np.sum(eq.x[model.idx_eps_all]) / 1e3),
        "tension_N": float(out["tensions"][0]),
        "altitude_km": out["altitude"] / 1e3,
        "density_kg_m3": out["density"],
        "dynamic_pressure_Pa": out["dynamic_pressure"],
        "pitch_rad": float(eq.x[model.idx_euler.start + 1]),
        "residual": eq.residual,
        "success": eq.success,
    }


def eigen_report(modes: list[Mode]) -> list[dict]:
    """Each mode as {mode, re, im} (one entry per conjugate pair, im >= 0; 1/s).

    Parameters
    ----------
    modes : list of Mode
        From :func:`~tether_ocp.linearization.modal_analysis`.
    """
    return [{"mode": m.label, "re": m.eigenvalue.real, "im": m.eigenvalue.imag} for m in modes]


def match_modes(modes: list[Mode], paper: np.ndarray = TABLE2_EIGENVALUES) -> list[tuple[int, Mode]]:
    """Pair each printed eigenvalue with one of ours by minimal log-distance (Hungarian assignment).

    Parameters
    ----------
    modes : list of Mode
        Our modes.
    paper : ndarray of complex
        Printed eigenvalues (1/s), Table 2 by default.

    Returns
    -------
    list of (int, Mode)
        (index into `paper`, our mode), in the paper's order.
    """
    cost = np.empty((len(paper), len(modes)))
    for i, lp in enumerate(paper):
        for k, m in enumerate(modes):
            lo = m.eigenvalue
            cost[i, k] = abs(np.log(abs(lo) / abs(lp))) + 3.0 * abs(np.angle(complex(abs(lo.real), abs(lo.imag))) - np.angle(complex(abs(lp.real), abs(lp.imag)))) \
                + (0.0 if np.sign(lo.real) == np.sign(lp.real) else 0.5) + (0.0 if (lo.imag > 0) == (lp.imag > 0) else 5.0)
    rows, cols = linear_sum_assignment(cost)
    return [(int(i), modes[int(k)]) for i, k in sorted(zip(rows, cols))]


@dataclass(frozen=True)
class CalibrationResult:
    """Result of :func:`fit_table2`.

    Attributes
    ----------
    parameters : dict
        ``rho0_kg_m3``, ``h0_m`` (fixed: the paper's equilibrium altitude), ``H_m``, ``Cm_alpha``.
    params : SystemParams
        The calibrated parameter set.
    residual : float
        RMS of the relative residuals (equilibrium x, z; real and imaginary parts of the printed eigenvalues).
    residuals : dict
        Each residual by name.
    success : bool
        The optimizer's success flag.
    message : str
        The optimizer's message.
    evaluations : int
        Residual evaluations used.
    """

    parameters: dict
    params: SystemParams
    residual: float
    residuals: dict
    success: bool
    message: str
    evaluations: int


def table2_residuals(params: SystemParams) -> tuple[dict, TetherModel, Equilibrium, LinearSystem, list[Mode]]:
    """Relative residuals of a parameter set against the paper's equilibrium and printed eigenvalues.

    Parameters
    ----------
    params : SystemParams
        The parameter set; the model is the paper's: n = 1, the massless, drag-free tether
        (``tether_mass="none"``), aerodynamic controls.

    Returns
    -------
    (residuals, model, equilibrium, linear system, modes)
    """
    model = build_model(params, 1, "aero", tether_mass="none")  # Table 2's tether: massless, drag-free
    eq = find_equilibrium(model)
    lin = linearize(model, eq)
    modes = modal_analysis(lin)
    rep = equilibrium_report(model, eq)
    res = {
        "x_km": (rep["x_km"] - PAPER_EQUILIBRIUM_KM["x_km"]) / abs(PAPER_EQUILIBRIUM_KM["x_km"]),
        "z_km": (rep["z_km"] - PAPER_EQUILIBRIUM_KM["z_km"]) / abs(PAPER_EQUILIBRIUM_KM["z_km"]),
    }
    for i, mode in match_modes(modes):
        lp, lo = TABLE2_EIGENVALUES[i], mode.eigenvalue
        res[f"{mode.label} #{i + 1} re"] = (lo.real - lp.real) / abs(lp.real)
        if lp.imag != 0:
            res[f"{mode.label} #{i + 1} im"] = (lo.imag - lp.imag) / abs(lp.imag)
    return res, model, eq, lin, modes


def fit_table2(base: SystemParams | None = None, start: tuple[float, float, float] | None = None) -> CalibrationResult:
    """Fit (rho0, H, Cm_alpha) to Table 2 by nonlinear least squares (scipy ``least_squares``, TRF).

    Parameters
    ----------
    base : SystemParams, optional
        The faithful set to start from (``paper_1994()``).
    start : (rho0, H, Cm_alpha), optional
        Starting point; default: the US Standard Atmosphere 1976 density and local scale height at the
        paper's altitude, and Table 1's Cm_alpha; rho0 (kg/m^3), H (m), Cm_alpha (1/rad).

    Returns
    -------
    CalibrationResult
    """
    base = base or paper_1994()
    h0 = paper_equilibrium_altitude(base)
    if start is None:
        rho = float(base.atmosphere.density(h0))
        H = 1e3 / np.log(float(base.atmosphere.density(h0 - 500.0)) / float(base.atmosphere.density(h0 + 500.0)))
        start = (rho, H, base.aero.Cm_alpha)
    z0 = np.array([np.log(start[0]), np.log(start[1]), start[2]])
    count = [0]

    def fun(z):
        count[0] += 1
        p = calibrated_params(base, float(np.exp(z[0])), float(np.exp(z[1])), float(z[2]), h0)
        try:
            res = table2_residuals(p)[0]
        except Exception:  # noqa: BLE001 - a failed evaluation is a large residual, not a crash
            return np.full(13, 10.0)
        return np.array(list(res.values()))

    sol = least_squares(fun, z0, x_scale=np.array([0.1, 0.1, 0.05]), diff_step=1e-6, xtol=1e-12, ftol=1e-12, gtol=1e-12)
    rho0, H, Cm = float(np.exp(sol.x[0])), float(np.exp(sol.x[1])), float(sol.x[2])
    params = calibrated_params(base, rho0, H, Cm, h0)
    res = table2_residuals(params)[0]
    return CalibrationResult(
        parameters={"rho0_kg_m3": rho0, "h0_m": h0, "H_m": H, "Cm_alpha": Cm},
        params=params,
        residual=float(np.sqrt(np.mean(np.square(list(res.values()))))),
        residuals=res,
        success=bool(sol.success),
        message=str(sol.message),
        evaluations=count[0],
    )
