"""coopgrasp: cooperative multi-robot manipulation.

Conventions: SI units; right-handed frames with z up; spatial vectors ordered
[linear; angular]; Jacobians at the tool origin in world axes (Pinocchio's
``LOCAL_WORLD_ALIGNED``).
"""

from ._errors import (
    CoopgraspError,
    DimensionError,
    ModelError,
    UnreachableError,
    UrdfError,
    UrdfFileNotFoundError,
)
from ._native import Distribution, Model, distribute, distribute_batch

__all__ = [
    "Model",
    "Distribution",
    "distribute",
    "distribute_batch",
    "CoopgraspError",
    "DimensionError",
    "ModelError",
    "UnreachableError",
    "UrdfError",
    "UrdfFileNotFoundError",
]
