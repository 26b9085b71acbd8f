"""Exception tree of twistwalk.

Every error the toolkit raises on bad input or a failed computation derives from
:class:`TwistwalkError` and from the fitting built-in exception, so that callers
can catch either. Messages name the argument, file, step or time at fault and
what is wrong with it.
"""

from __future__ import annotations


class TwistwalkError(Exception):
    """Base class of every twistwalk error."""


class ModelError(TwistwalkError, ValueError):
    """The robot description (URDF) is missing, malformed or lacks expected parts."""


class ShapeError(TwistwalkError, ValueError):
    """An array argument has the wrong shape or contains non-finite values."""


class ParameterError(TwistwalkError, ValueError):
    """A scalar parameter violates its documented condition."""


class EngineUnavailableError(TwistwalkError, ImportError):
    """An optional simulation engine (MuJoCo) is not installed; the message says how to."""


class InfeasibleGaitError(TwistwalkError, RuntimeError):
    """The gait optimiser did not find a feasible solution.

    Attributes
    ----------
    status : str
        IPOPT's return status.
    violated : str
        The constraint group most likely at fault.
    """

    def __init__(self, message: str, status: str = "", violated: str = "") -> None:
        super().__init__(message)
        self.status = status
        self.violated = violated


class ReferenceFileError(TwistwalkError, ValueError):
    """A reference or run file is missing, unreadable or inconsistent."""


class SimulationError(TwistwalkError, RuntimeError):
    """The simulator met an invalid state or input.

    Attributes
    ----------
    step : int
        Index of the time step at which the error occurred (-1 if unknown).
    time_s : float
        Simulated time of that step (nan if unknown).
    """

    def __init__(self, message: str, step: int = -1, time_s: float = float("nan")) -> None:
        super().__init__(message)
        self.step = step
        self.time_s = time_s
