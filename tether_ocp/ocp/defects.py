"""How well the OCP sees the dynamics it commands: the one-interval defect of a plan against the simulator.

In: the model, the :class:`~tether_ocp.ocp.spec.OCPSpec` and the :class:`~tether_ocp.ocp.spec.OCPResult`
of a solve. Out: per state name, the worst one-interval defect as a share of that state's excursion over
the plan. Each interval is integrated accurately (:func:`tether_ocp.simulation.simulate`, CVODES at a tight
tolerance) from the plan's own node x_k under the plan's own control law on that interval (u_k held, or
with an inner gain the feedback u = u_eq − K (x − x_eq) + c_k, simulated as the
:class:`~tether_ocp.feedback.StateFeedback` with operating input u_eq + c_k; with the linear hold the
correction interpolated between c_k and c_{k+1}, a :class:`~tether_ocp.feedback.TimeVaryingFeedback`
on the interval), and compared with the
plan's next node x_{k+1}. A defect of 1 % means the OCP's discretization moves that state by 1 % of its
whole excursion more or less than the model does in one interval. :func:`refine_substeps` re-solves a plan
whose defects exceed a tolerance with twice the integrator's substeps, from its own nodes, until they do not.
"""

from __future__ import annotations

import numbers
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from ..errors import ParameterError
from ..feedback import StateFeedback, TimeVaryingFeedback
from ..model import TetherModel
from ..simulation import simulate
from ..validation import as_float
from .solve import solve_ocp
from .spec import OCPResult, OCPSpec

__all__ = ["interval_defects", "refine_substeps", "Refinement"]


def interval_defects(model: TetherModel, spec: OCPSpec, result: OCPResult, *, rtol: float = 1e-10,
                     relative: bool = True) -> dict[str, float]:
    """The worst one-interval defect of each state, as a share of its excursion over the plan.

    defect_i = max_k |x_sim,i(t_{k+1}; x_k, law_k) − x_{k+1,i}| / (max_k x_k,i − min_k x_k,i), where x_sim is
    the simulator's solution over one interval from the plan's node x_k under the plan's control law on
    that interval (see the module docstring).

    Parameters
    ----------
    model : TetherModel
        The nonlinear model the plan was made for (time-invariant: each interval is simulated from t = 0).
    spec : OCPSpec
        The problem the plan solves (``t_f``, ``N``).
    result : OCPResult
        The plan: its node states, controls (or corrections and inner gain).
    rtol : float
        CVODES relative tolerance of the replay (dimensionless), in (0, 1e-6].
    relative : bool
        True: the defect as a share of the excursion (dimensionless); False: the absolute defect (SI units
        of each state).

    Returns
    -------
    dict of str -> float
        State name -> worst defect over the intervals; NaN for every state if an interval's simulation fails.
    """
    if not isinstance(model, TetherModel):
        raise ParameterError(f"`model` must be a TetherModel (the simulator's model); got {type(model).__name__}.")
    if model.time_varying:
        raise ParameterError("`model` must be time-invariant for `interval_defects` (each interval is simulated from t = 0).")
    if not isinstance(result, OCPResult) or not isinstance(spec, OCPSpec):
        raise ParameterError(f"`spec` and `result` must be an OCPSpec and its OCPResult; got {type(spec).__name__} and "
                             f"{type(result).__name__}.")
    rtol = as_float("rtol", rtol, positive=True)
    if rtol > 1e-6:
        raise ParameterError(f"`rtol` must be in (0, 1e-6] (an accurate replay); got {rtol!r}.")
    N, nx = spec.N, model.nx
    if result.x.shape != (N + 1, nx):
        raise ParameterError(f"`result.x` must have shape ({N + 1}, {nx}) to fit `spec` and `model`; got {result.x.shape}.")
    h = spec.t_f / N
    worst = np.zeros(nx)
    for k in range(N):
        tr = simulate(model, result.x[k], h, _interval_law(result, k, h), u=result.u[k], t_eval=[0.0, h], rtol=rtol, stop_when=None)
        if not tr.success:
            return {n: float("nan") for n in model.state_names}
        worst = np.maximum(worst, np.abs(tr.x[-1] - result.x[k + 1]))
    if relative:
        span = np.ptp(result.x, axis=0)
        worst = worst / np.where(span > 0, span, np.inf)
    return dict(zip(model.state_names, map(float, worst)))


