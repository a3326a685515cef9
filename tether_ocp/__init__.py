"""tether_ocp: optimal control of tethered flight vehicles (No & Cochran, JGCD 1994) with CasADi.

Pipeline: params -> build_model -> find_equilibrium -> linearize -> control laws -> simulate -> studies.
"""

from .atmosphere import ExponentialAtmosphere, USStandardAtmosphere1976
from .equilibrium import Equilibrium, find_equilibrium, initial_guess
from .errors import ControlDesignError, ParameterError, ShapeError, SolverError, TetherOCPError
from .linearization import LinearSystem, Mode, controllability, linearize, modal_analysis, simulate_linear
from .model import OUTPUT_NAMES, TetherModel, build_model
from .params import AeroCoefficients, OrbitParams, SystemParams, TetherParams, VehicleParams, paper_1994, paper_1994_calibrated
from .simulation import ActuatorLimits, StateFeedback, TimeVaryingFeedback, Trajectory, simulate

__version__ = "0.1.0"
from .finite_horizon import FiniteHorizonLQ, PolynomialTrackingLQ, finite_horizon_lq, polynomial_tracking_lq
from .lqr import LQRResult, bryson, lqr
from .ocp import ControlBounds, OCPResult, OCPSpec, TensionBounds, TerminalTarget, TetherSlack, solve_ocp
