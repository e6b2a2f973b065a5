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


__all__ = [
    "CoopgraspError",
    "ModelError",
    "DimensionError",
    "UrdfError",
    "UrdfFileNotFoundError",
    "UnreachableError",
]
