"""Typed exceptions of smcvs.

A small set in the spirit of python-control's ``ControlArgument``: every error that comes
from bad input names the parameter and the offending value.
"""

from __future__ import annotations

__all__ = ["SmcvsError", "ParameterError", "SingularityError", "SimulationError"]


class SmcvsError(Exception):
    """Base class of every error raised by smcvs."""


class ParameterError(SmcvsError, ValueError):
    """An argument or configuration value is invalid.

    Parameters
    ----------
    name : str
        Name of the offending parameter (as the user wrote it: ``ts``, ``q0``, ``gains.Ka``).
    value : object
        The offending value.
    reason : str
        What is wrong with it, in a few words ("must be > 0").
    """

    def __init__(self, name: str, value, reason: str):
        self.name = name
        self.value = value
        self.reason = reason
        super().__init__(f"invalid {name}={_short(value)}: {reason}")

    def __reduce__(self):  # picklable (a forked part's error reaches the parent intact)
        return type(self), (self.name, self.value, self.reason)


class SingularityError(SmcvsError, ArithmeticError):
    """A matrix that must be inverted is singular (or too ill-conditioned) at this configuration."""


class SimulationError(SmcvsError, RuntimeError):
    """A simulation could not continue (non-finite state, workspace left)."""


def _short(value, limit: int = 120) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
