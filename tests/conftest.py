"""Shared fixtures: built models and equilibria are cached per session (building is cheap, but not free)."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from tether_ocp import build_model, find_equilibrium, paper_1994


@functools.cache
def model_and_equilibrium(n: int = 1, control: str = "aero", **kw):
    params = kw.pop("params", None) or paper_1994()
    m = build_model(params, n, control, **kw)
    eq = find_equilibrium(m)
    assert eq.success, eq.message
    return m, eq


def paper_perturbation(model, x_eq: np.ndarray) -> np.ndarray:
    """The paper's initial perturbation (Figs. 3-5): theta1_dot = phi1_dot = 1e-4 rad/s, q = r = 0.01 rad/s."""
    x0 = np.array(x_eq, dtype=float).copy()
    L = model.sigma[0] + x0[model.idx_eps(1)]
    x0[model.idx_v(1, 1)] = L * np.cos(x0[model.idx_phi(1)]) * 1e-4  # theta_dot = v1 / (L cos phi)
    x0[model.idx_v(1, 2)] = -L * 1e-4  # phi_dot = -v2 / L
    x0[model.idx_rates.start + 1] = 0.01
    x0[model.idx_rates.start + 2] = 0.01
    return x0


@pytest.fixture(scope="session")
def n1_aero():
    return model_and_equilibrium(1, "aero")
