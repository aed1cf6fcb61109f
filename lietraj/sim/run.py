"""Run a plan in MuJoCo under a controller, and judge whether it was executed.

The simulation starts from the plan's first configuration with the velocity the plan has at t_0
((v_0 + v_1) / 2, the verifier's reading) and runs the controller every ``dt`` (1 ms: 1 kHz), MuJoCo
at :data:`SUBSTEPS` steps in each (the drives' PD loops run at those steps), to the plan's end and
:data:`SETTLE_S` beyond it, holding the last node. Nothing but the joint torques acts on the robot.

Verdict (:data:`EXECUTED`, :data:`FALL`): the plan is *executed* when the robot did not fall, its
base ends within the final tolerances of the plan's last node at the plan's end, every planned
take-off and touch-down happened within the timing tolerance, and it stayed within the robot's
limits: every joint's speed, averaged over each :data:`SPEED_WINDOW_S` window, within
``["joint_speed_ratio"]`` times its velocity limit (the URDF's; MuJoCo has none), and no contact
point touched the ground where the plan has it in the air (``["unplanned_touch_s"]``, the time it
did, allowing the timing tolerance around each planned contact). It *fell* when, at any step, its
base was lower above the ground than :data:`FALL` ``["height_fraction"]`` of the plan's lowest, or
tilted from the plan's base at that time by more than ``["tilt_rad"]``, or a body other than the
planned contact points (a capsule between joints) touched the ground (the plane, a block or the height
map: all there is to touch, the robot not colliding with itself). The limits are judged until a fall (after
it the verdict is "fell" anyway); :attr:`SimulationReport.limit_reasons` names the worst speed and the first
unplanned touch. Torque clipping, contact forces and contact events beyond the planned are reported, not judged.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin
from scipy.ndimage import maximum_filter1d

from ..phases import TimeGrid
from ..result import Result
from ..robots import ROBOTS, Robot, robot_of
from ..terrain import Terrain
from . import DEFAULT_CONTROLLER
from .controllers import make_controller, resolve_controller
from .control import PD_DAMPING_RATIO
from .model import SimModel, plan_model, plan_terrain, set_gains, to_mujoco, to_pinocchio
from .perturbation import Perturbation

#: What "executed" allows (module docstring): final base position (m) and rotation (rad) error at the
#: plan's end, the largest error (s) of a planned take-off or touch-down time, the largest joint speed
#: averaged over :data:`SPEED_WINDOW_S` as a multiple of its velocity limit, and the time (s) a contact
#: point touched the ground where the plan has it in the air.
EXECUTED = {"final_position_m": 0.10, "final_rotation_rad": 0.20, "contact_timing_s": 0.05, "joint_speed_ratio": 1.2,
            "unplanned_touch_s": 0.0}
#: s, the window over which a joint's speed is averaged before it is held to its limit: a motor's limit is
#: its speed under load, not the peak of an impact's ringing.
SPEED_WINDOW_S = 0.01
#: What "fell" means (module docstring): base height above the ground below this share of the plan's
#: lowest, or base tilted from the plan's by more than this (rad).
FALL = {"height_fraction": 0.5, "tilt_rad": 1.0}
#: MuJoCo steps per control period: 4, MuJoCo at 0.25 ms under a 1 kHz controller. At 1 ms, a standing
#: G1's feet chatter and the walk falls where at 0.25 ms neither does (docs/simulation.md).
SUBSTEPS = 4
#: s simulated after the plan's end, holding its last node.
SETTLE_S = 0.5
#: s: a contact point's losses of contact shorter than this are bounces, not take-offs.
CHATTER_S = 0.02

Controller = Callable[[float, np.ndarray, np.ndarray, Result], np.ndarray]


@dataclass
class SimulationReport:
    """What :func:`simulate` measured. ``times`` (S,) every control step's time, ``q`` (S, nq) the
    simulated configuration after it (Pinocchio format); ``node_position_error`` and
    ``node_rotation_error`` (N+1,) the base's error to the plan at each node time; ``figures`` the
    scalar results (:meth:`summary`); ``events`` per contact point, planned and simulated
    (kind, time) pairs; ``gains`` per joint (kp, kd) when a built-in controller ran (its ``stated_gains``);
    ``limit_reasons`` the worst joint speed beyond its limit and the first unplanned touch, in words;
    ``perturbation`` what the simulated world had that the plan's has not (None: nothing); ``controller`` the
    built-in controller that ran (``auto`` resolved; None: the caller's own)."""

    executed: bool
    fell: bool
    failed: list[str]
    figures: dict[str, float]
    times: np.ndarray
    q: np.ndarray
    node_position_error: np.ndarray
    node_rotation_error: np.ndarray
    events: dict[str, dict[str, list[tuple[str, float]]]] = field(default_factory=dict)
    fall_reason: str | None = None
    gains: dict[str, tuple[float, float]] | None = None
    limit_reasons: list[str] = field(default_factory=list)
    perturbation: Perturbation | None = None
    controller: str | None = None

    def summary(self) -> dict[str, Any]:
        """JSON-ready: the verdict, the built-in controller that ran (None: the caller's), the scalar figures and the
        gains (kp, kd per joint, at the first node)."""
        return {"executed": self.executed, "fell": self.fell, "fall_reason": self.fall_reason, "failed": list(self.failed),
                "limit_reasons": list(self.limit_reasons), "controller": self.controller, **self.figures, "gains": self.gains}


def _robot(result: Result) -> Robot:
    if result.robot in ROBOTS or result.robot_spec or (result.robot_urdf and result.contact_frames):
        return robot_of(result)
    raise ValueError(f"robot {result.robot!r} is not a built-in robot and the result keeps no robot spec (URDF, contact points): "
                     "nothing to simulate")


def _base_error(q: np.ndarray, plan_q: np.ndarray) -> tuple[float, float]:
    """(position error m, rotation error rad) of the base of q against plan_q."""
    rotation = pin.Quaternion(*q[3:7][[3, 0, 1, 2]]).matrix()
    reference = pin.Quaternion(*plan_q[3:7][[3, 0, 1, 2]]).matrix()
    return float(np.linalg.norm(q[:3] - plan_q[:3])), float(np.linalg.norm(pin.log3(reference.T @ rotation)))


def _events(signal: np.ndarray, times: np.ndarray, chatter_steps: int = 0) -> list[tuple[str, float]]:
    """("take-off" | "touch-down", time) of a contact signal's changes; gaps of at most ``chatter_steps`` filled."""
    signal = signal.copy()
    if chatter_steps:
        on = np.flatnonzero(signal)
        for a, b in zip(on[:-1], on[1:]):
            if 1 < b - a <= chatter_steps + 1:
                signal[a:b] = True
    changes = np.flatnonzero(signal[1:] != signal[:-1]) + 1
    return [("touch-down" if signal[i] else "take-off", float(times[i])) for i in changes]


def _contact_events(names: tuple[str, ...], in_contact: np.ndarray, grid: TimeGrid, touching: np.ndarray,
                    times: np.ndarray, dt: float) -> tuple[dict, float, int]:
    """Per point, the planned events (where the hold of the node that changes the contact starts, t_k - h_{k-1}/2:
    where the plan's force starts or ends) and the simulated ones (from the plan's first contact state on); the
    largest gap of a planned event to the nearest simulated one of its kind (inf if none), and the count of
    simulated events beyond the planned."""
    events, timing, unplanned = {}, 0.0, 0
    for p, name in enumerate(names):
        planned = _events(in_contact[:, p], grid.hold_starts)
        simulated = _events(np.r_[in_contact[0, p], touching[:, p]], np.r_[grid.times[0], times], int(round(CHATTER_S / dt)))
        events[name] = {"planned": planned, "simulated": simulated}
        for kind, t in planned:
            timing = max(timing, min((abs(ts - t) for kind_s, ts in simulated if kind_s == kind), default=np.inf))
        unplanned += max(0, len(simulated) - len(planned))
    return events, timing, unplanned


def _speed_figures(speeds: np.ndarray, limits: np.ndarray, names: list[str], times: np.ndarray,
                   dt: float) -> tuple[float, float, str | None]:
    """The joints' speeds (S, J), each averaged over every :data:`SPEED_WINDOW_S` window of control steps, against
    their velocity limits (J,) (those not finite or not positive are not held to): (the largest as a multiple of
    its limit, the largest beyond :data:`EXECUTED`'s multiple of it in rad/s (0 within), that joint in words
    where the multiple is beyond, else None)."""
    window = min(max(1, int(round(SPEED_WINDOW_S / dt))), len(speeds))
    held = np.isfinite(limits) & (limits > 0)
    if not held.any() or not window:
        return 0.0, 0.0, None
    total = np.cumsum(np.vstack([np.zeros(speeds.shape[1]), np.abs(speeds)]), axis=0)
    mean = ((total[window:] - total[:-window]) / window)[:, held]  # the window ending at step i + window - 1
    ratio, allowed = mean / limits[held], EXECUTED["joint_speed_ratio"] * limits[held]
    i, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    worst, excess = float(ratio[i, j]), max(0.0, float(np.max(mean - allowed)))
    if worst <= EXECUTED["joint_speed_ratio"]:
        return worst, excess, None
    name = np.asarray(names)[held][j]
    return worst, excess, (f"{name} at {mean[i, j]:.1f} rad/s over the {window * dt * 1e3:g} ms to {times[i + window - 1]:.3f} s, "
                           f"{worst:.2f} times its limit {limits[held][j]:g} rad/s")


def _unplanned_touches(touching: np.ndarray, planned: np.ndarray, names: tuple[str, ...], times: np.ndarray,
                       dt: float) -> tuple[float, str | None]:
    """Contact points (S, P) touching where the plan (S, P) has them in the air, the timing tolerance allowed on
    either side of each planned contact: (the most time one point did, s; the first such touch in words, or None)."""
    slack = int(round(EXECUTED["contact_timing_s"] / dt))
    allowed = maximum_filter1d(planned.astype(np.uint8), size=2 * slack + 1, axis=0, mode="nearest").astype(bool)
    unplanned = touching & ~allowed
    if not unplanned.any():
        return 0.0, None
    seconds = float(unplanned.sum(axis=0).max() * dt)
    i, p = np.argwhere(unplanned)[0]
    return seconds, f"{names[p]} touched the ground at {times[i]:.3f} s, where the plan has it in the air"


def simulate(result: Result, robot: Robot | None = None, controller: Controller | str | None = None, *,
             frequency_hz: float | None = None, damping_ratio: float = PD_DAMPING_RATIO, dt: float = 1e-3,
             substeps: int = SUBSTEPS, settle_s: float = SETTLE_S,
             start: tuple[np.ndarray, np.ndarray] | None = None,
             perturbation: Perturbation | None = None) -> SimulationReport:
    """Run ``result``'s plan in MuJoCo and judge it (module docstring).

    ``robot`` defaults to the result's own (a built-in robot, or rebuilt from the result's robot spec);
    ``controller`` is a callable ``(t, q, v, plan) -> tau`` (:mod:`lietraj.sim.control`), or the name of a
    built-in one (:data:`~lietraj.sim.CONTROLLERS`; None: :data:`~lietraj.sim.DEFAULT_CONTROLLER`, ``auto``)
    built with ``frequency_hz`` (None: its own default) and ``damping_ratio``.
    ``dt`` (s) is the control period, ``substeps`` the MuJoCo steps in each (of dt / substeps).
    ``start`` (q, v), Pinocchio's, replaces the plan's first state as the initial state (a push, an offset).
    ``perturbation`` (:class:`~lietraj.sim.perturbation.Perturbation`) changes the simulated world: masses, friction,
    a push, a sensing delay.
    """
    robot = robot or _robot(result)
    _check_inputs(result, robot, dt, substeps, start)
    model = robot.model
    plan_q, plan_v = np.asarray(result.q, dtype=float), np.asarray(result.v, dtype=float)
    gains, name = None, None
    if controller is None or isinstance(controller, str):
        name = resolve_controller(controller or DEFAULT_CONTROLLER, result)
        controller = make_controller(name, result, robot, frequency_hz, damping_ratio, dt, substeps)
        gains = {model.names[j + 2]: (float(kp), float(kd)) for j, (kp, kd) in enumerate(zip(*controller.stated_gains()))}
    terrain = plan_terrain(result)
    in_contact = np.asarray(result.in_contact, dtype=bool)
    sim = plan_model(result, robot, dt / substeps)
    m, d = sim.model, mujoco.MjData(sim.model)
    perturbed, perturbation = perturbation, perturbation or Perturbation()
    perturbation.apply(m, sim.ground_geoms)
    no_gains = (np.zeros(model.nv - 6), np.zeros(model.nv - 6))
    gains_at = getattr(controller, "gains_at", lambda t: no_gains)
    d.qpos[:], d.qvel[:] = to_mujoco(*(start or (plan_q[0], 0.5 * (plan_v[0] + plan_v[1]))))
    mujoco.mj_forward(m, d)

    grid = result.grid
    node_times, t0 = grid.times, float(grid.times[0])
    steps = int(round((node_times[-1] - t0 + settle_s) / dt))
    effort, speed = model.effortLimit[6:], model.velocityLimit[6:]
    times = t0 + dt * np.arange(1, steps + 1)
    q_log = np.zeros((steps, model.nq))
    touching = np.zeros((steps, len(sim.contact_names)), dtype=bool)
    peak_force = np.zeros(len(sim.contact_names))
    clipped_steps, clipped_joint = 0, np.zeros(len(effort), dtype=int)
    speeds = np.zeros((steps, len(speed)))
    upright = 0  # the steps before a fall: the limits are judged over them (a fallen robot's flailing says nothing)
    speed_excess, fell, reason = 0.0, False, None
    lowest = float(np.min(plan_q[:, 2] - terrain.height(plan_q[:, :2])[0]))  # the plan's base height above the ground

    delay = int(round(perturbation.delay_s / dt))
    sensed = [to_pinocchio(d.qpos, d.qvel)] * (delay + 1)  # the states the controller is given, oldest first
    pushed = perturbation.push is None
    for i in range(steps):
        t = float(d.time + t0)
        if not pushed and t >= perturbation.push[0]:
            d.qvel[:3] += perturbation.push[1]  # the free joint's linear velocity, world frame
            pushed = True
        sensed = sensed[1:] + [to_pinocchio(d.qpos, d.qvel)]
        q, v = sensed[0]
        tau = np.asarray(controller(t, q, v, result), dtype=float)
        kp, kd = (np.asarray(g, dtype=float) for g in gains_at(t))
        if tau.shape != effort.shape or not np.all(np.isfinite(tau)):
            raise ValueError(f"the controller must return {effort.size} finite joint torques, got shape {tau.shape}")
        if kp.shape != effort.shape or kd.shape != effort.shape or not (np.all(kp >= 0) and np.all(kd >= 0)):
            raise ValueError(f"a controller's gains must be {effort.size} non-negative numbers each")
        set_gains(m, kp, kd)
        over = np.abs(tau) > effort  # at the control steps; MuJoCo clips the motor force, PD included, at every step
        clipped_steps += bool(over.any())
        clipped_joint += over
        d.ctrl[:] = tau + kp * q[7:] + kd * v[6:]  # tau at the sensed state, the drive's PD on its own encoders from there
        mujoco.mj_step(m, d, substeps)
        q, v = to_pinocchio(d.qpos, d.qvel)
        q_log[i] = q
        speeds[i] = v[6:]
        speed_excess = max(speed_excess, float(np.max(np.abs(v[6:]) - speed)))
        link = _ground_contacts(m, d, sim, touching[i], peak_force)
        if not fell:
            reason = (f"{m.geom(link).name[5:]} link on the ground at {times[i]:.3f} s" if link is not None
                      else _fall_reason(q, plan_q[grid.node_at(times[i])], terrain, lowest, times[i]))
            fell = reason is not None
        if not np.all(np.isfinite(q)):
            raise ValueError("the simulation diverged (non-finite state)")
        upright += not fell

    node_steps = np.clip(np.round((node_times - t0) / dt).astype(int) - 1, 0, steps - 1)
    errors = np.array([_base_error(q_log[s], plan_q[k]) for k, s in enumerate(node_steps)])
    events, timing, unplanned = _contact_events(sim.contact_names, in_contact, grid, touching, times, dt)
    judged = slice(0, max(upright, 1))
    speed_ratio, speed_beyond, speed_reason = _speed_figures(speeds[judged], speed, list(model.names[2:]), times[judged], dt)
    planned_contact = in_contact[[grid.node_at(t) for t in times[judged]]]
    touch_s, touch_reason = _unplanned_touches(touching[judged], planned_contact, sim.contact_names, times[judged], dt)
    final = errors[-1]
    settled = _base_error(q_log[-1], plan_q[-1])
    figures = {"final_position_m": float(final[0]), "final_rotation_rad": float(final[1]),
               "max_position_m": float(errors[:, 0].max()), "max_rotation_rad": float(errors[:, 1].max()),
               "settled_position_m": settled[0], "settled_rotation_rad": settled[1],
               "contact_timing_s": float(timing), "unplanned_contact_events": unplanned,
               "clipped_step_fraction": clipped_steps / steps, "clipped_joints": int(np.count_nonzero(clipped_joint)),
               "peak_joint_speed_excess_rad_s": max(0.0, speed_excess),
               "joint_speed_ratio": speed_ratio, "joint_speed_excess_rad_s": speed_beyond, "unplanned_touch_s": touch_s,
               "peak_contact_force_n": float(peak_force.max(initial=0.0)),
               "plan_peak_contact_force_n": float(np.linalg.norm(result.forces, axis=-1).max(initial=0.0)),
               "dt_s": dt, "substeps": substeps, "settle_s": settle_s, "steps": steps}
    failed = (["fell"] if fell else []) + [key for key, limit in EXECUTED.items() if not figures[key] <= limit]
    limit_reasons = [why for why in (speed_reason, touch_reason) if why]
    return SimulationReport(not failed, fell, failed, figures, times, q_log, errors[:, 0], errors[:, 1], events, reason, gains,
                            limit_reasons, perturbed, name)


def _check_inputs(result: Result, robot: Robot, dt: float, substeps: int,
                  start: tuple[np.ndarray, np.ndarray] | None) -> None:
    """One clear ValueError for a control period, substep count, plan or start state that :func:`simulate` cannot run."""
    if not (np.isfinite(dt) and 0 < dt <= 1e-3):
        raise ValueError(f"dt must be in (0, 1e-3] s (a 1 kHz controller or finer), got {dt}")
    if not (isinstance(substeps, int) and substeps >= 1):
        raise ValueError(f"substeps must be a whole number of at least 1, got {substeps}")
    model, (n, nq), nv = robot.model, np.shape(result.q), np.shape(result.v)[1]
    if nq != model.nq or nv != model.nv or n < 2:
        raise ValueError(f"the plan has nq={nq}, nv={nv}; robot {robot.name!r} has nq={model.nq}, nv={model.nv}")
    if start is not None and (np.shape(start[0]) != (model.nq,) or np.shape(start[1]) != (model.nv,)):
        raise ValueError(f"start must be (q, v) of shapes ({model.nq},) and ({model.nv},)")


def _ground_contacts(m: mujoco.MjModel, d: mujoco.MjData, sim: SimModel, touching: np.ndarray,
                     peak_force: np.ndarray) -> int | None:
    """Scan MuJoCo's contacts with the ground: mark the contact points touching (``touching``, (P,) bool) and raise
    their ``peak_force`` (N); the first link geom on the ground, or None."""
    point_of = {int(g): p for p, g in enumerate(sim.contact_geoms)}
    links, ground = set(sim.link_geoms.tolist()), set(sim.ground_geoms.tolist())
    wrench, link = np.zeros(6), None
    for c in range(d.ncon):
        pair = (int(d.contact.geom1[c]), int(d.contact.geom2[c]))
        other = pair[1] if pair[0] in ground else pair[0] if pair[1] in ground else None
        if other in point_of:
            touching[point_of[other]] = True
            mujoco.mj_contactForce(m, d, c, wrench)
            peak_force[point_of[other]] = max(peak_force[point_of[other]], float(np.linalg.norm(wrench[:3])))
        elif other in links and link is None:
            link = other
    return link


def _fall_reason(q: np.ndarray, planned: np.ndarray, terrain: Terrain, lowest: float, t: float) -> str | None:
    """Why the base at q has fallen at time t (too low against the plan's ``lowest`` height, or tilted from the
    plan's nearest node ``planned``), or None."""
    height = q[2] - terrain.height(q[:2])[0][0]
    if height < FALL["height_fraction"] * lowest:
        return f"base {height:.3f} m above the ground at {t:.3f} s (the plan's lowest {lowest:.3f})"
    if _tilt(q, planned) > FALL["tilt_rad"]:
        return f"base tilted {_tilt(q, planned):.2f} rad from the plan's at {t:.3f} s"
    return None


def _tilt(q: np.ndarray, plan_q: np.ndarray) -> float:
    """Angle (rad) between the base's z axis and the plan's."""
    up = pin.Quaternion(*q[3:7][[3, 0, 1, 2]]).matrix()[:, 2]
    planned = pin.Quaternion(*plan_q[3:7][[3, 0, 1, 2]]).matrix()[:, 2]
    return float(np.arccos(np.clip(up @ planned, -1.0, 1.0)))


def simulation_summary(result: Result) -> tuple[SimulationReport | None, dict[str, Any]]:
    """The default simulation of ``result`` (``lietraj simulate``'s, ``solve --simulate``'s, a study sweep's):
    (the report, :meth:`SimulationReport.summary`), or (None, ``{"executed": False, "error": why}``) when the
    simulation stops with an error (it diverged)."""
    try:
        report = simulate(result)
    except ValueError as error:
        return None, {"executed": False, "error": str(error)}
    return report, report.summary()
