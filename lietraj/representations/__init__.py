"""Floating-base representations by name: se3, quat1, quat2, quat3, rpy."""

from .base import Representation
from .quaternion import Quat1, Quat2, Quat3
from .rpy import RollPitchYaw
from .se3 import SE3Tangent

REPRESENTATIONS: dict[str, type[Representation]] = {
    cls.name: cls for cls in (SE3Tangent, Quat1, Quat2, Quat3, RollPitchYaw)
}


def get_representation(name: str) -> Representation:
    """A representation object by name; unknown names raise ValueError listing the known ones."""
    try:
        return REPRESENTATIONS[name]()
    except KeyError:
        raise ValueError(f"unknown representation {name!r}; choose one of {', '.join(REPRESENTATIONS)}") from None


__all__ = ["REPRESENTATIONS", "Representation", "get_representation"]
