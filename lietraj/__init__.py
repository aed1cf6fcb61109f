"""lietraj: agile whole-body trajectory optimisation with a choice of floating-base representation.

    >>> import lietraj
    >>> problem = lietraj.load_problem("big-jump", representation="se3")
    >>> result = lietraj.solve(problem)
"""

from .io import load_result, save_result
from .nlp import DEFAULT_OPTIONS, STUDY_OPTIONS, solve
from .problem import HintSpec, Phase, Problem, SuccessSpec, build_problem
from .representations import REPRESENTATIONS, get_representation
from .result import Result
from .robots import ContactPoint, Robot, custom_robot, load_robot
from .run import run_task, summary
from .tasks import load_problem
from .terrain import Block, HeightMap, Terrain
from .verify import verify

__all__ = [
    "DEFAULT_OPTIONS",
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
    "solve",
    "summary",
    "verify",
]
