"""The exception hierarchy of tether_ocp.

Every error the package raises on bad input subclasses a builtin, so that ``except ValueError``
in user code keeps working: parameters and arguments that break a documented rule raise
:class:`ParameterError` (a ``ValueError``); a numerical procedure that cannot go on raises
:class:`SolverError` (a ``RuntimeError``). Solvers that merely fail to converge do *not* raise:
they return a result object with ``success``, ``status`` and ``message``.
"""

from __future__ import annotations

__all__ = ["TetherOCPError", "ParameterError", "ShapeError", "ControlDesignError", "SolverError"]


class TetherOCPError(Exception):
    """Base class of every exception raised by tether_ocp."""


class ParameterError(TetherOCPError, ValueError):
    """A parameter or argument breaks a documented rule (the message names it, the rule and the value)."""


class ShapeError(ParameterError):
    """An array argument has the wrong shape."""


class ControlDesignError(ParameterError):
    """A control design problem is ill-posed (e.g. not stabilizable); the message names the mode."""


class SolverError(TetherOCPError, RuntimeError):
    """A numerical procedure could not proceed (raised only by explicit ``check()`` calls)."""
