"""The one home of matrix exponentials: zero-order hold, sampled quadratic costs, phi-functions.

In: continuous-time matrices (numpy, SI units) and a step. Out: their exact sampled counterparts
(numpy). Every discretization in the package (the MPC's model and cost, the linear simulators, the
OCP's exponential collocation, the finite-horizon Riccati flow) comes from here; each one is an
exponential of one augmented block matrix, computed by :func:`scipy.linalg.expm`.

References: C. F. Van Loan, "Computing integrals involving the matrix exponential", IEEE TAC 23(3),
1978 (sampled costs); Y. Saad, SIAM J. Numer. Anal. 29(1), 1992 and R. B. Sidje, "Expokit", ACM TOMS
24(1), 1998 (phi-functions from one augmented exponential).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from .validation import as_float, as_matrix, as_state_space, check_symmetric_pd, check_symmetric_psd

__all__ = ["expm", "zoh", "discretize_zoh", "discretize_cost", "phi_functions"]


def expm(M: np.ndarray) -> np.ndarray:
    """``e^M`` (scipy's scaling-and-squaring Padé method, Al-Mohy & Higham 2009).

    Parameters
    ----------
    M : ndarray, shape (n, n)

    Returns
    -------
    ndarray, shape (n, n)
    """
    return scipy.linalg.expm(M)


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order hold of ``ẋ = A x + B u`` over `dt`, for validated float arrays (no checks).

    ``(A_d, B_d) = (e^{A dt}, ∫_0^dt e^{A s} ds B)`` from one exponential of the augmented matrix
    ``[[A, B], [0, 0]] dt``, which is exact also for singular ``A`` (no ``A⁻¹`` appears). See
    :func:`discretize_zoh` for the validated public form.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        State matrix (1/s).
    B : ndarray, shape (n, m)
        Input matrix (SI units).
    dt : float
        Step (s).

    Returns
    -------
    (ndarray, ndarray)
    """
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A * dt, B * dt
    E = expm(M)
    return E[:n, :n], E[:n, n:]


def discretize_zoh(A: ArrayLike, B: ArrayLike, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization of ``ẋ = A x + B u``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (1/s).
    B : array_like, shape (n, m)
        Input matrix.
    dt : float
        Sample time (s), > 0; ``u`` is held constant over each sample.

    Returns
    -------
    Ad : ndarray, shape (n, n)
        ``expm(A dt)``.
    Bd : ndarray, shape (n, m)
        ``∫_0^dt expm(A s) ds B``.

    Notes
    -----
    Both come from one exponential of the augmented matrix ``[[A, B], [0, 0]] dt``, which is exact
    also for singular ``A`` (no ``A⁻¹`` appears).
    """
    A, B = as_state_space(A, B)
    return zoh(A, B, as_float("dt", dt, positive=True, unit="s"))


def discretize_cost(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, dt: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exactly sampled quadratic cost for a zero-order-hold input (Van Loan's method).

    For ``u(t) = u_k`` on ``[k dt, (k+1) dt)``, the integral ``∫ xᵀQ x + uᵀR u dt`` over one sample
    equals ``x_kᵀQd x_k + 2 x_kᵀNd u_k + u_kᵀRd u_k``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (1/s).
    B : array_like, shape (n, m)
        Input matrix.
    Q : array_like, shape (n, n)
        Continuous state weight, symmetric positive semidefinite.
    R : array_like, shape (m, m)
        Continuous input weight, symmetric positive definite.
    dt : float
        Sample time (s), > 0.

    Returns
    -------
    Qd : ndarray, shape (n, n)
    Rd : ndarray, shape (m, m)
    Nd : ndarray, shape (n, m)
        Pass them to :class:`~tether_ocp.mpc.LinearMPC` as ``Q=Qd, R=Rd, N=Nd`` to make the MPC cost
        the sampled continuous cost (the weights then carry a factor ``dt``).

    Notes
    -----
    With ``F = [[A, B], [0, 0]]`` and ``W = blkdiag(Q, R)``, the exponential of
    ``[[-Fᵀ, W], [0, F]] dt`` has blocks ``G12`` and ``G22 = expm(F dt)``, and
    ``∫_0^dt expm(Fᵀs) W expm(F s) ds = G22ᵀ G12`` (Van Loan 1978, Theorem 1).
    """
    A, B = as_state_space(A, B)
    n, m = B.shape
    Q = check_symmetric_psd("Q", as_matrix("Q", Q, (n, n)))
    R = check_symmetric_pd("R", as_matrix("R", R, (m, m)))
    dt = as_float("dt", dt, positive=True, unit="s")
    k = n + m
    F = np.zeros((k, k))
    F[:n, :n], F[:n, n:] = A, B
    W = scipy.linalg.block_diag(Q, R)
    C = np.zeros((2 * k, 2 * k))
    C[:k, :k], C[:k, k:], C[k:, k:] = -F.T, W, F
    G = expm(C * dt)
    Wd = G[k:, k:].T @ G[:k, k:]
    Wd = 0.5 * (Wd + Wd.T)
    return Wd[:n, :n], Wd[n:, n:], Wd[:n, n:]


def phi_functions(M: np.ndarray, k: int) -> list[np.ndarray]:
    """``[e^M, φ_1(M), ..., φ_k(M)]`` with ``φ_j(z) = Σ_i z^i / (i + j)!``.

    From one exponential of the augmented block matrix ``[[M, I, 0, ...], [0, 0, I, ...], ..., [0, ...]]``
    (Saad 1992; Sidje 1998, Expokit), whose first block row is exactly that list.

    Parameters
    ----------
    M : ndarray, shape (n, n)
    k : int
        Highest phi-function, >= 0.

    Returns
    -------
    list of ndarray, each (n, n)
    """
    n = M.shape[0]
    big = np.zeros((n * (k + 1), n * (k + 1)))
    big[:n, :n] = M
    for i in range(k):
        big[i * n:(i + 1) * n, (i + 1) * n:(i + 2) * n] = np.eye(n)
    top = expm(big)[:n]
    return [top[:, i * n:(i + 1) * n] for i in range(k + 1)]


_PADE9 = (17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0, 2162160.0, 110880.0, 3960.0, 90.0, 1.0)


def _expm_small(X: np.ndarray) -> np.ndarray:
    """``e^X`` by the [9/9] Padé approximant, accurate to roundoff for ‖X‖₁ ≤ 2.1 (Higham 2005, θ₉); no scaling.

    numpy-only on purpose, for the scattering form of the Riccati flow map (:mod:`tether_ocp._riccati_flow`'s
    stiff fallback, and :mod:`tether_ocp.tvlqr`, which forms one per step), whose substep has ‖X‖₁ ≤ 1.
    Re-measured for issue 14 (median per call, ‖X‖₁ = 1, 2 cores shared by 6 sessions, load 6-7), default
    OpenBLAS threads: n = 14: 0.13 ms here vs 0.05 ms for :func:`scipy.linalg.expm`; n = 26: 0.13 vs
    28 ms (numpy's and scipy's bundled OpenBLAS thread pools contend); n = 134: 667 vs 288 ms; n = 254:
    401 vs 252 ms. One BLAS thread: alike (n = 26: 0.22 vs 0.14 ms; n = 134: 12.6 vs 12.2 ms). The
    contention case at n = 26 is the margin that keeps it for the per-step use; the Davison–Maki step,
    one exponential per step length, uses :func:`expm` (scipy). Agrees with scipy's to 1e-15.
    """
    b = _PADE9
    I = np.eye(len(X))  # noqa: E741
    X2 = X @ X
    X4 = X2 @ X2
    X6 = X4 @ X2
    X8 = X4 @ X4
    U = X @ (b[9] * X8 + b[7] * X6 + b[5] * X4 + b[3] * X2 + b[1] * I)
    V = b[8] * X8 + b[6] * X6 + b[4] * X4 + b[2] * X2 + b[0] * I
    return np.linalg.solve(V - U, V + U)
