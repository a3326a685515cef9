"""Shared fixtures: built models and equilibria are cached per session (building is cheap, but not free)."""

from __future__ import annotations

import functools
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from tether_ocp import build_model, find_equilibrium, paper_1994
from tether_ocp.paper_data import paper_perturbed_state


@functools.cache
def model_and_equilibrium(n: int = 1, control: str = "aero", **kw):
    """A model and its equilibrium; at n = 1 the paper's massless, drag-free tether unless `tether_mass` is given (the
    tests compare n = 1 with the paper), at n > 1 build_model's default lumped tether (mass and drag)."""
    params = kw.pop("params", None) or paper_1994()
    kw.setdefault("tether_mass", "none" if n == 1 else "lumped")
    m = build_model(params, n, control, **kw)
    eq = find_equilibrium(m)
    assert eq.success, eq.message
    return m, eq


def paper_perturbation(model, x_eq: np.ndarray) -> np.ndarray:
    """The paper's initial perturbation (Figs. 3-5): theta1_dot = phi1_dot = 1e-4 rad/s, q = r = 0.01 rad/s."""
    return paper_perturbed_state(model, x_eq)


@pytest.fixture(scope="session")
def n1_aero():
    return model_and_equilibrium(1, "aero")


PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def load_problem(name: str, *, cached: bool = False):
    """A study script of problems/ as a module, registered in sys.modules (dataclasses look their module up there);
    `cached`: reuse one already loaded (the case runner's workers load a script once)."""
    if cached and name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, PROBLEMS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod
