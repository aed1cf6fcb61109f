"""The built-in controllers by name (``lietraj simulate --controller``), and the LQR that lands on the balance
controller (``lqr-balance``, what ``auto`` runs on a plan that leaves the ground at rest).

Why hand over at the landing: the LQR's gains are computed before the run on the plan's contact schedule, so after
the first touch-down they assume the feet stick where and when the plan puts them; the balance controller solves
for the contacts MuJoCo has at each step, within the friction cones and the torque and speed limits. Measured
(docs/simulation.md, "The landing"): the at_rest big jump's knee ran at 1.27 times its speed limit after the landing
under the LQR alone, and the balance controller alone let the Go2 side-flip fall in the flight; handed over at the
sensed touch-down, both execute. Not at the plan's touch-down time: there two of the side-flip's three seeds' feet
were still in the air, and their calves ran at 1.4 and 1.5 times their speed limit.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..result import Result
from ..robots import Robot
from . import CONTROLLERS
from .balance import TOUCH_DOWN_HEIGHT_M, BalanceController
from .control import PD_DAMPING_RATIO, PD_FREQUENCY_HZ, TrackingController
from .lqr import LQRController
from .model import plan_terrain


class LandingHandover:
    """``lqr-balance``: the :class:`~lietraj.sim.lqr.LQRController` until the plan's first touch-down, sensed (every
    foot the plan lands on, each a contact group, with a point within the balance controller's
    :data:`~lietraj.sim.balance.TOUCH_DOWN_HEIGHT_M` of the ground, watched from the middle of the plan's first
    flight on: a take-off at rest leaves its points on the ground at the flight's first node), then the
    :class:`~lietraj.sim.balance.BalanceController`. A plan without a flight runs under the LQR throughout.

    The first, not the last: the LQR's linearised contacts can pull, and on g1-stairs' second take-off, under the
    LQR, a heel corner left 64 ms early (the limit 50); handed over at the first landing it executes (36 ms), and so
    does the hopscotch at rest. A point of each foot, not every point: a flat foot's corners do not land at once,
    and while the LQR, on the plan's clock, held g1-stairs' landing until all eight were down, its right ankle roll
    ran at 1.81 times its speed limit. On point feet it is every point."""

    def __init__(self, plan: Result, robot: Robot, *, dt: float = 1e-3, substeps: int = 4):
        self.flight = LQRController(plan, robot, dt=dt, substeps=substeps)
        self.landing = BalanceController(plan, robot)
        self.active = self.flight
        in_contact = np.asarray(plan.in_contact, dtype=bool)
        airborne = np.flatnonzero(~in_contact.any(axis=1))
        self.watch_from, self.points = np.inf, []
        if len(airborne) and airborne[-1] + 1 < len(in_contact):
            start = int(airborne[0])
            lands_at = start + 1
            while not in_contact[lands_at].any():
                lands_at += 1
            self.watch_from = 0.5 * float(plan.grid.hold_starts[start] + plan.grid.hold_starts[lands_at])
            landing = {name for name, lands in zip(plan.contact_names, in_contact[lands_at]) if lands}
            feet = ([robot.frame_id(name) for name in names if name in landing] for names in robot.contact_groups.values())
            self.points = [foot for foot in feet if foot]  # each landing foot's landing points
        self.model, self.data, self.terrain = robot.model, robot.model.createData(), plan_terrain(plan)
        self.touched_down: float | None = None

    def stated_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """The LQR's, as the report states them."""
        return self.flight.stated_gains()

    def gains_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The drive gains of the controller that computed the last torque."""
        return self.active.gains_at(t)

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray, plan: Result) -> np.ndarray:
        if self.touched_down is None and t >= self.watch_from and self.points and self._landed(q):
            self.touched_down, self.active = t, self.landing
        return self.active(t, q, v, plan)

    def _landed(self, q: np.ndarray) -> bool:
        """Whether every landing foot (contact group) has a point within TOUCH_DOWN_HEIGHT_M of the ground at q."""
        pin.framesForwardKinematics(self.model, self.data, q)
        for group in self.points:
            points = np.array([self.data.oMf[f].translation for f in group])
            if not np.any(points[:, 2] - self.terrain.height(points[:, :2])[0] <= TOUCH_DOWN_HEIGHT_M):
                return False
        return True


def resolve_controller(name: str, plan: Result) -> str:
    """The built-in controller ``name`` stands for on ``plan`` (``auto``: the task's own ``controller``, else see
    :data:`CONTROLLERS`)."""
    if name != "auto":
        return name
    options = plan.options or {}
    return options.get("controller") or ("lqr-balance" if options.get("take_off") == "at_rest" else "balance")


def make_controller(name: str, plan: Result, robot: Robot, frequency_hz: float | None = None,
                    damping_ratio: float = PD_DAMPING_RATIO, dt: float = 1e-3,
                    substeps: int = 4) -> TrackingController | BalanceController | LQRController | LandingHandover:
    """The built-in controller ``name`` (:data:`CONTROLLERS`, ``auto`` resolved) on ``plan``; ``frequency_hz`` None: its
    default (the LQR has no PD: ``frequency_hz`` and ``damping_ratio`` do not apply to it, nor to ``lqr-balance``,
    whose balance controller keeps its defaults); ``dt`` and ``substeps`` the simulation's control period and MuJoCo
    steps in it, for which the LQR computes its gains."""
    name = resolve_controller(name, plan)
    if name == "lqr":
        return LQRController(plan, robot, dt=dt, substeps=substeps)
    if name == "lqr-balance":
        return LandingHandover(plan, robot, dt=dt, substeps=substeps)
    if name == "track":
        return TrackingController.scaled(plan, robot, PD_FREQUENCY_HZ if frequency_hz is None else frequency_hz, damping_ratio)
    if name == "balance":
        return BalanceController(plan, robot, frequency_hz=frequency_hz, damping_ratio=damping_ratio)
    raise ValueError(f"the controller must be one of {', '.join(CONTROLLERS)}, got {name!r}")
