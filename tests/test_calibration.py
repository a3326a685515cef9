"""The calibrated preset is earned: a fresh fit to Table 2 reproduces its stored values."""

import numpy as np
import pytest

from tether_ocp import paper_1994, paper_1994_calibrated
from tether_ocp.calibration import fit_table2, paper_equilibrium_altitude, table2_residuals
from tether_ocp.params import CALIBRATED_VALUES, paper_equilibrium_altitude_m


@pytest.fixture(scope="module")
def fit():
    return fit_table2(paper_1994())


def test_fit_reproduces_the_stored_preset(fit):
    assert fit.success, fit.message
    # the preset stores the fit rounded to 5 significant digits
    assert fit.parameters["rho0_kg_m3"] == pytest.approx(CALIBRATED_VALUES["rho0_kg_m3"], rel=2e-4)
    assert fit.parameters["H_m"] == pytest.approx(CALIBRATED_VALUES["H_m"], rel=2e-4)
    assert fit.parameters["Cm_alpha"] == pytest.approx(CALIBRATED_VALUES["Cm_alpha"], rel=2e-4)
    assert fit.parameters["h0_m"] == pytest.approx(paper_equilibrium_altitude_m(), rel=1e-12)
    assert paper_1994_calibrated().atmosphere.h0 == pytest.approx(paper_equilibrium_altitude(), rel=1e-12)


def test_fit_residual_and_improvement(fit):
    faithful = table2_residuals(paper_1994())[0]
    rms_faithful = float(np.sqrt(np.mean(np.square(list(faithful.values())))))
    assert fit.residual < 0.03  # 2.2 % RMS over 13 relative residuals
    assert rms_faithful > 0.5  # dominated by the pitch frequency (factor 3.5)
    # the fitted density is within 20 % of USSA76 at that altitude: a plausible atmosphere, not a wild value
    ussa = paper_1994().atmosphere.density(fit.parameters["h0_m"])
    assert 0.8 < fit.parameters["rho0_kg_m3"] / ussa < 1.2


def test_calibrated_preset_differs_only_where_documented():
    a, b = paper_1994(), paper_1994_calibrated()
    assert a.vehicle == b.vehicle and a.tether == b.tether and a.orbit == b.orbit
    from dataclasses import asdict

    da, db = asdict(a.aero), asdict(b.aero)
    assert {k for k in da if da[k] != db[k]} == {"Cm_alpha"}
