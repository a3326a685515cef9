"""The OCP's constraint Jacobian and Lagrangian Hessian, assembled call by call from small per-interval derivatives.

In: a :class:`~tether_ocp.ocp.transcription.Transcription` (its MX NLP and its mapped nonlinear calls: the
interval function F over the N intervals, the angle-of-attack function over the path points). Out: CasADi
Functions for nlpsol's ``jac_g`` ``(x, p) -> (g, ∂g/∂x)`` and ``hess_lag`` ``(x, p, lam_f, lam_g) -> triu(∇²_x
(lam_f f + lam_gᵀ g))``, or None when the NLP lacks the structure this needs (CasADi then builds its own).

Why: nlpsol with ``"expand": True`` expands the whole NLP into one SX graph and differentiates it whole, one
forward sweep of the N-interval graph per colour of the Jacobian and of the Hessian: at N = 100 with the lifted
Radau substeps that took minutes before Ipopt's first iteration. Without expansion CasADi differentiates the MX
graph, fast to build but 2–4 times slower to evaluate. Here each mapped function φ (an SX Function) is
differentiated once, alone, in its own inputs y: Jφ(y) and Hφ(y, μ) = ∇²_y (μᵀ φ(y)); mapped over the calls
they give the blocks, which constant sparse matrices carry to the decision variables x. With the call outputs
o held as free symbols the NLP is affine in (x, o) except the terminal cost (both checked; else None), so

    ∂g/∂x = G_x + G_o blkdiag(Jφ,k) A,   ∇²L = ∇²_x L|_o + Σ Aᵀ blkdiag(Hφ,k) A,   μ = ∂L/∂o,

with A = ∂y/∂x (scaling, selection, the inner law), G_x = ∂g/∂x|_o, G_o = ∂g/∂o. The same numbers as CasADi's
own derivatives to round-off (tested), so the same iterates.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__: list[str] = []  # private; entry point: call_derivatives


@dataclass
class _Call:
    fn: ca.Function
    n: int
    ins: list
    diff: list        # indices of the inputs that depend on x
    A: ca.DM          # ∂(instance-ordered y)/∂x, (n ny, nx)
    ny: int
    perm: np.ndarray  # held-output index of each (instance, output, entry), instance-major


def _constant(expr: ca.MX, wrt: ca.MX, syms) -> ca.DM | None:
    """∂expr/∂wrt as a constant sparse DM, or None if it depends on any of `syms`."""
    J = ca.jacobian(expr, wrt)
    if any(ca.depends_on(J, s_) for s_ in syms):
        return None
    return ca.Function("constant_jacobian", list(syms), [J])(*[ca.DM.zeros(s_.sparsity()) for s_ in syms])


def _prepare(tr):
    """(w, held, f_o, g_o, calls) with the call outputs replaced by slices of the symbol `held`, or None."""
    w, f, g = tr.nlp["x"], tr.nlp["f"], tr.nlp["g"]
    outs = [o for _, _, _, os_ in tr.calls for o in os_]
    sizes = [o.numel() for o in outs]
    held = ca.MX.sym("outputs", int(sum(sizes)))
    offs = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    parts = [ca.reshape(held[int(a):int(b)], o.shape[0], o.shape[1]) for a, b, o in zip(offs[:-1], offs[1:], outs)]
    f_o, g_o = ca.graph_substitute([f, g], outs, parts)
    calls, j = [], 0
    for fn, n, ins, os_ in tr.calls:
        diff = [i for i, a in enumerate(ins) if isinstance(a, ca.MX) and ca.depends_on(a, w)]
        Y = ca.vertcat(*[ca.reshape(ins[i], ins[i].numel() // n, n) for i in diff])  # column k: instance k's y
        A = _constant(ca.vec(Y), w, [w])
        if A is None:
            return None
        per = [o.numel() // n for o in os_]
        perm = np.array([offs[j + jj] + k * per[jj] + e for k in range(n) for jj in range(len(os_)) for e in range(per[jj])], int)
        calls.append(_Call(fn=fn, n=n, ins=ins, diff=diff, A=A, ny=Y.shape[0], perm=perm))
        j += len(os_)
    return w, held, f_o, g_o, calls


def _blocks(fn_out, n: int, nb: int) -> ca.MX:
    """The n mapped blocks (r, nb n) as one block-diagonal matrix."""
    return ca.diagcat(*ca.horzsplit(fn_out, nb)) if n > 1 else fn_out


def _jacobian(w, held, g_o, calls, par=()) -> ca.MX | None:
    G_x, G_o = _constant(g_o, w, [w, held]), _constant(g_o, held, [w, held])
    if G_x is None or G_o is None:
        return None
    J = ca.MX(G_x)
    for c in calls:
        syms = c.fn.sx_in()
        y = ca.vertcat(*[ca.vec(syms[i]) for i in c.diff])
        Jf = ca.Function(f"jac_{c.fn.name()}", syms, [ca.jacobian(ca.vertcat(*[ca.vec(o) for o in c.fn.call(syms)]), y)])
        B = _blocks(Jf.map(c.n, *par)(*c.ins), c.n, c.ny)
        J = J + ca.mtimes(G_o[:, c.perm.tolist()], ca.mtimes(B, c.A))
    return J


def _hessian(w, held, f_o, g_o, calls, lam_f, lam_g, par=()) -> ca.MX | None:
    lag = lam_f * f_o + ca.dot(lam_g, g_o)
    mu = ca.gradient(lag, held)
    H = ca.hessian(lag, w)[0]
    if ca.depends_on(ca.vertcat(mu, ca.vec(H)), held):
        return None  # f or g not affine in the call outputs
    for c in calls:
        syms = c.fn.sx_in()
        y = ca.vertcat(*[ca.vec(syms[i]) for i in c.diff])
        mus = [ca.SX.sym(f"mu{j}", c.fn.sparsity_out(j)) for j in range(c.fn.n_out())]
        lag_k = sum(ca.dot(m_, o) for m_, o in zip(mus, c.fn.call(syms)) if o.nnz())
        Hf = ca.Function(f"hess_{c.fn.name()}", syms + mus, [ca.hessian(lag_k, y)[0]])
        # the multipliers of instance k's outputs, in the mapped layout (each output's instances side by side)
        mu_k = ca.reshape(mu[c.perm.tolist()], -1, c.n)
        mu_in, r = [], 0
        for j in range(c.fn.n_out()):
            s_ = c.fn.sparsity_out(j)
            mu_in.append(ca.reshape(mu_k[r:r + s_.numel(), :], s_.size1(), s_.size2() * c.n))
            r += s_.numel()
        B = _blocks(Hf.map(c.n, *par)(*c.ins, *mu_in), c.n, c.ny)
        H = H + ca.mtimes(c.A.T, ca.mtimes(B, c.A))
    return H


def call_derivatives(tr, threads: int = 1) -> dict:
    """nlpsol's ``jac_g`` and ``hess_lag`` options for the transcription `tr` (each omitted when not applicable).

    Parameters
    ----------
    tr : Transcription
        The NLP and its mapped calls (:mod:`tether_ocp.ocp.transcription`).
    threads : int
        Threads of the mapped derivative blocks (CasADi's "thread" map when > 1).

    Returns
    -------
    dict
        {"jac_g": Function (x, p) -> (g, jac), "hess_lag": Function (x, p, lam_f, lam_g) -> triu(H)}, or fewer keys.
    """
    if not tr.calls:
        return {}
    prep = _prepare(tr)
    if prep is None:
        return {}
    w, held, f_o, g_o, calls = prep
    p, lam_f, lam_g = ca.MX.sym("p", 0, 1), ca.MX.sym("lam_f"), ca.MX.sym("lam_g", tr.nlp["g"].sparsity())
    out = {}
    par = ("thread", int(threads)) if threads > 1 else ()
    J = _jacobian(w, held, g_o, calls, par)
    if J is not None:
        out["jac_g"] = ca.Function("nlp_jac_g", [w, p], [tr.nlp["g"], J], ["x", "p"], ["g", "jac_g_x"])
    H = _hessian(w, held, f_o, g_o, calls, lam_f, lam_g, par)
    if H is not None:
        out["hess_lag"] = ca.Function("nlp_hess_l", [w, p, lam_f, lam_g], [ca.triu(H)], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
    return out
