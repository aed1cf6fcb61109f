"""Does the plan run? A plan executed in MuJoCo under a controller (docs/simulation.md).

:mod:`.model` builds the MuJoCo model from the robot's Pinocchio model, :mod:`.control` reads the plan
as a reference and tracks its joints, :mod:`.balance` balances the whole body on it (the default), :mod:`.lqr` feeds back along it with time-varying
LQR gains,
:mod:`.run` simulates and gives the verdict. MuJoCo is used here only,
never inside the NLP.
"""

from .balance import BalanceController
from .control import PlanReference, TrackingController
from .lqr import LQRController
from .model import SimModel, build_model
from .run import EXECUTED, FALL, SimulationReport, simulate, simulation_summary

__all__ = ["EXECUTED", "FALL", "BalanceController", "LQRController", "PlanReference", "SimModel", "SimulationReport", "TrackingController", "build_model", "simulate", "simulation_summary"]
