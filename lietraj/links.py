"""The robot's links as the simulator's collision shapes: a capsule between each joint's origin and its child
joint's, and the heights a body clearance keeps their ends above the ground.

One set for both sides of a plan: :mod:`lietraj.sim.model` builds these capsules in MuJoCo, the clearance rows
keep their ends :data:`LINK_RADIUS` + :data:`CLEARANCE_MARGIN` up (on flat ground a capsule's lowest point is
at one of its ends), and the verifier checks ``link_below_ground`` on them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .robots import Robot

#: m, the radius of the capsule each link is taken for, between a joint's origin and its child joint's.
LINK_RADIUS = 0.02
#: m, how far a body clearance keeps those capsules above the ground: room for a controller's tracking error (the
#: Go2 side-flip's knee capsule met the ground in MuJoCo in the crouch with none, not with 2 cm: docs/simulation.md).
CLEARANCE_MARGIN = 0.02


def link_segments(robot: Robot) -> tuple[tuple[int, int], ...]:
    """(parent joint, joint) of each link the robot collides with: every segment between joint origins over 1 mm
    long but those within 2 :data:`LINK_RADIUS` above the sole of a foot on the joint's body at the stance (inside
    the foot, whose contact points touch first: the G1's ankle, pitch to roll joint, ends 0.99 cm above its sole).
    A link past a chain's last joint (a foot, a hand) has only its contact points."""
    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, robot.stance_q)
    pin.updateFramePlacements(model, data)
    soles: dict[int, float] = {}
    for name in robot.contact_points:
        frame = robot.frame_id(name)
        height = data.oMf[frame].translation[2]
        if abs(height) < 1e-3:  # on the ground at the stance
            joint = model.frames[frame].parentJoint
            soles[joint] = min(soles.get(joint, np.inf), height)
    in_foot = {j for j, sole in soles.items() if j > 1 and
               min(data.oMi[j].translation[2], data.oMi[model.parents[j]].translation[2]) - sole < 2 * LINK_RADIUS}
    return tuple((model.parents[j], j) for j in range(2, model.njoints)
                 if np.linalg.norm(model.jointPlacements[j].translation) > 1e-3 and j not in in_foot)


def link_ends(robot: Robot) -> list[int]:
    """The joints whose origins end a link's capsule, sorted."""
    return sorted({j for segment in link_segments(robot) for j in segment})


def clearance_heights(robot: Robot, points: Sequence[str], margin: float = CLEARANCE_MARGIN) -> tuple[float, ...]:
    """m, how high each of ``points`` (joint origins, :meth:`~lietraj.robots.Robot.joint_origin_points`) keeps
    above the ground: :data:`LINK_RADIUS` + ``margin`` at an end of a link's capsule, 0 elsewhere."""
    ends = set(link_ends(robot))
    return tuple(LINK_RADIUS + margin if robot.model.frames[robot.frame_id(p)].parentJoint in ends else 0.0
                 for p in points)
