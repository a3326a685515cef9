"""Equilibria and trims of a built model: solve f(x, u) = 0 by Newton's method with exact Jacobians.

In: a :class:`~tether_ocp.model.TetherModel` and optional constraints (states held at given values,
controls free or fixed). Out: an :class:`Equilibrium` with ``x``, ``u``, ``residual`` (max |f| in SI
units), ``success``, ``status`` and ``message``; a failed solve is a result, never a traceback.

At an equilibrium the segment velocities and body rates vanish, which makes the kinematic rows of
f zero; the unknowns are then the positional states (phi_j, theta_j, eps_j, Phi, Theta, Psi), minus
any held ones, plus the controls when they are free, and the equations are the 3n + 3 dynamic rows.

With held states and free controls the system is usually under-determined (more controls than held
states); the trim returned is then the one closest to the starting point in the metric of typical
sizes (1 rad per tether angle, 0.1 rad per attitude angle, 1 km, 1 rad or 1 N per control, 0.1 N m per
torque), found by Gauss-Newton steps.

Starting guess (documented, no hand-tuning for n = 1..50): a straight tether tilted back by the
angle whose tangent is the vehicle's drag over the gravity-gradient tension, with each segment
stretched by its gravity-gradient tension, ``T_j = 3 n^2 sum_{k<=j} m_k d_k`` (d_k the depth of m_k
below P), and the body aligned with the local-vertical frame. Newton steps are least-squares
(minimum-norm when the system is under-determined) with a backtracking line search on |f|.

A converged root is accepted only when it is physical (else ``success = False``, ``status =
"unphysical"`` and the reasons in ``message``): finite; every segment taut (eps_j > 0, a slack tether
has no equilibrium of this kind); every segment stretched by at most :data:`MAX_STRAIN` = 10 % of its
unstretched length (a real tether breaks long before; a larger stretch means the forces are wrong,
e.g. an atmosphere far outside its range); and, with aerodynamics on, the vehicle's altitude inside
the atmosphere model's ``altitude_range`` when it has one (0–1000 km for the US Standard Atmosphere
1976).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np

from .errors import ParameterError
from .model import TetherModel
from .validation import as_float, as_int, check_choice

__all__ = ["Equilibrium", "find_equilibrium", "initial_guess"]

#: Largest strain eps_j / sigma_j (dimensionless) of a physical equilibrium (see the module docstring).
MAX_STRAIN = 0.10


@dataclass(frozen=True)
class Equilibrium:
    """Result of :func:`find_equilibrium` (SI units).

    Attributes
    ----------
    x : ndarray (nx,)
        State (SI units, rad).
    u : ndarray (nu,)
        Control (rad, or N and N m).
    residual : float
        max |f(x, u)| over all rows, SI units.
    success : bool
        True when converged.
    status : str
        ``"converged"``, ``"max_iterations"``, ``"line_search_failed"``, ``"singular"`` or
        ``"unphysical"`` (a root that is not physical, see the module docstring).
    message : str
        What happened, for people.
    iterations : int
        Newton iterations in all (over the continuation steps).
    held : dict
        The states held fixed (name -> value).
    """

    x: np.ndarray
    u: np.ndarray
    residual: float
    success: bool
    status: str
    message: str
    iterations: int
    held: dict = field(default_factory=dict)


def _newton_step(J: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Solve J d = r: LU when square and well-conditioned, else minimum-norm least squares."""
    if J.shape[0] == J.shape[1]:
        try:
            d = np.linalg.solve(J, r)
            if np.all(np.isfinite(d)):
                return d
        except np.linalg.LinAlgError:
            pass
    return np.linalg.lstsq(J, r, rcond=None)[0]


