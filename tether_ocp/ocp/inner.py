"""The law the OCP's input follows inside an interval: held, or pre-stabilised by an inner gain, held or linear.

In: the model's right-hand side f(x, u, t), the operating point, an inner gain K (or none) and the hold
(``OCPOptions.control_hold``). Out: an :class:`InnerLaw` that the transcription uses in place of f: the
(possibly augmented) state x_a, the decision input v, the right-hand side f_a(x_a, v, t), the input
deviation δu(x_a, v) the index weighs, the applied input u(x_a, v), and the maps between the user's (x, u)
and (x_a, v) for warm starts and results.

* hold "zero", no gain: x_a = x, v = u, held on each interval (the plain formulation).
* hold "zero", gain K: x_a = x, v = c held, u = u_eq − K (x − x_eq) + c.
* hold "linear": the correction (or, without a gain, the input itself) is a state c, continuous and
  piecewise linear, driven by its rate v held on each interval: x_a = (x, c), ċ = v. A control that does
  not jump at the nodes does not excite the fast modes of the inner loop there, so a stiffly accurate
  integrator (Radau) follows the slow motion at steps much longer than the fast time constants.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__: list[str] = []  # internal; entry point: inner_law (used by the transcription and bench/ocp.py)


@dataclass(eq=False)
class InnerLaw:
    """The interval law (internal).

    Attributes
    ----------
    nx, nu : int
        The model's state and input counts.
    nxa : int
        Augmented state count (nx, or nx + nu with the linear hold).
    K : ndarray (nu, nx) or None
        Inner gain (SI).
    hold : str
        "zero" or "linear".
    xe, ue : ndarray
        The model's operating point (SI).
    f_a : CasADi Function
        (x_a, v, t) -> ẋ_a.
    """

    nx: int
    nu: int
    nxa: int
    K: np.ndarray | None
    hold: str
    xe: np.ndarray
    ue: np.ndarray
    f_a: ca.Function

    @property
    def augmented(self) -> bool:
        return self.nxa > self.nx

    @property
    def xe_a(self) -> np.ndarray:
        """The operating point of x_a (c = 0 with a gain, u_eq without one)."""
        return np.concatenate([self.xe, self.ue if self.K is None else np.zeros(self.nu)]) if self.augmented else self.xe

    @property
    def ve(self) -> np.ndarray:
        """The operating value of the decision input v."""
        return self.ue if (self.K is None and not self.augmented) else np.zeros(self.nu)

    def applied(self, xa, v):
        """The applied input (CasADi, column-wise over points)."""
        c = xa[self.nx:, :] if self.augmented else v
        if self.K is None:
            return c
        n = xa.shape[1]
        return ca.repmat(ca.DM(self.ue), 1, n) + c - ca.DM(self.K) @ (xa[:self.nx, :] - ca.repmat(ca.DM(self.xe), 1, n))

    def du(self, xa, v):
        """The input deviation u − u_eq weighed by R (CasADi, one point)."""
        return self.applied(xa, v) - ca.DM(self.ue)

    def scales(self, Dx, Du, h):
        """(state scale of x_a, scale of v) from the user's scales (SI); a rate is scaled by the interval length."""
        if not self.augmented:
            return Dx, Du
        return np.concatenate([Dx, Du]), Du / h

    def to_decision(self, x, u, h):
        """(x_a (N+1, nxa), v (N, nu)) from node states x (N+1, nx) and total inputs u (N, nu) at the nodes."""
        c = u if self.K is None else u - self.ue + (x[:-1] - self.xe) @ self.K.T
        if not self.augmented:
            return x, c
        cn = np.vstack([c, c[-1:]])
        return np.hstack([x, cn]), np.diff(cn, axis=0) / h

    def from_decision(self, xa, v):
        """(x (N+1, nx), total u at the nodes (N, nu), correction or None): c at the nodes (N+1, nu) with the linear hold."""
        x = xa[:, :self.nx]
        if self.augmented:
            c = xa[:, self.nx:]
            u = c[:-1] if self.K is None else self.ue + c[:-1] - (x[:-1] - self.xe) @ self.K.T
            return x, u, c
        if self.K is None:
            return x, v, None
        return x, self.ue + v - (x[:-1] - self.xe) @ self.K.T, v


def inner_law(f, nx: int, nu: int, xe, ue, K, hold: str) -> InnerLaw:
    """The :class:`InnerLaw` of a right-hand side `f` (x, u, t) -> ẋ, gain `K` (or None) and `hold` ("zero" or "linear")."""
    xe, ue = np.asarray(xe, float), np.asarray(ue, float)
    aug = hold == "linear"
    nxa = nx + nu if aug else nx
    xa, v, t = ca.SX.sym("x", nxa), ca.SX.sym("v", nu), ca.SX.sym("t")
    c = xa[nx:] if aug else v
    u = c if K is None else ca.DM(ue) + c - ca.DM(K) @ (xa[:nx] - ca.DM(xe))
    rhs = f(xa[:nx], u, t)
    f_a = ca.Function("f_a", [xa, v, t], [ca.vertcat(rhs, v) if aug else rhs])
    return InnerLaw(nx=nx, nu=nu, nxa=nxa, K=None if K is None else np.asarray(K, float), hold=hold, xe=xe, ue=ue, f_a=f_a)
