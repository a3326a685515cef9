"""The block QP of :class:`~tether_ocp.prestabilised_mpc.PrestabilisedMPC`: closed-loop predictions, move blocking.

In: the zero-order-hold model ``(A_d, B_d)`` of one sample, the inner gain ``K``, the sampled stage
weights, the block lengths (in samples) of a maneuver, the terminal weight and target, bounds and
scales (numpy). Out: :class:`BlockQP`, the QP of the whole maneuver assembled once, whose trailing
part :meth:`BlockQP.tail` is the QP of the remaining blocks, set up in OSQP with the deterministic
:func:`settings`.

Inside a block of ``L`` samples the input is ``δu_s = −K δx_s + c`` with ``c`` held, so
``δx_s = M_s δx + G_s c`` with ``M_s = A_cl^s``, ``G_s = Σ_{i<s} A_cl^i B_d``, ``A_cl = A_d − B_d K``;
the block's cost is ``Σ_s [δx_s; δu_s]ᵀ W [δx_s; δu_s]`` (``W`` the exactly sampled stage weight), a
quadratic form in ``(δx, c)``, and the input at every checked sample is a linear function of
``(δx, c)``. The variables are ordered block by block, ``w = [x̃_0, c̃_0, x̃_1, c̃_1, …, x̃_N]``
(scaled: ``δx = D x̃``, ``c = S c̃``), and the rows of block ``i`` are: the dynamics row into
``x̃_i`` (the initial-state row for ``i = 0``), the input rows of block ``i``, the state-bound rows
of ``x̃_{i+1}``; the last block holds only the dynamics row into ``x̃_N``. With this order the QP of
blocks ``j..N−1`` is the trailing submatrix of the whole one (columns from ``x̃_j``, rows from the
dynamics row into ``x̃_j``, which becomes the initial-state row once ``x̃_{j−1}, c̃_{j−1}`` are
dropped), and the previous solution without its first block is the next QP's warm start.

Private to the package: the controller is the public interface. Only OSQP's public ``setup``,
``warm_start`` and ``solve`` are used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

__all__ = ["settings", "Block", "block_model", "BlockQP"]

# OSQP settings (bench/mpc.py measures them on the maneuvers of the constraint-ablation study):
# - deterministic: adaptive_rho_interval > 0 adapts rho after a fixed number of iterations, never
#   after a fraction of the measured setup time (OSQP's interval 0); time_limit keeps its default
#   1e10 s (none). The iterates then depend on the data only, and a closed loop repeats bit for bit.
# - rho starts at 0.01 and is adapted every 10 iterations, checked every 2: on the saturating aero
#   maneuvers this took the fewest iterations of the values tried (rho 0.01 / 0.1 / 1, interval
#   10 / 25 / 50, checks every 2 / 5) at the same accuracy.
_RHO = 0.01
_ADAPTIVE_RHO_INTERVAL = 10
_CHECK_TERMINATION = 2
_OSQP_SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)


def settings(eps_abs: float, eps_rel: float, polish: bool, max_iter: int) -> dict:
    """The OSQP settings of every block QP: the given tolerances, nothing timing dependent.

    Parameters
    ----------
    eps_abs, eps_rel : float
        Absolute and relative termination tolerances (of the scaled problem's unscaled residuals).
    polish : bool
        Polish the ADMM solution.
    max_iter : int
        Iteration limit per solve.

    Returns
    -------
    dict
        Keyword arguments of :meth:`osqp.OSQP.setup`.
    """
    out = dict(eps_abs=eps_abs, eps_rel=eps_rel, polishing=bool(polish), max_iter=int(max_iter), warm_starting=True,
               verbose=False, check_termination=_CHECK_TERMINATION, rho=_RHO, adaptive_rho=True,
               adaptive_rho_interval=_ADAPTIVE_RHO_INTERVAL, scaling=10)
    if "check_dualgap" in vars(osqp.OSQP().ext.OSQPSettings):
        out["check_dualgap"] = False
    return out


@dataclass(frozen=True)
class Block:
    """One block of ``L`` samples with the correction ``c`` held: affine in ``(δx, c)`` of its first sample.

    Attributes
    ----------
    Phi, Gam, f : ndarray
        ``δx_L = Φ δx + Γ c + f``, shapes (n, n), (n, m), (n,).
    W, w, const : ndarray, ndarray, float
        The block's cost ``[δx; c]ᵀ W [δx; c] + 2 wᵀ[δx; c] + const``.
    C, C0 : ndarray
        The inputs at the checked samples, ``δu_s = C_s [δx; c] + C0_s``, stacked: (k m, n + m), (k m,);
        the first sample's rows come first.
    """

    Phi: np.ndarray
    Gam: np.ndarray
    f: np.ndarray
    W: np.ndarray
    w: np.ndarray
    const: float
    C: np.ndarray
    C0: np.ndarray


def block_model(Ad, Bd, K, k, W, checked: np.ndarray) -> Block:
    """The closed-loop block ``δu_s = −K_s δx_s + k_s + c`` (s = 0..L−1) as a :class:`Block`.

    Parameters
    ----------
    Ad, Bd : ndarray
        Zero-order hold of one sample.
    K : ndarray, shape (L, m, n)
        Inner gains of the block's samples.
    k : ndarray, shape (L, m)
        Inner feedforward of the block's samples (input units).
    W : ndarray, shape (n + m, n + m)
        Sampled stage weight of ``[δx; δu]`` over one sample.
    checked : ndarray of int
        The samples ``s`` at which the input rows are imposed (0 first).

    Returns
    -------
    Block
    """
    n, m = Bd.shape
    M, G, f = np.eye(n), np.zeros((n, m)), np.zeros(n)
    Wb, wb, cb = np.zeros((n + m, n + m)), np.zeros(n + m), 0.0
    rows, offsets = [], []
    for s in range(K.shape[0]):
        Ks = K[s]
        T = np.block([[M, G], [-Ks @ M, np.eye(m) - Ks @ G]])  # [δx_s; δu_s] = T [δx; c] + t
        t = np.concatenate([f, k[s] - Ks @ f])
        WT, Wt = W @ T, W @ t
        Wb += T.T @ WT
        wb += T.T @ Wt
        cb += float(t @ Wt)
        if s in checked:
            rows.append(T[n:]), offsets.append(t[n:])
        Acl = Ad - Bd @ Ks
        M, G, f = Acl @ M, Acl @ G + Bd, Acl @ f + Bd @ k[s]
    return Block(M, G, f, 0.5 * (Wb + Wb.T), wb, cb, np.vstack(rows), np.concatenate(offsets))


class BlockQP:
    """The QP of a whole maneuver in blocks, set up in OSQP once; :meth:`solve` solves the rest from block j.

    The blocks before ``j`` are pinned to zero by their bounds: their dynamics rows and the input
    rows of their first sample become ``= 0`` (with ``x̃_0 = 0`` this forces ``c̃_i = 0`` and
    ``x̃_i = 0``, so their cost is zero) and their other rows are dropped (infinite bounds); the
    dynamics row into ``x̃_j`` becomes the initial-state row ``x̃_j = D⁻¹(x − x_eq)``. Only the bound
    vectors change from block to block: OSQP refactorizes its KKT matrix numerically (no new setup)
    when block ``j − 1``'s rows change type, once per block.

    Parameters
    ----------
    blocks : sequence of Block
        The blocks of the maneuver (absolute time order).
    S_f : ndarray, shape (n, n)
        Terminal weight on ``δx_N − z_f``.
    z_f : ndarray, shape (n,)
        Target deviation at the end.
    du_bounds : tuple of ndarray
        ``(u_min − u_eq, u_max − u_eq)``, shape (m,), ±inf for none.
    dx_lower : ndarray, shape (n,)
        Lower bounds of the block-boundary state deviations ``x_min − x_eq`` (−inf for none).
    D, S : ndarray
        State and correction scales (diagonals), shapes (n,), (m,).
    opts : dict
        From :func:`settings`.
    """

    def __init__(self, blocks, S_f, z_f, du_bounds, dx_lower, D, S, opts) -> None:
        n, m = D.size, S.size
        self.n, self.m, self.N, self.D, self.S = n, m, len(blocks), D, S
        Ds = np.concatenate([D, S])
        self.bounded = bi = np.flatnonzero(np.isfinite(dx_lower))
        du_lo, du_hi = du_bounds
        self.big = big = float(osqp.OSQP().constant("OSQP_INFTY"))
        nv = (n + m) * self.N + n
        A, q = _Triplets(), np.zeros(nv)
        p_blocks, lo, hi = [], [], []
        self.first_row = []  # per block i: its first row (the dynamics row into x̃_i); then the end
        self.pin_rows = []  # per block i: the input rows of its first sample
        row, eye = 0, np.eye(n)
        for i, b in enumerate(blocks):
            v = (n + m) * i
            p_blocks.append(Ds[:, None] * b.W * Ds[None, :])
            q[v : v + n + m] = Ds * b.w
            self.first_row.append(row)
            row = self._dynamics(A, i, blocks, row, lo, hi)
            Ci = b.C * Ds
            scale = 1.0 / np.maximum(np.abs(Ci).max(axis=1), 1e-300)  # rows of unit largest entry
            A.add(row, v, scale[:, None] * Ci)
            self.pin_rows.append(row)
            row += Ci.shape[0]
            reps = Ci.shape[0] // m
            lo.append((np.tile(du_lo, reps) - b.C0) * scale), hi.append((np.tile(du_hi, reps) - b.C0) * scale)
            if bi.size:  # state bounds of x̃_{i+1}
                A.add(row, v + n + m, eye[bi])
                row += bi.size
                lo.append(dx_lower[bi] / D[bi]), hi.append(np.full(bi.size, np.inf))
        self.first_row.append(row)
        row = self._dynamics(A, self.N, blocks, row, lo, hi)
        self.first_row.append(row)
        p_blocks.append(D[:, None] * S_f * D[None, :])
        q[-n:] = -(D * (S_f @ z_f))
        # ½ wᵀP w + qᵀw = (J − constant) / 2 of the blocks j.. when the earlier ones are pinned to zero
        tail = np.cumsum([b.const for b in blocks][::-1])[::-1]
        self.constants = np.append(tail, 0.0) + float(z_f @ S_f @ z_f)
        self.l = np.maximum(np.concatenate(lo), -big)
        self.u = np.minimum(np.concatenate(hi), big)
        self.n_vars, self.n_rows = nv, row
        self.solver = osqp.OSQP()
        self.solver.setup(sp.triu(sp.block_diag(p_blocks, format="csc"), format="csc"), q, A.csc((row, nv)),
                          self.l, self.u, **opts)

    def _dynamics(self, A: "_Triplets", i: int, blocks, row: int, lo: list, hi: list) -> int:
        """Rows ``−x̃_i + Φ̃ x̃_{i−1} + Γ̃ c̃_{i−1} = −f̃`` (only ``−x̃_0 = 0`` for i = 0) from `row`; the next row."""
        n, m, D, S = self.n, self.m, self.D, self.S
        v = (n + m) * i
        A.add(row, v, -np.eye(n))
        f = np.zeros(n)
        if i > 0:
            b = blocks[i - 1]
            A.add(row, v - (n + m), np.hstack([b.Phi * D[None, :], b.Gam * S[None, :]]) / D[:, None])
            f = b.f / D
        lo.append(-f), hi.append(-f)
        return row + n

    def solve(self, j: int, dx0: np.ndarray, warm):
        """Solve the QP of blocks ``j..N−1`` from the measured deviation `dx0`.

        Parameters
        ----------
        j : int
            Current block (0..N−1).
        dx0 : ndarray, shape (n,)
            Measured state deviation ``x − x_eq`` (SI).
        warm : tuple of ndarray or None
            Primal-dual start ``(w, y)`` of the whole problem's size; None keeps OSQP's last iterate.

        Returns
        -------
        tuple
            ``(w, y, info, solved)``: the whole problem's primal and dual solution (blocks before
            `j` zero; None unless solved) and OSQP's info.
        """
        n, m = self.n, self.m
        l, u = self.l.copy(), self.u.copy()
        r = self.first_row[j]  # the past: rows dropped, dynamics and first-sample inputs pinned to 0
        l[:r], u[:r] = -self.big, self.big
        for i in range(j):
            a, p = self.first_row[i], self.pin_rows[i]
            l[a : a + n] = u[a : a + n] = 0.0
            l[p : p + m] = u[p : p + m] = 0.0
        l[r : r + n] = u[r : r + n] = -dx0 / self.D  # the initial state
        self.solver.update(l=l, u=u)
        if warm is not None:
            self.solver.warm_start(x=warm[0], y=warm[1])
        res = self.solver.solve(raise_error=False)
        ok = res.info.status_val == _OSQP_SOLVED
        return (res.x, res.y, res.info, ok) if ok else (None, None, res.info, False)

    def solve_accurately(self, j: int, dx0: np.ndarray, eps: float, max_iter: int):
        """:meth:`solve` from a cold start at tolerance `eps` and iteration limit `max_iter`; the settings are restored after.

        Parameters
        ----------
        j : int
            Current block (0..N−1).
        dx0 : ndarray, shape (n,)
            State deviation ``x − x_eq`` (SI).
        eps : float
            Absolute and relative tolerance of this solve.
        max_iter : int
            Iteration limit of this solve.

        Returns
        -------
        tuple
            As :meth:`solve`.
        """
        keep = {k: getattr(self.solver.settings, k) for k in ("eps_abs", "eps_rel", "max_iter")}
        self.solver.update_settings(eps_abs=eps, eps_rel=eps, max_iter=max_iter)
        try:
            return self.solve(j, dx0, None)
        finally:
            self.solver.update_settings(**keep)

    def block_slice(self, i: int) -> tuple[slice, slice]:
        """Slices of ``x̃_i`` and ``c̃_i`` in the primal vector.

        Parameters
        ----------
        i : int
            Block index (0..N; ``c̃_N`` is empty).

        Returns
        -------
        tuple of slice
        """
        v = (self.n + self.m) * i
        return slice(v, v + self.n), slice(v + self.n, min(v + self.n + self.m, self.n_vars))


class _Triplets:
    """Dense blocks placed into a sparse matrix (zeros dropped)."""

    def __init__(self) -> None:
        self.r, self.c, self.v = [], [], []

    def add(self, row: int, col: int, block: np.ndarray) -> None:
        i, j = np.nonzero(block)
        self.r.append(i + row), self.c.append(j + col), self.v.append(block[i, j])

    def csc(self, shape) -> sp.csc_matrix:
        return sp.csc_matrix((np.concatenate(self.v), (np.concatenate(self.r), np.concatenate(self.c))), shape=shape)
