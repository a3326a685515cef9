"""Constrained optimal control by direct multiple shooting on the nonlinear model (CasADi + Ipopt or fatrop).

In: a :class:`~tether_ocp.model.TetherModel` (or a :class:`~tether_ocp.linearization.LinearSystem`,
for checks against the linear theory) and an :class:`OCPSpec`: horizon, N intervals with
piecewise-constant controls, the quadratic index of Eq. 16/20 on deviations from an operating
point, named constraints that a study switches on and off, and the solver settings
(:class:`OCPOptions`). Out: an :class:`OCPResult` with ``success``, the solver's ``status``,
``message``, iterations, solve time, the trajectory (:attr:`OCPResult.trajectory`), the multipliers per
named constraint and a typed :class:`ConstraintReport` per constraint; ``check()`` raises with the
worst-violated named constraints. A failed solve is a result, never a traceback.

Modules: :mod:`~tether_ocp.ocp.spec` (the types), :mod:`~tether_ocp.ocp.constraints` (the named constraints),
:mod:`~tether_ocp.ocp.integrators` (Gauss and Radau collocation, exponential collocation, RK4 on one interval),
:mod:`~tether_ocp.ocp.inner` (the interval law: inner gain, linear hold), :mod:`~tether_ocp.ocp.transcription`
(the NLP), :mod:`~tether_ocp.ocp.solve` (:func:`solve_ocp`, :func:`integrate_controls`) and
:mod:`~tether_ocp.ocp.defects` (:func:`interval_defects`, :func:`refine_substeps`).

Integrators (``OCPOptions.integrator``; the accuracy of each against the CVODES simulator is checked in
the tests): ``"collocation"`` (default; lifted Gauss–Legendre, every derivative the solver needs is a
derivative of the right-hand side at one point, about 100x cheaper per iteration than RK4),
``"exponential"`` (the linearization integrated exactly by matrix exponentials, so the 18 s pitch mode
is exact in its linear part at 25-50 s steps where collocation is off by 60-470 %) and ``"rk4"``.

Seeing the attitude it commands (issue 12): the vehicle's lightly damped 18 s pitch mode, excited by controls
held for 20 s, is invisible to 20 s collocation steps. ``OCPSpec(inner_gain="lqr")`` pre-stabilises the attitude
inside the OCP's dynamics, u = u_eq − K (x − x_eq) + c with the LQR gain of the linearization (Bryson's weights),
turning the pitch mode into fast, well-damped real modes; the decision variable is the correction c, and
``OCPOptions(control_hold="linear")`` makes it continuous and piecewise linear (a state driven by its rate), so
it does not kick those fast modes at the nodes; ``integrator="radau"`` (Radau IIA, stiffly accurate) then follows
the slow motion at long steps. The recommended setting, used by ``bench/ocp.py``: N = 100 (20 s),
``inner_gain="lqr"``, ``OCPOptions(integrator="radau", degree=3, substeps=2, control_hold="linear")``;
:func:`interval_defects` measures it against the simulator (maneuver 2 at ±20°, slack and
:class:`AngleOfAttackBounds`: attitude ≤ 0.009 %, rates ≤ 0.06 %, tether ≤ 1.4e-5 of their excursions; one
4-point step per interval passes maneuver 1 at ±5° and ±10° but leaves 2.2 % in the rates on maneuver 2).
:class:`ControlBounds` and :class:`AngleOfAttackBounds` then hold at the nodes and the collocation points.

Solvers (``OCPOptions.solver``): ``"ipopt"`` (default, MUMPS sparse LDLᵀ) or ``"fatrop"`` (Vanroye et
al. 2023): the same primal-dual interior point, its Newton systems solved by a Riccati recursion over
the intervals; the variables are ordered stage by stage (x_k, u_k, Z_k) and each interval's
gap-closing rows come first. Both return the same optimum (tested). ``OCPOptions.jit`` compiles the
NLP's functions with the C compiler: measured 2-2.6x faster derivatives at one collocation step per
interval, for a build of 35-160 s.
"""

from ..discretize import phi_functions
from .integrators import _interval, gauss_legendre, rk4_step  # noqa: F401 (_interval: the earlier private name)
from .solve import _stage_guess, integrate_controls, solve_ocp  # noqa: F401
from .constraints import AngleOfAttackBounds
from .defects import Refinement, interval_defects, refine_substeps
from .integrators import radau_iia
from .solve import resolve_inner_gain
from .spec import Constraint, ConstraintReport, ControlBounds, OCPOptions, OCPResult, OCPSpec, TensionBounds, TerminalTarget, TetherSlack
from .transcription import _variable_order  # noqa: F401

__all__ = ["ControlBounds", "TetherSlack", "TensionBounds", "TerminalTarget", "Constraint", "OCPOptions", "OCPSpec", "OCPResult",
           "ConstraintReport", "solve_ocp", "integrate_controls", "gauss_legendre", "rk4_step", "phi_functions",
           "AngleOfAttackBounds", "interval_defects", "radau_iia", "resolve_inner_gain", "refine_substeps", "Refinement"]
