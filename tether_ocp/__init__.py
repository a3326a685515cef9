"""tether_ocp: optimal control of tethered flight vehicles (No & Cochran, JGCD 1994) with CasADi.

Pipeline (ARCHITECTURE.md): params -> build_model -> find_equilibrium -> linearize -> control laws
(lqr, finite_horizon_lq, solve_ocp, LinearMPC) -> simulate -> Trajectory -> studies. ``__all__``
is the public API; every name in it is documented (tests/test_api_docs.py).
"""

from ._version import __version__
from .atmosphere import ExponentialAtmosphere, USStandardAtmosphere1976
from .equilibrium import Equilibrium, find_equilibrium, initial_guess
from .errors import ControlDesignError, ParameterError, ShapeError, SolverError, TetherOCPError
from .feedback import ActuatorLimits, SampledController, StateFeedback, TimeVaryingFeedback
from .finite_horizon import FiniteHorizonLQ, PolynomialTrackingLQ, finite_horizon_lq, polynomial_tracking_lq
from .linearization import LinearSystem, Mode, controllability, linearize, modal_analysis, simulate_linear
from .lqr import LQRResult, bryson, lqr
from .model import OUTPUT_NAMES, TetherModel, build_model
from .ocp import AngleOfAttackBounds, ControlBounds, OCPResult, OCPSpec, TensionBounds, TerminalTarget, TetherSlack, interval_defects, solve_ocp
from .params import AeroCoefficients, OrbitParams, SystemParams, TetherParams, VehicleParams, paper_1994, paper_1994_calibrated
from .simulation import simulate
from .trajectory import Trajectory
from .tvlqr import tvlqr

__all__ = [
    "__version__",
    # parameters and environment
    "SystemParams", "VehicleParams", "AeroCoefficients", "TetherParams", "OrbitParams", "paper_1994", "paper_1994_calibrated",
    "USStandardAtmosphere1976", "ExponentialAtmosphere",
    # model, equilibrium, linearization
    "build_model", "TetherModel", "OUTPUT_NAMES", "find_equilibrium", "initial_guess", "Equilibrium",
    "linearize", "LinearSystem", "modal_analysis", "Mode", "controllability", "simulate_linear",
    # control laws
    "lqr", "LQRResult", "bryson", "finite_horizon_lq", "FiniteHorizonLQ", "polynomial_tracking_lq", "PolynomialTrackingLQ",
    "solve_ocp", "OCPSpec", "OCPResult", "ControlBounds", "TetherSlack", "TensionBounds", "TerminalTarget",
    "AngleOfAttackBounds", "interval_defects",
    # feedback, simulation, trajectories
    "SampledController", "ActuatorLimits", "StateFeedback", "TimeVaryingFeedback", "simulate", "Trajectory", "tvlqr",
    # errors
    "TetherOCPError", "ParameterError", "ShapeError", "ControlDesignError", "SolverError",
]