def initial_guess(model: TetherModel) -> np.ndarray:
    """The documented starting state of :func:`find_equilibrium` (see the module docstring).

    Parameters
    ----------
    model : TetherModel
        The built model.

    Returns
    -------
    ndarray (nx,)
        Tilted, stretched straight tether (rad, m), body aligned, velocities and rates zero.
    """
    _check_model(model)
    p, n = model.params, model.n_segments
    nrate = p.orbit.mean_motion
    L = float(np.sum(model.sigma))
    # vehicle drag at the straight-down configuration, against the gravity-gradient tension
    h = p.orbit.radius - L - p.orbit.earth_radius
    V = nrate * (p.orbit.radius - L)
    drag = 0.5 * float(p.atmosphere.density(h)) * V**2 * p.vehicle.S * p.aero.CD if p.aerodynamics else 0.0
    depth = np.cumsum(model.sigma[::-1])[::-1]  # depth of m_j below P
    tension = 3 * nrate**2 * np.cumsum(model.masses * depth)
    theta0 = float(np.arctan2(drag, tension[-1] if n > 1 else tension[0]))
    x = np.zeros(model.nx)
    for j in range(1, n + 1):
        x[model.idx_theta(j)] = theta0
        x[model.idx_eps(j)] = tension[j - 1] * model.sigma[j - 1] / p.tether.EA
    return x


def find_equilibrium(
    model: TetherModel,
    *,
    held: Mapping[str, float] | None = None,
    controls: str = "fixed",
    u: np.ndarray | None = None,
    x0: np.ndarray | None = None,
    t: float = 0.0,
    tol: float = 1e-10,
    max_iter: int = 60,
    continuation: int = 8,
) -> Equilibrium:
    """Solve for an equilibrium (station keeping) or a trim (held states, free controls).

    Held states are reached by continuation: their values move from the starting state's to the
    requested ones in `continuation` equal steps, each solved from the previous solution, so that a
    trim far from the start stays on the branch connected to it.

    Parameters
    ----------
    model : TetherModel
        The built model.
    held : mapping of state name -> value, optional
        Positional states to hold fixed (e.g. ``{"theta_1": 0.25, "phi_1": 0.02}``), SI units.
    controls : {"fixed", "free"}
        ``"fixed"``: u is held at `u` (zeros by default: aerodynamic trim at zero deflection);
        ``"free"``: u is solved for too (starting from `u`), as needed to hold states off their
        natural equilibrium.
    u : ndarray (nu,), optional
        Fixed control, or the starting control when free (rad, or N and N m).
    x0 : ndarray (nx,), optional
        Starting state; :func:`initial_guess` by default. Velocities and rates are set to zero.
    t : float
        Time (s) at which a time-varying model is evaluated.
    tol : float
        Convergence when max |f| over the dynamic rows <= tol, in SI units (m/s^2, rad/s^2); the
        default 1e-10 is met to ~1e-11 for n = 1 and ~1e-13 for n = 2..20.
    max_iter : int
        Newton iterations per continuation step.
    continuation : int
        Number of continuation steps for held states (>= 1; 1 = solve directly).

    Returns
    -------
    Equilibrium
    """
    held, u_start, x_start = _validated(model, held, controls, u, x0, t, tol, max_iter, continuation)
    if held and continuation > 1:
        return _continuation(model, held, controls, u_start, x_start, t, tol, max_iter, continuation)
    npos = 3 * model.n_segments + 3
    for name, value in held.items():
        x_start[model.state_names.index(name)] = value
    free_idx = np.array([i for i in range(npos) if model.state_names[i] not in held], dtype=int)
    problem = _Problem(model, x_start, u_start, free_idx, controls == "free", t)
    z_val, status, it = _solve(problem, tol, max_iter)
    return _result(model, problem, z_val, status, it, max_iter, held)


def _check_model(model) -> None:
    if not isinstance(model, TetherModel):
        raise ParameterError(f"`model` must be a TetherModel from build_model(); got {type(model).__name__}.")


