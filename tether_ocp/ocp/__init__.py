"""Constrained optimal control by direct multiple shooting on the nonlinear model (CasADi + Ipopt or fatrop).

In: a :class:`~tether_ocp.model.TetherModel` (or a :class:`~tether_ocp.linearization.LinearSystem`,
for checks against the linear theory) and an :class:`OCPSpec`: horizon, N intervals with
piecewise-constant controls, the quadratic index of Eq. 16/20 on deviations from an operating
point, named constraints that a study switches on and off, and the solver settings
(:class:`OCPOptions`). Out: an :class:`OCPResult` with ``success``, the solver's ``status``,
``message``, iterations, solve time, the trajectory (:attr:`OCPResult.trajectory`), the multipliers per
named constraint and a typed :class:`ConstraintReport` per constraint; ``check()`` raises with the
worst-violated named constraints. A failed solve is a result, never a traceback.

Modules: :mod:`~tether_ocp.ocp.spec` (the types), :mod:`~tether_ocp.ocp.integrators` (collocation,
exponential collocation, RK4 on one interval), :mod:`~tether_ocp.ocp.transcription` (the NLP) and
:mod:`~tether_ocp.ocp.solve` (:func:`solve_ocp`, :func:`integrate_controls`).

Integrators (``OCPOptions.integrator``; the accuracy of each against the CVODES simulator is checked in
the tests): ``"collocation"`` (default; lifted Gauss–Legendre, every derivative the solver needs is a
derivative of the right-hand side at one point, about 100x cheaper per iteration than RK4),
``"exponential"`` (the linearization integrated exactly by matrix exponentials, so the 18 s pitch mode
is exact in its linear part at 25-50 s steps where collocation is off by 60-470 %) and ``"rk4"``.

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
from .spec import Constraint, ConstraintReport, ControlBounds, OCPOptions, OCPResult, OCPSpec, TensionBounds, TerminalTarget, TetherSlack
from .transcription import _variable_order  # noqa: F401

__all__ = ["ControlBounds", "TetherSlack", "TensionBounds", "TerminalTarget", "Constraint", "OCPOptions", "OCPSpec", "OCPResult",
           "ConstraintReport", "solve_ocp", "integrate_controls", "gauss_legendre", "rk4_step", "phi_functions"]
