"""Direct multiple shooting: an :class:`~tether_ocp.ocp.spec.OCPSpec` and a model's right-hand side become an NLP.

In: the model's f(x, u, t), its sizes and names, and a validated spec. Out: a :class:`Transcription`
holding the CasADi NLP (scaled variables, cost, constraint rows), the variable and row orderings (the
identity for Ipopt; stage by stage for fatrop's Riccati structure), the variable bounds, and the named
constraint groups that :mod:`tether_ocp.ocp.solve` reports on.

Bounds on single variables (control bounds, slack, tension bounds at the nodes and at collocation
points) are variable bounds, everything else constraint rows. With an inner gain K the control variables
are the corrections c, and the control bounds and the angle-of-attack bounds are rows on the total input
u = u_eq − K (x − x_eq) + c at the interval starts and the collocation points (path constraints). Variables are scaled by the sizes in
``state_scale`` / ``control_scale``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ParameterError
from .integrators import _interval
from .constraints import AngleOfAttackBounds
from .spec import ControlBounds, OCPSpec, TensionBounds, TerminalTarget, TetherSlack, control_bounds

__all__ = ["Transcription", "transcribe"]

_STRUCTURAL = ("dynamics", "collocation", "initial_state")


class _Bounds:
    """Variable bounds lbx/ubx (scaled variables) built from named constraints; remembers who set what."""

    def __init__(self, n):
        self.lo, self.hi = np.full(n, -np.inf), np.full(n, np.inf)
        self.items = {}  # name -> (indices, lo, hi (physical), offset, scale, times)

    def add(self, name, idx, lo, hi, offset, scale, times):
        idx = np.asarray(idx, int)
        lo, hi, offset, scale = (np.broadcast_to(np.asarray(v, float), idx.shape).copy() for v in (lo, hi, offset, scale))
        self.lo[idx] = np.maximum(self.lo[idx], (lo - offset) / scale)
        self.hi[idx] = np.minimum(self.hi[idx], (hi - offset) / scale)
        new = (idx, lo, hi, offset, scale, np.asarray(times, float))
        prev = self.items.get(name)  # the same name twice: one constraint over both sets
        self.items[name] = new if prev is None else tuple(np.concatenate([p, q]) for p, q in zip(prev, new))


class _Groups:
    """Named groups of constraint rows in logical order; `stage` (per row) is the shooting interval (N: the end)."""

    def __init__(self):
        self.g, self.lbg, self.ubg, self.groups, self.stage_of, self.gap = [], [], [], {}, [], []
        self.n = 0

    def add(self, name, expr, lo, hi, times, stage):
        expr = ca.vec(expr)
        n = int(expr.numel())
        self.g.append(expr)
        self.lbg.append(np.broadcast_to(lo, (n,)).astype(float))
        self.ubg.append(np.broadcast_to(hi, (n,)).astype(float))
        self.groups[name] = (self.n, self.n + n, np.asarray(times, float))
        self.stage_of.append(np.broadcast_to(stage, (n,)))
        self.gap.append(np.full(n, name == "dynamics"))
        self.n += n


@dataclass(eq=False)
class Transcription:
    """The NLP of one OCP and what is needed to read its solution (internal; numpy and CasADi objects).

    Attributes
    ----------
    nlp : dict
        CasADi's {"x", "f", "g"} in the solver's order.
    pos, inv : ndarray
        logical vector = solver vector[pos]; solver vector = logical vector[inv].
    row : ndarray
        Solver row j is logical row row[j].
    lbg, ubg : ndarray
        Row bounds in logical order.
    groups : dict
        name -> (first row, end row, times (s)) of the row groups, logical order.
    bounds : _Bounds
        Variable bounds (scaled) and who set them.
    F, stage_solver : CasADi Functions
        The interval map and the collocation-step solver (None for RK4).
    stage_t : ndarray
        Times of the interior points (s), interval by interval.
    n_in, nX, nU : int
        Interior points per interval; node and control variable counts.
    xe, ue, Dx, Du : ndarray
        Operating point and scales of the decision variables (SI; the law's with an interval law).
    law : InnerLaw or None
        The interval law (inner gain, linear hold), or None (u held).
    calls : tuple
        The NLP's mapped nonlinear calls, (function, count, inputs, outputs) with the MX inputs and outputs of
        each ``function.map(count)`` call (:mod:`tether_ocp.ocp._hessian` builds the Hessian call by call).
    """

    nlp: dict
    pos: np.ndarray
    inv: np.ndarray
    row: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    groups: dict
    bounds: _Bounds
    F: object
    stage_solver: object
    stage_t: np.ndarray
    n_in: int
    nX: int
    nU: int
    xe: np.ndarray
    ue: np.ndarray
    Dx: np.ndarray
    Du: np.ndarray
    law: object = None
    calls: tuple = ()

    @property
    def equality(self) -> list[bool]:
        """Per solver row: whether it is an equality (fatrop's `equality` option)."""
        return [bool(e) for e in self.lbg[self.row] == self.ubg[self.row]]


def _variable_order(solver: str, nx: int, nu: int, N: int, n_in: int) -> np.ndarray:
    """`pos`: position in the solver's variable vector of each logical variable [nodes (nx, N+1), controls (nu, N),
    stage values (nx, N n_in)], column-major. Ipopt: the identity. fatrop: stage by stage, x_k, u_k, Z_k, ..., x_N
    (its Riccati recursion reads the stages from this order; everything but x_k in a stage is a "control")."""
    n = nx * (N + 1) + nu * N + nx * N * n_in
    if solver != "fatrop":
        return np.arange(n)
    nX, nU = nx * (N + 1), nu * N
    order = []  # logical indices in solver order
    for k in range(N):
        order += list(range(k * nx, (k + 1) * nx)) + list(range(nX + k * nu, nX + (k + 1) * nu))
        order += list(range(nX + nU + k * nx * n_in, nX + nU + (k + 1) * nx * n_in))
    order += list(range(N * nx, (N + 1) * nx))
    pos = np.empty(n, int)
    pos[np.asarray(order)] = np.arange(n)  # solver[j] = logical[order[j]]  <=>  logical[i] = solver[pos[i]]
    return pos


def _references(spec, nx, N, h, stage_t, colloc):
    """z_r at the nodes (nx, N) and at the stage points (nx, N n_in) (zeros without a reference)."""
    if spec.z_r is None:
        return np.zeros((nx, N)), np.zeros((nx, stage_t.size))
    zr_nodes = np.column_stack([np.asarray(spec.z_r(k * h), float) for k in range(N)])
    zr_stage = np.column_stack([np.asarray(spec.z_r(t), float) for t in stage_t]) if colloc else np.zeros((nx, 0))
    if zr_nodes.shape != (nx, N):
        raise ParameterError(f"`spec.z_r(t)` must return shape ({nx},); got {zr_nodes.shape[0]} rows.")
    return zr_nodes, zr_stage


def _problem_arrays(spec: OCPSpec, nx: int, nu: int, law):
    """(xe, ue, Dx, Du, Q, R, S_f, z_f) of the decision variables: the user's, or padded to the law's augmented state."""
    h = spec.t_f / spec.N
    Dx = np.ones(nx) if spec.state_scale is None else np.asarray(spec.state_scale, float)
    Du = np.ones(nu) if spec.control_scale is None else np.asarray(spec.control_scale, float)
    Q, R, S_f, z_f = (np.asarray(a, float) for a in (spec.Q, spec.R, spec.S_f, spec.z_f))
    if law is None:
        return np.asarray(spec.x_eq, float), np.asarray(spec.u_eq, float), Dx, Du, Q, R, S_f, z_f
    Dx, Du = law.scales(Dx, Du, h)
    n = law.nxa - nx
    pad = lambda M: np.pad(M, ((0, n), (0, n)))  # noqa: E731 (the correction states carry no state weight)
    return law.xe_a, law.ve, Dx, Du, pad(Q), R, pad(S_f), np.pad(z_f, (0, n))


def transcribe(f, nx, nu, xnames, spec: OCPSpec, k_axial=None, dfdx=None, law=None, aoa=None) -> Transcription:
    """The NLP of `spec` on the dynamics `f`.

    Parameters
    ----------
    f : CasADi Function
        (x, u, t) -> xdot (SI).
    nx, nu : int
        Numbers of states and inputs.
    xnames : sequence of str
        State names (the slack and tension constraints act on the ``eps_*`` states).
    spec : OCPSpec
        The validated problem.
    k_axial : ndarray, shape (n_segments,), or None
        Axial stiffness per segment EA / sigma_j (N/m), for :class:`TensionBounds`.
    dfdx : callable or None
        (x_eq, u_eq) -> df/dx, for the exponential integrator.
    law : InnerLaw or None
        The interval law (:mod:`tether_ocp.ocp.inner`: inner gain, linear hold); None: u held (plain).
    aoa : CasADi Function or None
        (x, u, t) -> (alpha, beta) (rad), for :class:`AngleOfAttackBounds`.
    """
    opts, N, h, nx_m = spec.options, spec.N, spec.t_f / spec.N, nx
    xe, ue, Dx, Du, Q, R, S_f, z_f = _problem_arrays(spec, nx, nu, law)
    if law is not None:
        f, nx = law.f_a, law.nxa
    colloc = opts.integrator != "rk4"  # lifted stage values
    F, stage_solver, offsets, Dxd = _interval(f, nx, nu, spec, xe, ue, Q, R, Dx, dfdx, law)
    n_in = offsets.size
    xed, ued = ca.DM(xe), ca.DM(ue)
    stage_t = (np.arange(N)[:, None] * h + offsets[None, :]).ravel()  # (N * n_in,)
    zr_nodes, zr_stage = (np.pad(z, ((0, nx - nx_m), (0, 0))) for z in _references(spec, nx_m, N, h, stage_t, colloc))
    Fm = F.map(N)
    # scaled decision variables: nodes, controls, (collocation) stage values, in the logical order
    # [nodes, controls, stage values]; the solver's vector is a permutation of it (`pos`)
    nX, nU, nZ = nx * (N + 1), nu * N, (nx * N * n_in if colloc else 0)
    pos = _variable_order(opts.solver, nx, nu, N, n_in if colloc else 0)
    w = ca.MX.sym("w", nX + nU + nZ)
    wl = w[pos.tolist()]
    XI, ETA = ca.reshape(wl[:nX], nx, N + 1), ca.reshape(wl[nX:nX + nU], nu, N)
    ZI = ca.reshape(wl[nX + nU:], nx, N * n_in) if colloc else None
    X = xed + ca.diag(Dxd) @ XI
    U = ued + ca.diag(ca.DM(Du)) @ ETA
    tk = ca.DM(np.arange(N) * h).T
    if colloc:
        Z = ca.repmat(xed, 1, N * n_in) + ca.diag(Dxd) @ ZI
        ins = [X[:, :N], Z, U, tk, ca.DM(zr_stage)]
    else:
        ins = [X[:, :N], U, tk, ca.DM(zr_nodes)]
    outs = Fm(*ins)
    calls = [(F, N, ins, outs)]
    Xn, L, M = outs
    RES = M
    miss = X[:, N] - xed - ca.DM(z_f)
    J = ca.sum2(L) + 0.5 * ca.dot(miss, ca.DM(S_f) @ miss)

    rows = _Groups()
    # x_{k+1} - F(x_k, ...): identity in the next node (fatrop's gap-closing form)
    rows.add("dynamics", (X[:, 1:] - Xn) / Dxd, 0.0, 0.0, np.repeat(np.arange(1, N + 1) * h, nx), np.repeat(np.arange(N), nx))
    if colloc:
        rows.add("collocation", RES, 0.0, 0.0, np.repeat(stage_t, nx), np.repeat(np.arange(N), nx * n_in))
    # the model's states start at x0; a linear hold's correction state starts free
    rows.add("initial_state", (X[:nx_m, 0] - ca.DM(np.asarray(spec.x0, float))) / Dxd[:nx_m], 0.0, 0.0, np.zeros(nx_m), 0)
    bounds = _Bounds(nX + nU + nZ)
    ctx = dict(nx=nx, nu=nu, N=N, h=h, nX=nX, nU=nU, n_in=n_in, colloc=colloc, xe=xe, ue=ue, Dx=Dx, Du=Du, stage_t=stage_t,
               X=X, M=None if colloc else M, z_f=z_f, xnames=list(xnames), k_axial=k_axial, substeps=opts.substeps)
    _user_constraints(spec, ctx, rows, bounds, law is not None)
    _path_constraints(spec, dict(ctx, U=U, Z=Z if colloc else M, law=law, aoa=aoa, nx_m=nx_m, radau=opts.integrator == "radau",
                                 calls=calls), rows)
    # constraint rows in the solver's order: interval by interval, the gap-closing rows x_{k+1} - F first, then
    # the interval's other rows (fatrop's stage structure; a stable sort keeps each group's own order). `row`
    # maps the solver's rows back to the named groups.
    stage_of, gap = np.concatenate(rows.stage_of), np.concatenate(rows.gap)
    row = np.argsort(2 * stage_of + ~gap, kind="stable") if opts.solver == "fatrop" else np.arange(stage_of.size)
    inv = np.empty_like(pos)
    inv[pos] = np.arange(pos.size)
    nlp = {"x": w, "f": J, "g": ca.vertcat(*rows.g)[row.tolist()]}
    return Transcription(nlp=nlp, pos=pos, inv=inv, row=row, lbg=np.concatenate(rows.lbg), ubg=np.concatenate(rows.ubg),
                         groups=rows.groups, bounds=bounds, F=F, stage_solver=stage_solver if colloc else None, stage_t=stage_t,
                         n_in=n_in, nX=nX, nU=nU, xe=xe, ue=ue, Dx=Dx, Du=Du, law=law, calls=tuple(calls))


def _path_constraints(spec, c_, rows: _Groups) -> None:
    """Rows on the applied input at the interval starts and interior points: the control bounds with an interval law, the
    angle-of-attack bounds always. The end node too, unless Radau's last point is already the interval's end; the starts
    after the first are left out when the input is continuous there (linear hold with Radau: they are the last points)."""
    N, h, nu, law, nx_m = c_["N"], c_["h"], c_["nu"], c_["law"], c_["nx_m"]
    X, U, Z = c_["X"], c_["U"], c_["Z"]
    n_z = Z.shape[1] if Z is not None else 0
    per = n_z // N if N else 0
    Uz = ca.kron(U, ca.DM.ones(1, per)) if n_z else ca.DM(nu, 0)
    n_starts = 1 if (law is not None and law.augmented and c_["radau"]) else N
    pts_x, pts_u = ca.horzcat(X[:, :n_starts], Z) if n_z else X[:, :n_starts], ca.horzcat(U[:, :n_starts], Uz) if n_z else U[:, :n_starts]
    t_pts = np.concatenate([np.arange(n_starts) * h, c_["stage_t"][:n_z] if c_["colloc"] else
                            (np.arange(N)[:, None] * h + np.arange(1, per + 1)[None, :] * h / (per + 1)).ravel()])
    stage = np.concatenate([np.arange(n_starts), np.repeat(np.arange(N), per)])
    if not c_["radau"]:  # the end node under the last interval's control
        pts_x, pts_u = ca.horzcat(pts_x, X[:, N]), ca.horzcat(pts_u, U[:, N - 1])
        t_pts, stage = np.append(t_pts, N * h), np.append(stage, N)
    applied = pts_u if law is None else law.applied(pts_x, pts_u)
    for c in spec.constraints:
        if isinstance(c, ControlBounds) and law is not None:
            lo, hi = control_bounds(c, nu)
            rows.add(c.name, applied, np.tile(lo, t_pts.size), np.tile(hi, t_pts.size), np.repeat(t_pts, nu), np.repeat(stage, nu))
        elif isinstance(c, AngleOfAttackBounds):
            ins = [pts_x[:nx_m, :], applied, ca.DM(t_pts).T]
            ab = c_["aoa"].map(t_pts.size)(*ins)
            c_["calls"].append((c_["aoa"], t_pts.size, ins, [ab]))
            rows.add(c.name, ab, -c.limit, c.limit, np.repeat(t_pts, 2), np.repeat(stage, 2))


def _user_constraints(spec, c_, rows: _Groups, bounds: _Bounds, inner: bool = False) -> None:
    """Add the spec's named constraints: variable bounds where they bound single variables, rows otherwise (the control
    bounds with an inner gain and the angle-of-attack bounds: :func:`_path_constraints`)."""
    nx, nu, N, h, nX, n_in, xe, Dx = (c_[k] for k in ("nx", "nu", "N", "h", "nX", "n_in", "xe", "Dx"))
    eps_idx = [i for i, n in enumerate(c_["xnames"]) if n.startswith("eps_")]

    def node_idx(rws, cols):  # column-major
        return (np.asarray(cols)[None, :] * nx + np.asarray(rws)[:, None]).T.ravel()

    eps_nodes = node_idx(eps_idx, np.arange(1, N + 1))
    eps_node_times = np.repeat(np.arange(1, N + 1) * h, len(eps_idx))
    eps_stage = nX + c_["nU"] + node_idx(eps_idx, np.arange(N * n_in)) if c_["colloc"] else None
    eps_stage_times = np.repeat(c_["stage_t"], len(eps_idx))
    for c in spec.constraints:
        if isinstance(c, ControlBounds) and not inner:
            lo, hi = control_bounds(c, nu)
            bounds.add(c.name, nX + np.arange(c_["nU"]), np.tile(lo, N), np.tile(hi, N), np.tile(c_["ue"], N), np.tile(c_["Du"], N),
                       np.repeat(np.arange(N) * h, nu))
        elif isinstance(c, (TetherSlack, TensionBounds)):
            if isinstance(c, TetherSlack):
                lo_t, hi_t, k_ax = 0.0, np.inf, np.ones(len(eps_idx))
            else:  # tension EA eps / sigma between t_min and t_max <=> eps between t_min / k and t_max / k
                k_ax, lo_t, hi_t = c_["k_axial"], c.t_min, c.t_max
            bounds.add(c.name, eps_nodes, np.tile(lo_t / k_ax, N), np.tile(hi_t / k_ax, N), np.tile(xe[eps_idx], N),
                       np.tile(Dx[eps_idx], N), eps_node_times)
            if isinstance(c, TetherSlack) and c.intermediate and n_in:
                if c_["colloc"]:
                    bounds.add(c.name + "_intermediate", eps_stage, np.tile(lo_t / k_ax, N * n_in), np.tile(hi_t / k_ax, N * n_in),
                               np.tile(xe[eps_idx], N * n_in), np.tile(Dx[eps_idx], N * n_in), eps_stage_times)
                else:
                    S = c_["substeps"]
                    rows.add(c.name + "_intermediate", c_["M"][eps_idx, :], 0.0, np.inf, eps_stage_times,
                             np.repeat(np.arange(N * (S - 1)) // (S - 1), len(eps_idx)))
        elif isinstance(c, TerminalTarget):
            idx = [c_["xnames"].index(s_) for s_ in c.states]
            rows.add(c.name, (c_["X"][idx, N] - ca.DM(xe[idx] + c_["z_f"][idx])) / ca.DM(Dx[idx]), 0.0, 0.0,
                     np.full(len(idx), spec.t_f), N)


def bound_conflicts(tr: Transcription, xnames) -> str:
    """'' if every variable bound and row range of `tr` is consistent (lower <= upper), else which named constraints clash.

    Checked before solving, so that CasADi's "LBX[i] <= UBX[i]" never reaches the user: the message names
    the constraints, the bounded variable (a state name, or "input j") and the time (s).
    """
    bad = np.flatnonzero(tr.bounds.lo > tr.bounds.hi)
    if bad.size:
        i = int(bad[0])
        who = [(name, float(lo[k]), float(hi[k]), float(times[k])) for name, (idx, lo, hi, _, _, times) in tr.bounds.items.items()
               for k in np.flatnonzero(idx == i)]
        nx = len(xnames)
        var = f"input {(i - tr.nX) % len(tr.ue)}" if tr.nX <= i < tr.nX + tr.nU else str(xnames[(i if i < tr.nX else i - tr.nX - tr.nU) % nx])
        parts = ", ".join(f"`{n}` gives [{lo:.6g}, {hi:.6g}]" for n, lo, hi, _ in who)
        return (f"the constraints {' and '.join(sorted({f'`{w[0]}`' for w in who}))} cannot all hold: on {var} at t = "
                f"{who[0][3]:g} s {parts} (no value satisfies them all; {bad.size} such variable(s)).")
    for name, (a, b, times) in tr.groups.items():
        rows = np.flatnonzero(tr.lbg[a:b] > tr.ubg[a:b])
        if rows.size:
            return f"the constraint `{name}` cannot hold: its lower bound exceeds its upper bound at t = {float(times[rows[0]]):g} s."
    return ""