def _validated(model, held, controls, u, x0, t, tol, max_iter, continuation):
    """Checked arguments: (held as a dict, starting control, starting state with zero velocities and rates)."""
    _check_model(model)
    check_choice("controls", controls, ("fixed", "free"))
    as_float("t", t, unit="s")
    as_float("tol", tol, positive=True)
    as_int("max_iter", max_iter, minimum=1)
    npos = 3 * model.n_segments + 3
    if held is not None and not isinstance(held, Mapping):
        raise ParameterError(f"`held` must be a mapping of state name -> value; got {type(held).__name__}.")
    held = dict(held or {})
    pos_names = model.state_names[:npos]
    for name, value in held.items():
        if name not in pos_names:
            raise ParameterError(
                f"`held` may name only positional states {pos_names[:3]}...{pos_names[-3:]}; got {name!r}."
            )
        as_float(f"held[{name!r}]", value)
    as_int("continuation", continuation, minimum=1)
    u_start = model.check_input(u)
    x_start = initial_guess(model) if x0 is None else model.check_state(x0).copy()
    x_start[npos:] = 0.0
    return held, u_start, x_start


def _continuation(model, held, controls, u_start, x_start, t, tol, max_iter, continuation) -> Equilibrium:
    """Move the held values from the start's to the requested ones in `continuation` solves."""
    pos_names = model.state_names
    from_vals = {name: float(x_start[pos_names.index(name)]) for name in held}
    total, res = 0, None
    x_k, u_k = x_start, u_start
    for k in range(1, continuation + 1):
        held_k = {name: from_vals[name] + k / continuation * (v - from_vals[name]) for name, v in held.items()}
        if k == continuation:
            held_k = dict(held)
        res = find_equilibrium(model, held=held_k, controls=controls, u=u_k, x0=x_k, t=t, tol=tol, max_iter=max_iter,
                               continuation=1)
        total += res.iterations
        if not res.success:
            return replace(res, message=f"continuation step {k} of {continuation}: {res.message}", iterations=total)
        x_k, u_k = res.x, res.u
    return replace(res, iterations=total, message=f"{res.message} ({continuation} continuation steps, {total} iterations in all)")


