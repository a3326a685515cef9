"""Published values of No & Cochran (JGCD 1994) and the conversion of our results to the paper's units.

In: nothing (the values are transcribed from the OCR'd text in shared/paper/), or a linear system in
SI units. Out: numpy arrays of the printed Table 2, its eigenvalues, the equilibrium and initial
impulses, and :func:`to_paper_units` / :func:`paper_units_scale` (stretches in km, segment
velocities in km/s, as Table 2 prints them).

Table 2 (system matrix and eigenvalues, n = 1, Table 1 data, equatorial circular orbit of
6578 km): the matrix is printed to three decimals, with eps in km and the segment velocities in
km/s (row 1: phi_dot = -v2/L with 1/L = 0.01 per km), in the paper's state order
(phi theta eps Phi Theta Psi v1 v2 v3 p q r). Eleven eigenvalues are printed; the twelfth (a real
root of the lateral motion, by the count of lateral states) is missing from the OCR'd text.

The equilibrium is given in the maneuver section: x = -24.55 km, y = 0, z = -98.73 km in the
local-vertical frame.
"""

from __future__ import annotations

import numpy as np

__all__ = ["TABLE2_A", "TABLE2_EIGENVALUES", "PAPER_EQUILIBRIUM_KM", "TABLE2_PRINTED_DECIMALS", "TABLE2_TYPOS", "PAPER_IMPULSE",
           "paper_perturbed_state", "paper_units_scale", "to_paper_units", "PAPER_UNIT_FACTORS"]

#: Factor from an SI unit to the paper's unit (m -> km, m/s -> km/s); other units are kept.
PAPER_UNIT_FACTORS = {"m": 1e-3, "m/s": 1e-3}

TABLE2_PRINTED_DECIMALS = 3

TABLE2_A = np.array([
    [0, 0, 0, 0, 0, 0, 0, -0.01, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, 0, 0.01, 0, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0],
    [0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, -0.004],
    [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0],
    [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1],
    [0, -0.001, 0, 0, 0, 0, 0, 0, -0.002, 0, 0, 0],
    [0.001, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, 0, 0.002, 0, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, 0.063, 0, -0.008, 0, -0.125, 0, -0.126],
    [0, 0, 0, 0, -0.01, 0, 0, 0, 0.001, 0, -0.025, 0],
    [0, 0, 0, 0, 0, -0.019, 0, 0.002, 0, -0.23, 0, -0.157],
], dtype=float)

#: Entries whose printed value is very likely an OCR or typesetting slip: (row, col) -> (printed, probable).
#: Row 12 (r_dot), column 10 (p): N_p/N_r = C_np/C_nr = 0.2/1.4 gives -0.157 * 0.143 = -0.022, not -0.23.
TABLE2_TYPOS = {(11, 9): (-0.23, -0.023)}

#: Printed eigenvalues (1/s), one per conjugate pair (im >= 0), in the printed order.
TABLE2_EIGENVALUES = np.array([
    -4.1369e-2 + 0.1325j,
    -6.9354e-6 + 2.3943e-3j,
    -1.2707e-2 + 9.9989e-2j,
    -9.4963e-5 + 1.5729e-2j,
    1.6366e-5 + 0j,
    7.4226e-5 + 2.8655e-3j,
])

PAPER_EQUILIBRIUM_KM = {"x_km": -24.55, "y_km": 0.0, "z_km": -98.73}


#: The paper's initial impulses for Figs. 3-11: theta1_dot = phi1_dot = 1e-4 rad/s, q = r = 0.01 rad/s.
PAPER_IMPULSE = {"theta1_dot": 1e-4, "phi1_dot": 1e-4, "q": 0.01, "r": 0.01}


def paper_units_scale(units) -> np.ndarray:
    """Diagonal T with x_paper = T x_SI: stretches m -> km, segment velocities m/s -> km/s, others unchanged.

    Parameters
    ----------
    units : sequence of str
        SI unit of each coordinate (e.g. ``model.state_units`` or ``lin.state_units``).

    Returns
    -------
    ndarray (len(units),)
    """
    return np.array([PAPER_UNIT_FACTORS.get(unit, 1.0) for unit in units])


def to_paper_units(lin) -> tuple[np.ndarray, np.ndarray]:
    """(T A T^-1, T B) of a linear system, with T of :func:`paper_units_scale` (the units of Table 2).

    Parameters
    ----------
    lin : LinearSystem
        A linearization (:func:`tether_ocp.linearize`) carrying ``A``, ``B`` and ``state_units``.

    Returns
    -------
    A, B : ndarray (nx, nx), ndarray (nx, nu)
    """
    T = paper_units_scale(lin.state_units)
    return T[:, None] * lin.A / T[None, :], T[:, None] * lin.B


def paper_perturbed_state(model, x_eq, scale: float = 1.0) -> np.ndarray:
    """`x_eq` with the paper's initial impulses (times `scale`) on segment 1 and the body rates.

    The same as ``model.state(x_eq, theta_1_dot=1e-4 * scale, phi_1_dot=1e-4 * scale,
    q=0.01 * scale, r=0.01 * scale)`` (:meth:`tether_ocp.TetherModel.state`, which turns the angle
    rates into segment velocities by the kinematics).

    Parameters
    ----------
    model : TetherModel
        The model (for its index maps and segment lengths).
    x_eq : array_like (nx,)
        Equilibrium state (SI units).
    scale : float
        Multiplies the impulses (dimensionless; 1 = the paper's).

    Returns
    -------
    ndarray (nx,)
    """
    imp = PAPER_IMPULSE
    return model.state(x_eq, theta_1_dot=scale * imp["theta1_dot"], phi_1_dot=scale * imp["phi1_dot"],
                       q=scale * imp["q"], r=scale * imp["r"])
