"""The coopgrasp exception hierarchy.

Every exception derives from :class:`CoopgraspError` and from the matching built-in, so
``except ValueError`` keeps working for code that does not know coopgrasp.
"""


class CoopgraspError(Exception):
    """Root of every error raised by coopgrasp."""


class ModelError(CoopgraspError, ValueError):
    """A model cannot be built or evaluated with the given input."""


class DimensionError(ModelError):
    """An array has the wrong shape or contains NaN/infinity."""


class UrdfError(ModelError):
    """A URDF file is malformed or does not describe the requested chain."""


class UrdfFileNotFoundError(UrdfError, FileNotFoundError):
    """The URDF file does not exist or cannot be read."""


class UnreachableError(CoopgraspError, ValueError):
    """No configuration within the joint limits reaches the target pose."""


class ScenarioError(CoopgraspError, ValueError):
    """A scenario file or dict is malformed; carries ``file``, ``line``, ``column`` (1-based; 0
    when unknown) and the bare ``message``."""

    def __init__(self, text: str, file: str = "", line: int = 0, column: int = 0, message: str = "") -> None:
        super().__init__(text)
        self.file = file
        self.line = line
        self.column = column
        self.message = message or text


class InfeasibleError(CoopgraspError, ValueError):
    """No contact forces satisfy the constraints (raised by ``Distribution.raise_for_status``);
    ``status``, ``reason`` and ``conflict`` (the constraints that cannot hold together)."""

    def __init__(self, reason: str, status: str = "infeasible", conflict: "list[str] | None" = None) -> None:
        super().__init__(reason)
        self.status = status
        self.reason = reason
        self.conflict = list(conflict or [])


class SimulationError(CoopgraspError, RuntimeError):
    """A simulation diverged: a non-finite state or value, or physics that cannot be solved
    (a physical failure of the simulated system, e.g. a controller with runaway gains)."""


class InternalError(CoopgraspError, RuntimeError):
    """Something failed inside coopgrasp or a physics engine that is neither the input's fault
    nor the simulated system's (a bug: please report it)."""


class LogError(CoopgraspError, OSError):
    """An MCAP log cannot be written or read."""


class LogFileNotFoundError(LogError, FileNotFoundError):
    """The MCAP log does not exist."""

