"""lietraj: agile whole-body trajectory optimisation with a choice of floating-base representation.

    >>> import lietraj
    >>> problem = lietraj.load_problem("big-jump", representation="se3")
    >>> result = lietraj.solve(problem)
    >>> report = lietraj.verify(result)           # the verifier's report
    >>> lietraj.verify.TOLERANCES["slip"]         # and its module: tolerances, task_outcome, ...
    0.0001

``lietraj.verify`` is the module :mod:`lietraj.verify`, callable as its function
:func:`lietraj.verify.verify`: ``lietraj.verify(result, robot)`` and
``lietraj.verify.verify(result, robot)`` are the same call, and ``import
lietraj.verify`` / ``from lietraj import verify`` give the same object.
"""

from __future__ import annotations

import inspect as _inspect
import types as _types
from typing import TYPE_CHECKING
from typing import Any as _Any

from . import verify as _verify_module
from ._version import __version__
from .formulation import Costs, Formulation, Target
from .io import load_result, save_result
from .nlp import DEFAULT_OPTIONS, STUDY_OPTIONS, solve
from .problem import HintSpec, Phase, Problem, ProblemSpec, SuccessSpec, build_problem
from .reach import check_reach, flip_reach
from .representations import REPRESENTATIONS, get_representation
from .result import Result
from .robots import ContactPoint, Robot, custom_robot, load_robot
from .run import run_task, summary
from .tasks import load_problem
from .terrain import Block, HeightMap, Terrain


class _CallableModule(_types.ModuleType):
    """A module that is also its function of the same name (the pattern of the Python reference,
    "Customizing module attribute access")."""

    def __call__(self, *args: _Any, **kwargs: _Any) -> dict[str, float | bool | list]:
        """``lietraj.verify.verify(*args, **kwargs)``: the verifier's report of a result."""
        return self.verify(*args, **kwargs)


_verify_module.__class__ = _CallableModule
# help() and an IDE show the call's real parameters, not (*args, **kwargs)
_verify_module.__signature__ = _inspect.signature(_verify_module.verify)

if TYPE_CHECKING:
    from .sim import SimulationReport


def simulate(result: Result, *args, **kwargs) -> SimulationReport:
    """Run a plan in MuJoCo under a controller (by default whole-body balance) and judge it: :func:`lietraj.sim.simulate`
    (imported here on first use, so that ``import lietraj`` does not load MuJoCo)."""
    from .sim import simulate as run

    return run(result, *args, **kwargs)


__all__ = [
    "__version__",
    "DEFAULT_OPTIONS",
    "REPRESENTATIONS",
    "STUDY_OPTIONS",
    "Block",
    "ContactPoint",
    "Costs",
    "Formulation",
    "HeightMap",
    "HintSpec",
    "Phase",
    "Problem",
    "ProblemSpec",
    "Result",
    "Robot",
    "SuccessSpec",
    "Target",
    "Terrain",
    "build_problem",
    "check_reach",
    "custom_robot",
    "flip_reach",
    "get_representation",
    "load_problem",
    "load_result",
    "load_robot",
    "run_task",
    "save_result",
    "simulate",
    "solve",
    "summary",
    "verify",
]
