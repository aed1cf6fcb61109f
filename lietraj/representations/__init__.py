"""Floating-base representations by name: se3, quat1, quat2, quat3, rpy."""

import functools
from collections.abc import Callable
from typing import TypeVar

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


Function = TypeVar("Function", bound=Callable)


def takes_representation(function: Function) -> Function:
    """``function`` (whose keyword is ``representation=``) with a one-line TypeError for ``repr=``, the
    command line's ``--repr``: one name for one option, and no builtin shadowed."""

    @functools.wraps(function)
    def checked(*args, **kwargs):
        if "repr" in kwargs:
            raise TypeError(f"{function.__name__}() takes representation=, not repr= (the command line's --repr)")
        return function(*args, **kwargs)

    return checked  # type: ignore[return-value]


__all__ = ["REPRESENTATIONS", "Representation", "get_representation", "takes_representation"]
