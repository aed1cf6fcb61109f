"""Warm starts (the study's: docs/study-settings.md): every node at the start pose, v = a = 0, weight shared by the contacts.

An optional orientation hint turns the base over one phase, and Gaussian noise
can be added reproducibly.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .formulation import WARM_START_FLIGHTS, check_form  # noqa: F401 (WARM_START_FLIGHTS: lietraj.warmstart's name)
from .layout import Layout
from .phases import node_steps
from .problem import Problem
from .result import Result


#: How a quaternion representation's warm start picks each node's sign (q and -q are the same rotation):
#: ``hemisphere``, w >= 0 at every node; ``continuous``, the sign nearest the node before's along a hint.
QUATERNION_SIGNS = ("hemisphere", "continuous")



def ballistic_flights(problem: Problem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per node: the base's lift (N+1,) over a flight's free-fall parabola, and the world linear (N+1, 3) and
    angular (N+1, 3) velocity of the interval ending at the node (semi-implicit Euler's v_{k+1}): the fall's
    mean vertical velocity over it, and the orientation hint's turn over it divided by its step."""
    n, times, g = problem.n_nodes, problem.times, 9.81
    lift, linear, angular = np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3))
    airborne = ~problem.in_contact().any(axis=1)
    k = 1
    while k < n - 1:
        if not airborne[k]:
            k += 1
            continue
        last = k
        while last + 1 < n and airborne[last + 1]:
            last += 1
        off, down = k - 1, min(last + 1, n - 1)
        duration = times[down] - times[off]
        tau = times[off:down + 1] - times[off]
        lift[off:down + 1] = 0.5 * g * tau * (duration - tau)
        middle = 0.5 * (tau[1:] + tau[:-1])
        linear[off + 1:down + 1, 2] = g * (0.5 * duration - middle)
        k = last + 1
    hint = problem.orientation_hint
    if hint is not None and hint.ramp and hint.last > hint.first:
        turn = hint.angle / (hint.last - hint.first)
        for k in range(hint.first + 1, hint.last + 1):
            angular[k] = np.asarray(hint.axis) * turn / (times[k] - times[k - 1])
    return lift, linear, angular


def initial_guess(layout: Layout, sigma: float = 0.0, seed: int | None = None, quaternion_sign: str = "hemisphere",
                  flight: str | None = None) -> np.ndarray:
    """The decision vector (n,) of the warm start of ``layout``'s problem, plus N(0, sigma^2) noise drawn
    from ``seed``. The layout is a transcription's (``Transcription(problem).layout``).

    Base: the start pose in the representation's coordinates (on terrain that is
    not flat, moved towards the target by :func:`terrain_shares`); over the hint's
    nodes the base is turned about the hint's world axis (coordinates chosen
    continuous along the hint, except the quaternion's sign, which follows
    ``quaternion_sign``, :data:`QUATERNION_SIGNS`).
    Contact forces: m g / (points in contact at the node) along z; contact
    positions: on flat ground the start pose's contact points on the ground; on
    other terrain (:func:`terrain_contact_positions`) the start stance's, the target
    stance's or between them, moved vertically onto the surface, with the base moved
    along with them (so that the kinematics rows of the contact nodes nearly hold).
    With ``problem.formulation.warm_start_contacts == "frame"`` (the paper's reference code's) instead: each force
    m g / (points in contact) along its contact frame's own z axis at the node's warm-start pose, and
    every contact position at the world's origin (:data:`lietraj.problem.WARM_START_CONTACTS`).
    With ``flight`` (:data:`WARM_START_FLIGHTS`; None: the problem's ``formulation.warm_start_flight``) ``turning`` the
    base gets the hint's angular velocity, with ``ballistic`` also each flight's lift and vertical velocity
    (:func:`ballistic_flights`), in the base frame of the interval's first node, and the accelerations
    between those velocities (v_{k+1} = v_k + hbar_k a_k).
    """
    if quaternion_sign not in QUATERNION_SIGNS:
        raise ValueError(f"quaternion_sign must be one of {', '.join(QUATERNION_SIGNS)}, got {quaternion_sign!r}")
    t, problem = layout, layout.problem
    flight = problem.formulation.warm_start_flight if flight is None else check_form("warm_start_flight", flight)
    continuous = not (t.rep.double_cover and quaternion_sign == "hemisphere")
    model, rep = t.model, t.rep
    z = np.zeros(t.n_variables)
    start = pin.XYZQUATToSE3(problem.start_q[:7])
    data = model.createData()
    pin.framesForwardKinematics(model, data, problem.start_q)
    on_terrain = base_share = None
    if not problem.terrain.flat:
        point_share, base_share = terrain_shares(layout)
        on_terrain = terrain_contact_positions(layout, point_share)
        displacement = problem.target_q[:3] - problem.start_q[:3]
    frame_contacts, frame_data = problem.formulation.warm_start_contacts == "frame", model.createData()
    previous = None
    lift, linear, angular = ballistic_flights(problem)
    if flight != "ballistic":
        lift[:], linear[:] = 0.0, 0.0
    rotations = []
    for k in range(problem.n_nodes):
        pose = start if base_share is None else pin.SE3(start.rotation, start.translation + base_share[k] * displacement)
        pose = pin.SE3(pose.rotation, pose.translation + [0.0, 0.0, lift[k]])
        angle = None if problem.orientation_hint is None else problem.orientation_hint.angle_at(k)
        hinted = angle is not None
        if hinted:
            turn = pin.exp3(np.asarray(problem.orientation_hint.axis) * angle)
            pose = pin.SE3(turn @ start.rotation, pose.translation)
        x = rep.from_pose(pose, previous=previous if hinted and continuous else None)
        previous = x
        rotations.append(pose.rotation)
        z[t.base_idx[k]] = x
        z[t.joint_idx[k]] = problem.start_q[7:]
        n_contacts = len(t.force_idx[k])
        if frame_contacts and n_contacts:
            pin.framesForwardKinematics(model, frame_data, np.concatenate([pin.SE3ToXYZQUAT(pose), problem.start_q[7:]]))
        for j, index in t.force_idx[k].items():
            z[index] = (0.0, 0.0, problem.weight / n_contacts)
            if frame_contacts:  # the reference code's: along the frame's own z at this node's pose, every position at 0
                z[index] = frame_data.oMf[t.frame_ids[j]].rotation[:, 2] * (problem.weight / n_contacts)
                z[t.pos_idx[k][j]] = 0.0
                continue
            if on_terrain is None:
                position = data.oMf[t.frame_ids[j]].translation.copy()
                position[2] = 0.0
            else:
                position = on_terrain[k, j]
            z[t.pos_idx[k][j]] = position
    z[t.step_idx] = problem.steps[problem.free_intervals]
    if flight != "still":
        v = np.zeros((problem.n_nodes, model.nv))
        for k in range(1, problem.n_nodes):  # interval k - 1's velocity, in its first node's base frame
            v[k, :3], v[k, 3:6] = rotations[k - 1].T @ linear[k], rotations[k - 1].T @ angular[k]
        a = np.vstack([np.diff(v, axis=0) / node_steps(problem.steps)[:-1, None], np.zeros((1, model.nv))])
        z[t.vel_idx], z[t.acc_idx] = v, a
    return with_noise(z, sigma, seed)


