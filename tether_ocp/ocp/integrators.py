"""The OCP's integrators on one shooting interval: Gauss–Legendre collocation, exponential collocation, RK4.

In: the model's right-hand side f(x, u, t) (a CasADi Function), the interval length, the integrator's
settings (:class:`~tether_ocp.ocp.spec.OCPOptions`) and the running cost's weights. Out: CasADi
Functions of one interval (end state, running cost, collocation residuals or substep states) that the
transcription maps over the N intervals, and the numeric replay of the same discretized dynamics.

* ``"collocation"``: `substeps` Gauss–Legendre collocation steps of `degree` points (A-stable, order
  2·degree, no numerical damping of the lightly damped pitch mode); the stage values are variables
  (lifted multiple shooting, algebraically direct collocation).
* ``"radau"``: the same lifted scheme on Radau IIA points (the last point is the step's end; order
  2·degree − 1, stiffly accurate and L-stable): the fast, well-damped modes of an inner-loop-stabilised
  attitude (``OCPSpec.inner_gain``) are damped as they are in reality, not kept ringing, at long steps.
* ``"exponential"``: exponential collocation (Hochbruck & Ostermann 2010): the linearization at the
  operating point is integrated exactly by phi-functions (:func:`tether_ocp.discretize.phi_functions`),
  only the remainder f - A (x - x_eq) is interpolated at the Gauss points; stage values lifted as above.
* ``"rk4"``: `substeps` classical RK4 steps, the state and running cost integrated together.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..discretize import phi_functions
from ..errors import ParameterError
from ..linearization import LinearSystem
from ..model import TetherModel
from ..validation import as_int

__all__ = ["rk4_step", "gauss_legendre", "radau_iia", "exponential_collocation", "dynamics", "replay"]


def rk4_step(f, x, u, t, h, substeps):
    """`substeps` classical RK4 steps of xdot = f(x, u, t) over `h`, u held.

    Parameters
    ----------
    f : callable
        (x, u, t) -> xdot, numeric or CasADi.
    x : array or CasADi expression, shape (n,)
        Start state (SI).
    u : array or CasADi expression
        Input held over the step (SI).
    t : float or CasADi expression
        Start time (s).
    h : float
        Step length (s).
    substeps : int
        Number of RK4 steps.

    Returns
    -------
    x_end, list of the states after each substep (the last one is x_end).
    """
    dt = h / substeps
    xs = []
    for k in range(substeps):
        tk = t + k * dt
        k1 = f(x, u, tk)
        k2 = f(x + dt / 2 * k1, u, tk + dt / 2)
        k3 = f(x + dt / 2 * k2, u, tk + dt / 2)
        k4 = f(x + dt * k3, u, tk + dt)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs.append(x)
    return x, xs


def gauss_legendre(degree: int):
    """Collocation coefficients on [0, 1] with the start point as node 0 and `degree` Gauss–Legendre points.

    Parameters
    ----------
    degree : int
        Number of collocation points, 1..9.

    Returns
    -------
    (tau (d,), C (d+1, d), D (d+1,), B (d+1,)): the interpolating polynomial through the start x_0 and
    the stage values Z_1..Z_d has derivative sum_r C[r, j] Z_r / h at tau_j, end value sum_r D[r] Z_r,
    and integral h sum_r B[r] g(Z_r) of a function g sampled at the points (B[0] = 0).
    """
    d = as_int("degree", degree, minimum=1, maximum=9)
    return _lagrange_coefficients(np.concatenate([[0.0], (np.polynomial.legendre.leggauss(d)[0] + 1.0) / 2.0]))


def radau_iia(degree: int):
    """Radau IIA collocation coefficients on [0, 1]: the start point as node 0 and `degree` right Radau points (the last is 1).

    Parameters
    ----------
    degree : int
        Number of collocation points, 1..9 (order 2·degree − 1; degree 1 is implicit Euler).

    Returns
    -------
    (tau (d,), C (d+1, d), D (d+1,), B (d+1,)) as in :func:`gauss_legendre`: D picks the last point, and B[1:]
    are the Radau quadrature weights (exact for polynomials of degree 2·degree − 2), B[0] = 0.
    """
    d = as_int("degree", degree, minimum=1, maximum=9)
    tau, C, D, B = _lagrange_coefficients(np.concatenate([[0.0], ca.collocation_points(d, "radau")]))
    D[:] = 0.0
    D[-1] = 1.0  # the last point is the step's end (exactly, not to round-off)
    return tau, C, D, B


def _lagrange_coefficients(tau):
    """(tau[1:], C, D, B) of the Lagrange basis through the points `tau` (tau[0] = 0); B integrates through tau[1:] only."""
    d = tau.size - 1
    C, D, B = np.zeros((d + 1, d)), np.zeros(d + 1), np.zeros(d + 1)
    for j in range(d + 1):
        others = np.delete(tau, j)
        p = np.poly1d(np.poly(others)) / np.prod(tau[j] - others)
        D[j], C[j] = p(1.0), p.deriv()(tau[1:])
    for j in range(1, d + 1):  # quadrature on the collocation points alone (Gauss: the same as through all d + 1)
        others = np.delete(tau[1:], j - 1)
        B[j] = (np.poly1d(np.poly(others)) / np.prod(tau[j] - others)).integ()(1.0)
    return tau[1:], C, D, B


def dynamics(model):
    """(f, nx, nu, state_names, input_names, dfdx) of a TetherModel or a LinearSystem.

    Parameters
    ----------
    model : TetherModel or LinearSystem
        The nonlinear model, or its linearization (for checks against the linear theory).

    Returns
    -------
    f : CasADi Function (x, u, t) -> xdot; dfdx : callable (x_eq, u_eq) -> df/dx at t = 0 (ndarray).
    """
    if isinstance(model, TetherModel):
        return model.f_t, model.nx, model.nu, model.state_names, model.input_names, \
            lambda xe, ue: np.array(model.jacobians()(xe, ue, 0.0)[0])
    if isinstance(model, LinearSystem):
        A, B, xe, ue = ca.DM(model.A), ca.DM(model.B), ca.DM(model.x_eq), ca.DM(model.u_eq)
        x, u, t = ca.SX.sym("x", A.shape[0]), ca.SX.sym("u", B.shape[1]), ca.SX.sym("t")
        f = ca.Function("f_lin", [x, u, t], [A @ (x - xe) + B @ (u - ue)])
        nx, nu = A.shape[0], B.shape[1]
        return f, nx, nu, model.state_names, model.input_names, lambda xe_, ue_: _jacobian_at(f, nx, nu, xe_, ue_)
    raise ParameterError(f"`model` must be a TetherModel or a LinearSystem; got {type(model).__name__}.")


def _jacobian_at(f, nx, nu, xe, ue):
    """df/dx at the operating point (x_eq, u_eq, t = 0), by CasADi AD (exact)."""
    xs, us, ts = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("t")
    J = ca.Function("dfdx", [xs, us, ts], [ca.jacobian(f(xs, us, ts), xs)])
    return np.array(J(xe, ue, 0.0))


def exponential_collocation(A, Dx, hs, tau):
    """Coefficients of exponential collocation (Hochbruck & Ostermann, Acta Numerica 2010, Sec. 2.3) on one step.

    x(t_k + s) - x_eq = e^{A s} (x_k - x_eq) + int_0^s e^{A (s - r)} g(r) dr, with g = f - A (x - x_eq) (the
    control's effect and the nonlinear remainder) replaced by its polynomial interpolant through the d
    points t_k + tau_l hs. At s = tau_j hs (j < d) and s = hs (j = d): x - x_eq = E[j] (x_k - x_eq) + sum_l
    W[j][l] g_l. Computed in the scaled coordinates x / Dx (A's entries span many decades in SI).

    Parameters
    ----------
    A : ndarray, shape (nx, nx)
        df/dx at the operating point (SI, 1/s and mixed).
    Dx : ndarray, shape (nx,)
        State scale (SI).
    hs : float
        Step length (s).
    tau : ndarray, shape (d,)
        Collocation points on [0, 1].

    Returns
    -------
    E : list of d + 1 ndarrays (nx, nx); W : list of d + 1 lists of d ndarrays (nx, nx), both in SI.
    """
    d = tau.size
    a = np.linalg.inv(np.vander(tau, d, increasing=True))  # l-th Lagrange basis polynomial: sum_m a[m, l] sigma^m
    As = A * (1.0 / Dx)[:, None] * Dx[None, :]
    E, W = [], []
    for T in list(tau * hs) + [hs]:
        ph = phi_functions(As * T, d)
        # int_0^T e^{A (T - r)} (r / hs)^m dr = m! T^{m+1} / hs^m phi_{m+1}(A T)
        mom = [math.factorial(m) * T ** (m + 1) / hs**m * ph[m + 1] for m in range(d)]
        E.append(Dx[:, None] * ph[0] / Dx[None, :])
        W.append([Dx[:, None] * sum(a[m, l] * mom[m] for m in range(d)) / Dx[None, :] for l in range(d)])
    return E, W


def _running(Q, R, xe, ue, law=None):
    """The integrand ½(δx − z_r)ᵀ Q (δx − z_r) + ½ δuᵀ R δu, δu = u − u_eq, or with an interval law (inner gain, linear
    hold; :mod:`tether_ocp.ocp.inner`) δu = the applied input's deviation: the index on the total input."""
    Qd, Rd, xed, ued = ca.DM(Q), ca.DM(R), ca.DM(xe), ca.DM(ue)

    def running(x, u, zr):
        dx = x - xed - zr
        du = u - ued if law is None else law.du(x, u)
        return 0.5 * (ca.dot(dx, Qd @ dx) + ca.dot(du, Rd @ du))
    return running


def _collocation_interval(f, nx, nu, opts, h, xe, ue, Q, R, Dx, dfdx, law=None):
    """(F, stage_solver, offsets) of the lifted integrators; see :func:`_interval`."""
    S, d = opts.substeps, opts.degree
    hs = h / S
    tau, C, Dc, Bq = (radau_iia if opts.integrator == "radau" else gauss_legendre)(d)
    offsets = np.array([(i + tj) * hs for i in range(S) for tj in tau])
    n_in = offsets.size
    xs, us, ts = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("t")
    xed, Dxd = ca.DM(xe), ca.DM(Dx)
    running = _running(Q, R, xe, ue, law)
    Zs, ZRs = ca.SX.sym("z", nx, n_in), ca.SX.sym("zr", nx, n_in)
    res, L, xa = [], 0, xs
    expo = opts.integrator == "exponential"
    if expo:
        A = dfdx(xe, ue)
        E, W = exponential_collocation(A, np.asarray(Dx, float), hs, tau)
        A, E, W = ca.DM(A), [ca.DM(e) for e in E], [[ca.DM(w) for w in row] for row in W]
    for i in range(S):
        pts = [xa] + [Zs[:, i * d + j] for j in range(d)]
        tj = [ts + (i + tau[j]) * hs for j in range(d)]
        if expo:
            # the linearization integrated exactly, the remainder f - A (x - x_eq) interpolated at the points
            g = [f(pts[j + 1], us, tj[j]) - A @ (pts[j + 1] - xed) for j in range(d)]
            ends = [xed + E[j] @ (xa - xed) + sum(W[j][l] @ g[l] for l in range(d)) for j in range(d + 1)]
            res.extend((pts[j + 1] - ends[j]) / Dxd for j in range(d))
            x_next = ends[d]
        else:
            for j in range(d):
                slope = sum(C[r, j] * pts[r] for r in range(d + 1))
                res.append((slope - hs * f(pts[j + 1], us, tj[j])) / Dxd)
            x_next = sum(Dc[r] * pts[r] for r in range(d + 1))
        for j in range(d):
            L = L + hs * Bq[j + 1] * running(pts[j + 1], us, ZRs[:, i * d + j])
        xa = x_next
    F = ca.Function("F", [xs, Zs, us, ts, ZRs], [xa, L, ca.horzcat(*res)]).expand()
    zv = ca.SX.sym("zv", nx * n_in)
    Rz = ca.Function("Rz", [zv, xs, us, ts], [ca.vec(F(xs, ca.reshape(zv, nx, n_in), us, ts, ca.DM.zeros(nx, n_in))[2])])
    stage_solver = ca.rootfinder("collocation_step", "newton", Rz, {"error_on_fail": False, "abstol": 1e-10, "max_iter": 50})
    return F, stage_solver, offsets


def _rk4_interval(f, nx, nu, opts, h, xe, ue, Q, R, law=None):
    """(F, None, offsets) of RK4 shooting; see :func:`_interval`."""
    S = opts.substeps
    offsets = np.arange(1, S) * (h / S)
    xs, us, ts, zr = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("t"), ca.SX.sym("zr", nx)
    running = _running(Q, R, xe, ue, law)

    def aug(z, u, t):
        return ca.vertcat(f(z[:nx], u, t), running(z[:nx], u, zr))

    zend, zmid = rk4_step(aug, ca.vertcat(xs, 0), us, ts, h, S)
    mids = ca.horzcat(*[zz[:nx] for zz in zmid[:-1]]) if S > 1 else ca.SX(nx, 0)
    F = ca.Function("F", [xs, us, ts, zr], [zend[:nx], zend[nx], mids]).expand()
    return F, None, offsets


def _interval(f, nx, nu, spec, xe, ue, Q, R, Dx, dfdx=None, law=None):
    """One shooting interval of `spec` (an OCPSpec or anything with ``t_f``, ``N`` and ``options``).

    Returns (F, stage_solver, interior offsets (s), Dx as DM). Collocation: F(x_k, Z (nx, n_in), u, t_k, z_r
    at the stage points) -> (x_end, running cost, scaled collocation residuals (nx, n_in)); stage_solver
    solves the residuals for Z given (x_k, u, t_k). RK4: F(x_k, u, t_k, z_r) -> (x_end, running cost,
    substep states (nx, S - 1)); stage_solver None. `dfdx` (x_eq, u_eq) -> df/dx is needed by the
    exponential integrator (default: CasADi AD of `f`). With an interval `law` (:class:`~tether_ocp.ocp.inner.InnerLaw`,
    not the plain one) the arguments are the law's: f its f_a, x its (augmented) state, u its decision input, `xe`, `ue`
    its operating values, Q padded to its states; the running cost is on the applied input.
    """
    opts, h = spec.options, spec.t_f / spec.N
    if law is not None:
        dfdx = None  # the Jacobian is the closed loop's (A - B K, augmented), by AD of f_a
    if opts.integrator == "rk4":
        F, stage_solver, offsets = _rk4_interval(f, nx, nu, opts, h, xe, ue, Q, R, law)
    else:
        jac = dfdx or (lambda xe_, ue_: _jacobian_at(f, nx, nu, xe_, ue_))
        F, stage_solver, offsets = _collocation_interval(f, nx, nu, opts, h, xe, ue, Q, R, Dx, jac, law)
    return F, stage_solver, offsets, ca.DM(Dx)


def replay(F, stage_solver, x0, u, h, N, nx, n_in):
    """Integrate the discretized dynamics from x0 with the controls u: (x (N+1, nx), stage values (N n_in, nx), ok).

    Parameters
    ----------
    F, stage_solver : CasADi Functions
        From :func:`_interval` (stage_solver None for RK4).
    x0 : ndarray, shape (nx,)
        Initial state (SI).
    u : ndarray, shape (N, nu)
        Piecewise-constant controls (SI).
    h : float
        Interval length (s).
    N, nx, n_in : int
        Intervals, states, interior points per interval.
    """
    x = np.empty((N + 1, nx))
    z = np.empty((N * n_in, nx)) if stage_solver is not None else None
    x[0] = x0
    try:
        for k in range(N):
            if stage_solver is not None:
                zk = np.array(stage_solver(np.tile(x[k], n_in), x[k], u[k], k * h)).reshape(n_in, nx)
                if not stage_solver.stats().get("success", False):
                    return x, z, False
                z[k * n_in:(k + 1) * n_in] = zk
                x[k + 1] = np.array(F(x[k], zk.T, u[k], k * h, np.zeros((nx, n_in)))[0]).ravel()
            else:
                x[k + 1] = np.array(F(x[k], u[k], k * h, np.zeros(nx))[0]).ravel()
    except RuntimeError:
        return x, z, False
    ok = bool(np.all(np.isfinite(x)) and (z is None or np.all(np.isfinite(z))))
    return x, z, ok
