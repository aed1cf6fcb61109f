"""lietraj: agile whole-body trajectory optimisation with a choice of floating-base representation.

    >>> import lietraj
    >>> problem = lietraj.load_problem("big-jump", representation="se3")
    >>> result = lietraj.solve(problem)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .io import load_result, save_result
from .nlp import STUDY_OPTIONS, solve
from .problem import HintSpec, Phase, Problem, SuccessSpec, build_problem
from .representations import REPRESENTATIONS, get_representation
from .result import Result
from .robots import ContactPoint, Robot, custom_robot, load_robot
from .run import run_task, summary
from .tasks import load_problem
from .terrain import Block, HeightMap, Terrain
from .verify import verify

if TYPE_CHECKING:
    from .sim import SimulationReport


def simulate(result: Result, *args, **kwargs) -> SimulationReport:
    """Run a plan in MuJoCo under a tracking controller and judge it: :func:`lietraj.sim.simulate`
    (imported here on first use, so that ``import lietraj`` does not load MuJoCo)."""
    from .sim import simulate as run

    return run(result, *args, **kwargs)


__all__ = [
    "REPRESENTATIONS",
    "STUDY_OPTIONS",
    "Block",
    "ContactPoint",
    "HeightMap",
    "HintSpec",
    "Phase",
    "Problem",
    "Result",
    "Robot",
    "SuccessSpec",
    "Terrain",
    "build_problem",
    "custom_robot",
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