def _interval_law(result: OCPResult, k: int, h: float):
    """The plan's law on interval k, as the simulator's controller (None: u[k] held)."""
    if result.correction is None:
        return None
    K = result.inner_gain if result.inner_gain is not None else np.zeros((result.u.shape[1], result.x.shape[1]))
    x_eq = result.x_eq if result.x_eq is not None else np.zeros(result.x.shape[1])
    u_eq = result.u_eq if result.inner_gain is not None else np.zeros(result.u.shape[1])
    c = result.correction
    if result.control_hold == "linear":
        return TimeVaryingFeedback(np.array([0.0, h]), np.stack([K, K]), c[k:k + 2], x_eq, u_eq)
    return StateFeedback(K, x_eq, u_eq + c[k])


class Refinement(NamedTuple):
    """What :func:`refine_substeps` ends with: the last spec solved, its result, its defects and each re-solve."""

    spec: OCPSpec
    result: OCPResult
    defects: dict
    history: list


def refine_substeps(model: TetherModel, spec: OCPSpec, result: OCPResult, max_defect, *, max_substeps: int = 8,
                    rtol: float = 1e-10) -> Refinement:
    """Re-solve until the plan resolves what it commands: double the substeps while a defect exceeds its tolerance.

    While ``result`` succeeded and some state's one-interval defect (:func:`interval_defects`, share of the
    excursion) exceeds `max_defect`, `spec` is solved again with ``OCPOptions.substeps`` doubled, warm-started
    from the plan's own nodes and controls, up to `max_substeps`. A re-solve that fails ends the loop with
    that (failed) result.

    Parameters
    ----------
    model : TetherModel
        The nonlinear model (time-invariant), as for :func:`interval_defects`.
    spec : OCPSpec
        The problem `result` solves.
    result : OCPResult
        Its plan.
    max_defect : float or dict of str -> float
        The largest defect allowed (share of the excursion, dimensionless, positive): one for every state,
        or per state name (states not named are not checked).
    max_substeps : int
        The most substeps per interval tried (at least ``spec.options.substeps``).
    rtol : float
        CVODES relative tolerance of the replays (dimensionless), in (0, 1e-6].

    Returns
    -------
    Refinement
        ``(spec, result, defects, history)``: the last spec solved, its result, its defects (those of the
        last successful plan) and one dict per re-solve (substeps, the defects before it, status,
        iterations, solve time in s).
    """
    if not isinstance(spec, OCPSpec) or not isinstance(result, OCPResult):
        raise ParameterError(f"`spec` and `result` must be an OCPSpec and its OCPResult; got {type(spec).__name__} and "
                             f"{type(result).__name__}.")
    names = list(getattr(model, "state_names", ()))
    limit = max_defect if isinstance(max_defect, dict) else {n: max_defect for n in names}
    bad = {k: v for k, v in limit.items() if k not in names or not (isinstance(v, (int, float)) and v > 0)}
    if bad:
        raise ParameterError(f"`max_defect` must be a positive share, for the model's state names; got {bad!r}.")
    if isinstance(max_substeps, bool) or not isinstance(max_substeps, numbers.Integral) or max_substeps < spec.options.substeps:
        raise ParameterError(f"`max_substeps` must be an int >= spec.options.substeps ({spec.options.substeps}); got {max_substeps!r}.")
    d = interval_defects(model, spec, result, rtol=rtol)
    history, max_substeps = [], int(max_substeps)
    while result.success and any(d[k] > v for k, v in limit.items()) and 2 * spec.options.substeps <= max_substeps:
        spec = replace(spec, options=replace(spec.options, substeps=2 * spec.options.substeps), warm_start=(result.x, result.u[: spec.N]))
        result = solve_ocp(model, spec)
        history.append({"substeps": spec.options.substeps, "defects_before": d, "status": result.status,
                        "iterations": result.iterations, "solve_time_s": result.solve_time})
        d = interval_defects(model, spec, result, rtol=rtol) if result.success else d
    return Refinement(spec, result, d, history)
