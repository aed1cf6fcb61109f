"""The constraint kinds, one module each; :data:`KINDS` is the registry the transcription loops over.

A new kind is one module here (a :class:`~lietraj.constraints.base.Constraint`
subclass: its rows, blocks, value and Jacobian fill) and one line in
:data:`KINDS`; the layout numbers its rows and the tests pick it up from the
registry. Where a kind's rows go is its ``place`` (see :mod:`lietraj.layout`);
among kinds of the same place, node and point, the registry's order decides.
It is also the order of the kinds' entries in the Jacobian's data array, which
Ipopt's iterations depend on (its products sum the entries in that order):
moving the boundaries after the contact kinds changes the back-flip's se3
iterations from 39 to 90 and the handstand's evaluations. New kinds go at the end: the terrain
kinds have no rows on flat ground, so flat-ground problems keep their rows, entries and order.
"""

from __future__ import annotations

from .base import Constraint
from .boundaries import Boundaries
from .clearance import Clearance
from .dynamics import Dynamics
from .force_bound import ForceBound
from .duration import EqualSteps, TotalDuration
from .force_rate import ForceRate, ForceRatePerSecond
from .friction import Friction
from .integration import BaseIntegration, JointIntegration, VelocityIntegration
from .kinematics import Kinematics
from .no_slip import NoSlip, NoTurn, RestSlip
from .terrain import Surface, SurfaceClearance, SurfaceFriction, SurfaceLevel
from .torque_rate import TorqueRate
from .upside_down import FlipPlane, UpsideDown

KINDS: tuple[type[Constraint], ...] = (
    Boundaries,
    Dynamics,
    Kinematics,
    Friction,
    ForceBound,
    Clearance,
    VelocityIntegration,
    BaseIntegration,
    JointIntegration,
    NoSlip,
    ForceRate,
    Surface,
    SurfaceLevel,
    SurfaceFriction,
    SurfaceClearance,
    UpsideDown,
    FlipPlane,
    NoTurn,
    ForceRatePerSecond,
    TotalDuration,
    EqualSteps,
    RestSlip,
    TorqueRate,
)

#: Every row label's kind, in registry order (``start``, ``target``, ``dynamics``, ...).
LABELS: tuple[str, ...] = tuple(label for kind in KINDS for label in kind.label_kinds())

__all__ = ["KINDS", "LABELS", "Constraint"]