class _Problem:
    """g(z) = the dynamic rows of f, as a function of the unknowns z = (free positional states[, controls])."""

    def __init__(self, model: TetherModel, x_start: np.ndarray, u_start: np.ndarray, free_idx: np.ndarray,
                 free_controls: bool, t: float):
        self.model, self.x_start, self.u_start, self.free_idx = model, x_start, u_start, free_idx
        self.free_controls, self.t = free_controls, t
        self.rows = slice(3 * model.n_segments + 3, model.nx)
        self.jac = model.jacobians()
        self.z_start = np.concatenate([x_start[free_idx], u_start if free_controls else []])
        # typical sizes of the unknowns: the metric of the minimum-change trim when the system is under-determined
        euler = set(range(model.idx_euler.start, model.idx_euler.stop))
        self.typ = np.array([0.1 if i in euler else {"rad": 1.0, "m": 1e3}[model.state_units[i]] for i in free_idx]
                            + ([1.0 if unit in ("rad", "N") else 0.1 for unit in model.input_units] if free_controls else []))

    def unpack(self, zv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(x, u) of the unknowns `zv`."""
        xv = self.x_start.copy()
        xv[self.free_idx] = zv[:self.free_idx.size]
        uv = zv[self.free_idx.size:] if self.free_controls else self.u_start
        return xv, uv

    def eval(self, zv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(g(zv), dg/dz)."""
        xv, uv = self.unpack(zv)
        r = np.array(self.model.f_t(xv, uv, self.t)).ravel()[self.rows]  # rhs() without its checks: an iterate may be NaN
        A, B = self.jac(xv, uv, self.t)
        A, B = np.array(A)[self.rows][:, self.free_idx], np.array(B)[self.rows]
        return r, (np.hstack([A, B]) if self.free_controls else A)


def _step(problem: _Problem, z_val: np.ndarray, r: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Newton step (square J, columns scaled) or minimum-change Gauss-Newton step (under-determined)."""
    if J.shape[0] == J.shape[1]:
        col = np.maximum(np.linalg.norm(J, axis=0), 1e-300)
        return -_newton_step(J / col, r) / col
    # Gauss-Newton towards the solution closest to the start in the metric of `typ`:
    # min |(z + d - z_start) / typ| subject to J d = -r
    typ = problem.typ
    dz = z_val - problem.z_start
    y = np.linalg.lstsq(J * typ, J @ dz - r, rcond=None)[0]
    return typ * y - dz


def _solve(problem: _Problem, tol: float, max_iter: int) -> tuple[np.ndarray, str, int]:
    """Newton / Gauss-Newton iteration with a backtracking line search on max |g|: (z, status, iterations)."""
    z_val = problem.z_start.copy()
    r, J = problem.eval(z_val)
    norm = float(np.max(np.abs(r)))
    status, it = "max_iterations", 0
    for it in range(1, max_iter + 1):
        if not np.all(np.isfinite(J)):
            status = "singular"
            break
        step = _step(problem, z_val, r, J)
        lam, accepted = 1.0, False
        while lam > 1e-6:
            z_try = z_val + lam * step
            r_try, J_try = problem.eval(z_try)
            n_try = float(np.max(np.abs(r_try))) if np.all(np.isfinite(r_try)) and np.all(np.isfinite(z_try)) else np.inf
            if n_try < norm or n_try <= tol:
                accepted = True
                break
            lam *= 0.5
        if not accepted:
            status = "line_search_failed"
            break
        z_val, r, J, norm = z_try, r_try, J_try, n_try
        if norm <= tol:
            status = "converged"
            break
    return z_val, status, it


def _result(model, problem, z_val, status, it, max_iter, held) -> Equilibrium:
    """The :class:`Equilibrium` of the final iterate, with its full residual and message."""
    x_out, u_out = problem.unpack(z_val)
    full_res = float(np.max(np.abs(np.array(model.f_t(x_out, u_out, problem.t)))))
    msg = {
        "converged": f"converged in {it} Newton iterations, max |f| = {full_res:.3g}",
        "max_iterations": f"no convergence in {max_iter} iterations (max |f| = {full_res:.3g})",
        "line_search_failed": f"line search failed at iteration {it} (max |f| = {full_res:.3g}); the starting guess may be too far",
        "singular": f"non-finite Jacobian at iteration {it}",
    }[status]
    if status == "converged":
        reasons = _unphysical(model, x_out, u_out, problem.t)
        if reasons:
            status, msg = "unphysical", f"{msg}, but the root is unphysical: {'; '.join(reasons)}"
    return Equilibrium(x=x_out, u=np.asarray(u_out, dtype=float).copy(), residual=full_res, success=status == "converged",
                       status=status, message=msg, iterations=it, held=held)


def _unphysical(model: TetherModel, x: np.ndarray, u: np.ndarray, t: float) -> list[str]:
    """Why the root (x, u) is not a physical equilibrium (empty when it is), per the module docstring."""
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
        return ["the state or control is not finite"]
    reasons = []
    atm = model.params.atmosphere
    span = getattr(atm, "altitude_range", None)
    if model.params.aerodynamics and span is not None:
        h = float(model.evaluate_outputs(x, u, t)["altitude"])
        if not span[0] <= h <= span[1]:
            reasons.append(f"the vehicle's altitude {h / 1e3:.3f} km is outside the range {span[0] / 1e3:g}-{span[1] / 1e3:g} km "
                           f"of the atmosphere model ({atm.describe()})")
    for j in range(1, model.n_segments + 1):
        eps, sigma = float(x[model.idx_eps(j)]), float(model.sigma[j - 1])
        if not eps > 0:
            reasons.append(f"segment {j} is slack (eps_{j} = {eps:.6g} m <= 0)")
        elif eps > MAX_STRAIN * sigma:
            reasons.append(f"segment {j} is stretched by {eps / 1e3:.6g} km, {100 * eps / sigma:.3g} % of its length "
                           f"{sigma / 1e3:.6g} km (more than {100 * MAX_STRAIN:g} %)")
    return reasons
