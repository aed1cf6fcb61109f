"""Does the plan run? A plan executed in MuJoCo under a controller (docs/simulation.md).

:mod:`.model` builds the MuJoCo model from the robot's Pinocchio model, :mod:`.control` reads the plan
as a reference and tracks its joints, :mod:`.balance` balances the whole body on it (the default), :mod:`.lqr` feeds back along it with time-varying
LQR gains,
:mod:`.run` simulates and gives the verdict. MuJoCo is used here only,
never inside the NLP.

The package loads a submodule, and MuJoCo with it, only when one of its names is used, so that the CLI's
parsers (which need :data:`CONTROLLERS`) and a solve without ``--simulate`` start 0.2 s sooner.
"""

from importlib import import_module

#: ``auto`` is ``lqr-balance`` for a plan whose contact points leave the ground at rest (``take_off = "at_rest"``),
#: else ``balance``: the LQR's gains follow the plan's own dynamics, which a free take-off breaks (the ground pushing
#: a foot that accelerates away at up to 370 m/s^2), and the balance controller's task-space slack tolerates that;
#: measured in docs/simulation.md ("The take-off at rest, and LQR along the plan").
CONTROLLERS = ("auto", "track", "balance", "lqr", "lqr-balance")
DEFAULT_CONTROLLER = "auto"

#: The submodule that holds each public name.
_HOMES = {"BalanceController": "balance", "PlanReference": "control", "TrackingController": "control",
          "LQRController": "lqr", "SimModel": "model", "build_model": "model", "EXECUTED": "run", "FALL": "run",
          "SimulationReport": "run", "simulate": "run", "simulation_summary": "run"}

__all__ = ["CONTROLLERS", "DEFAULT_CONTROLLER", *sorted(_HOMES)]


def __getattr__(name: str):
    """A public name, from its submodule (imported on first use)."""
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(f".{_HOMES[name]}", __name__), name)
