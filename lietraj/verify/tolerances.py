"""What each check of :func:`lietraj.verify.verify` is held to, and the rollout's settings."""

from __future__ import annotations

import numpy as np

#: What each physical check's maximum is held to; a larger value fails verification.
#: Units: N or N m (forces, torques), m, rad, m/s, rad/s. Why each value: docs/verification.md.
TOLERANCES = {
    # at the nodes
    "base_wrench": 1e-2,  # N or N m left on the unactuated base
    "torque_excess": 1e-2,  # N m beyond the effort limit
    "torque_mismatch": 1e-2,  # N m between the stored torques and inverse dynamics
    "friction_excess": 1e-2,  # N outside the friction pyramid (or pulling the ground)
    "force_bound_excess": 1e-2,  # N beyond the force limit
    "contact_height": 1e-4,  # m off the ground (the terrain) for a point in contact
    "contact_on_edge": 5e-3,  # m between the terrain's height under a point in contact and the sharp blocks' (the simulator's)
    "slip": 1e-4,  # m of horizontal move of a point in contact between two nodes
    "creep": 1e-4,  # m of horizontal move of a point in contact from where it touched down, over its stance
    "force_off_contact": 1e-2,  # N of a recorded force on a point at a node it is not in contact at
    "position_mismatch": 1e-4,  # m between a recorded contact-point position and where q puts the point
    "penetration": 1e-4,  # m of a contact point below the ground
    "body_below_ground": 1e-4,  # m of a joint origin below the ground
    "link_below_ground": 1e-4,  # m of a link's capsule (LINK_RADIUS about its joint origins) below the ground
    "joint_position_excess": 1e-3,  # rad (or m) beyond a joint position limit
    "joint_velocity_excess": 1e-3,  # rad/s (or m/s) beyond a joint velocity limit
    "velocity_integration": 1e-4,  # m/s or rad/s: v_{k+1} - v_k - h a_k
    "joint_integration": 1e-4,  # rad: s_{k+1} - s_k - h v_{k+1} for the joints
    # boundaries
    "start_position": 1e-3,  # m between the first base position and the start
    "start_rotation": 1e-2,  # rad: base orientation and joints at the first node against the start
    "target_position": 1e-2,  # m between the last base position and the target
    "target_rotation": 5e-2,  # rad: base orientation and joints at the last node against the target
    "end_velocity": 1e-3,  # m/s or rad/s of any velocity at the first and last node
    # beyond the grid: centroidal consistency
    "linear_momentum": 0.2,  # m/s: CoM velocity gained beyond the impulse of gravity and the forces, per phase
    "angular_momentum": 0.2,  # rad/s: angular momentum about the CoM beyond the forces' moment, over I_G, per phase
    "com_acceleration": 2.0,  # m/s^2 (0.2 g): CoM acceleration from q alone against gravity and the forces, per node
    "ballistic_flight": 1e-2,  # m: CoM from q alone against the best free-fall parabola of each flight phase
    # beyond the grid: each flight phase rolled out at h/10 from its start, joints tracked, base free
    "rollout_base_position": 2e-2,  # m
    "rollout_base_rotation": 5e-2,  # rad
    "rollout_com": 2e-2,  # m
    "rollout_contact_points": 5e-2,  # m, the largest over the contact points
}

#: The representation's discretisation drift (m, rad over a phase): reported, compared with
#: these (``drift_within_threshold``), never a verification failure.
DRIFT_THRESHOLD = {"drift_position_m": 1e-2, "drift_rotation_rad": 2e-2}

#: Target reached (task success) when the final base pose is within these of the target (m, rad).
TARGET_TOLERANCE = {"position_m": TOLERANCES["target_position"], "rotation_rad": TOLERANCES["target_rotation"]}

#: RK4 steps per node interval in the rollout (h / ROLLOUT_SUBSTEPS each); even, so that the
#: switches of the centred hold at t_k + h/2 fall on a step.
ROLLOUT_SUBSTEPS = 10

#: The rollout's joint tracking: the joints' error to the plan decays critically damped at this rate
#: (rad/s; a 10 Hz position loop). Stable under RK4 at h / ROLLOUT_SUBSTEPS for h up to 0.1 s.
TRACKING_RATE = 2 * np.pi * 10.0
