"""The study of the paper, reproduced: Table III, Table IV and Fig. 3, resumable and parallel.

* :mod:`.store`: the SQLite results store (one row per finished run);
* :mod:`.sweep`: runs in worker processes or on a Dask cluster;
* :mod:`.report`: the tables and the figure from the store alone (:mod:`.rows`: what they read of a row);
* :mod:`.cli`: ``lietraj study table | noise | report``.
"""

from .cli import add_study_parser, run_study_command
from .report import render
from .store import Store, code_version, options_hash
from .sweep import RunSpec, SweepStats, grid, solve_summary, sweep

__all__ = [
    "RunSpec", "Store", "SweepStats", "add_study_parser", "code_version", "grid", "options_hash", "render",
    "run_study_command", "solve_summary", "sweep",
]