def with_noise(z: np.ndarray, sigma: float, seed: int | None) -> np.ndarray:
    """z plus N(0, sigma^2) noise drawn from ``seed`` (the same vector for the same seed), in place."""
    if sigma:
        z += np.random.default_rng(seed).normal(0.0, sigma, size=z.shape)
    return z


def terrain_shares(layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    """How far along from the start stance to the target stance the warm start on terrain puts each contact
    point and the base: (N+1, P) per point in contact (0 elsewhere) and (N+1,) for the base.

    Each run of nodes a point is in contact at takes 0 if it holds the first node, 1 if it holds the last
    (where the boundaries fix it: a guess at the start's would have to cross a block's edge or a pit to get
    there), else its middle time over the motion's; the base takes the mean over the points in contact at its
    node, and in flight the share interpolated in time between the contact nodes around it."""
    last = layout.n_nodes - 1
    point_share = np.zeros((layout.n_nodes, len(layout.points)))
    for j in range(len(layout.points)):
        padded = np.concatenate([[False], layout.active[:, j], [False]]).astype(int)
        for first, stop in zip(np.flatnonzero(np.diff(padded) == 1), np.flatnonzero(np.diff(padded) == -1)):
            point_share[first:stop, j] = 0.0 if first == 0 else 1.0 if stop - 1 == last else 0.5 * (first + stop - 1) / last
    touching = layout.active.any(axis=1)
    nodes = np.arange(layout.n_nodes)
    mean = point_share.sum(axis=1) / np.maximum(layout.active.sum(axis=1), 1)
    base_share = np.interp(nodes, nodes[touching], mean[touching]) if touching.any() else nodes / max(last, 1)
    return point_share, base_share


def terrain_contact_positions(layout: Layout, point_share: np.ndarray) -> np.ndarray:
    """(N+1, P, 3) warm-start contact positions on terrain: each point's place at the start and target stances
    mixed by ``point_share`` (:func:`terrain_shares`), then moved vertically onto the surface."""
    problem, model = layout.problem, layout.model
    data = model.createData()
    ends = []
    for q in (problem.start_q, problem.target_q):
        pin.framesForwardKinematics(model, data, q)
        ends.append(np.array([data.oMf[f].translation for f in layout.frame_ids]))
    positions = (1 - point_share[..., None]) * ends[0] + point_share[..., None] * ends[1]
    flat = positions.reshape(-1, 3)
    flat[:, 2] = problem.terrain.height(flat[:, :2])[0]
    return positions


def warm_start_durations(problem: Problem, trajectory: Result) -> tuple[np.ndarray, np.ndarray]:
    """The free phases' durations to start from and the node times (N+1,) they give: the trajectory's
    durations, where it records one per phase of the problem (e.g. a solution on a coarser grid; Ipopt
    moves a start outside a range into it), else the nominal ones."""
    recorded = trajectory.phase_durations
    if not problem.free_durations:
        return np.zeros(0), problem.times
    if recorded is None or len(recorded) != len(problem.phase_intervals):
        durations = problem.nominal_durations
    else:
        durations = np.array([recorded[free.phase] for free in problem.free_durations])
    return durations, np.concatenate([[0.0], np.cumsum(problem.steps_of(durations))])


def check_warm_start(problem: Problem, trajectory: Result) -> None:
    """Raise ValueError unless ``trajectory`` can warm-start ``problem``: the same robot size, the contact
    points the problem puts in contact, the same duration (at :func:`warm_start_durations`)."""
    nq = problem.robot.model.nq
    if trajectory.q.shape[1] != nq:
        raise ValueError(f"the warm-start trajectory has nq={trajectory.q.shape[1]}; robot {problem.robot.name!r} has nq={nq}")
    touching = problem.in_contact().any(axis=0)
    missing = [p for p, used in zip(problem.points, touching) if used and p not in trajectory.contact_names]
    if missing:
        names = ", ".join(trajectory.contact_names) or "none"
        raise ValueError(f"the warm-start trajectory has no contact point {', '.join(missing)} (it has {names})")
    duration, lasts = warm_start_durations(problem, trajectory)[1][-1], trajectory.times[-1] - trajectory.times[0]
    if not np.isclose(lasts, duration, atol=1e-6):
        raise ValueError(f"the warm-start trajectory lasts {lasts:.6g} s; the problem lasts {duration:.6g} s")


def guess_from_trajectory(layout: Layout, trajectory: Result) -> np.ndarray:
    """The decision vector (n,) of ``layout``'s problem taken from a trajectory of the same robot, contact
    points and duration, resampled onto this problem's nodes: e.g. a solution at a coarser step, to start
    a finer grid near it (grid refinement), or another representation's solution.

    At each node time: the configuration interpolated on the configuration manifold between the
    trajectory's two nodes around it and v linearly; a from the differences of those v (so that
    v_{k+1} = v_k + hbar_k a_k holds: between two of the trajectory's nodes that is the earlier node's a) and
    the contact forces held likewise from the earlier node (from the later one where the earlier has
    the point off the ground); the contact positions by forward kinematics. The base is written in this
    problem's representation, each node's coordinates the nearest the previous node's (a flip's turn
    stays continuous).
    """
    problem, model, rep = layout.problem, layout.model, layout.rep
    check_warm_start(problem, trajectory)
    durations, own_times = warm_start_durations(problem, trajectory)
    times, names = np.asarray(trajectory.times, dtype=float), list(trajectory.contact_names)
    column = {j: names.index(layout.points[j]) for j in np.flatnonzero(layout.active.any(axis=0))}
    forces, touching = np.asarray(trajectory.forces), np.asarray(trajectory.in_contact)
    node_times = times[0] + own_times
    earlier = np.clip(np.searchsorted(times, node_times + 1e-9, side="right") - 1, 0, len(times) - 2)
    share = np.clip((node_times - times[earlier]) / (times[earlier + 1] - times[earlier]), 0.0, 1.0)
    v = (1 - share)[:, None] * trajectory.v[earlier] + share[:, None] * trajectory.v[earlier + 1]
    a = np.vstack([np.diff(v, axis=0) / node_steps(problem.steps_of(durations))[:-1, None], trajectory.a[-1:]])
    data = model.createData()
    z = np.zeros(layout.n_variables)
    z[layout.step_idx] = problem.steps_of(durations)[problem.free_intervals]
    previous = None
    for k, (i, u) in enumerate(zip(earlier, share)):
        q = pin.interpolate(model, trajectory.q[i], trajectory.q[i + 1], u)
        previous = rep.from_pose(pin.XYZQUATToSE3(q[:7]), previous=previous)
        z[layout.base_idx[k]] = previous
        z[layout.joint_idx[k]] = q[7:]
        z[layout.vel_idx[k]], z[layout.acc_idx[k]] = v[k], a[k]
        pin.framesForwardKinematics(model, data, q)
        for j, index in layout.force_idx[k].items():
            c = column[j]
            z[index] = forces[i, c] if u < 1.0 and (touching[i, c] or u == 0.0) else forces[i + 1, c]
            z[layout.pos_idx[k][j]] = data.oMf[layout.frame_ids[j]].translation
    return z
