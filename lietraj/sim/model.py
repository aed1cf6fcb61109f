"""A MuJoCo model of a plan's world, built from the robot's Pinocchio model through ``mujoco.MjSpec``.

One MuJoCo body per Pinocchio joint (Pinocchio has merged the URDF's fixed links into them), in
Pinocchio's joint order, so that MuJoCo's dofs are Pinocchio's: the body frame is the joint frame,
the inertial is Pinocchio's (mass, centre of mass, full inertia about it), the joint axis and
position limits are Pinocchio's, and each joint gets a motor whose force range is its effort
limit (the force is the control plus an optional PD term, see :func:`set_gains`). The root is a free joint. MuJoCo has no velocity limits: the simulation reports them.

Collision geometry: each contact point is a sphere of :data:`CONTACT_RADIUS` whose lowest point is
the contact point when it first touches in the plan; each of the robot's links
(:func:`~lietraj.links.link_segments`) is a capsule of :data:`~lietraj.links.LINK_RADIUS` between
a joint and its child joint (what lets a knee, an elbow or the base hit the ground). The robot does
not collide with itself. The ground is a plane with the terrain's friction, blocks are boxes (sharp
edges, where the plan's terrain blends over ``Terrain.edge``), a height map a MuJoCo heightfield
sampled from ``Terrain.height`` (see :func:`_add_height_map`).

Conversions: MuJoCo stores the base quaternion w, x, y, z and the free joint's linear velocity in
the world frame, Pinocchio x, y, z, w and the base's linear velocity in the base frame; the angular
velocity is in the base frame in both.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from ..result import Result
from ..links import LINK_RADIUS, link_segments
from ..robots import Robot
from ..terrain import FLAT, Terrain

#: m, the radius of each contact point's collision sphere.
CONTACT_RADIUS = 0.01
#: MuJoCo's ratio of the friction's to the normal constraint's impedance: friction as hard as the plan's rigid,
#: non-slipping contacts (with MuJoCo's default 1 the Go2 side-flip's rear feet slid 3 cm apart in its crouch under
#: forces within 0.67 mu; with 10, 5 mm: docs/simulation.md).
IMPRATIO = 10.0
#: Pinocchio's one-dof joints -> (MuJoCo type, axis).
_AXES = {"JointModelRX": (1, 0, 0), "JointModelRY": (0, 1, 0), "JointModelRZ": (0, 0, 1),
         "JointModelPX": (1, 0, 0), "JointModelPY": (0, 1, 0), "JointModelPZ": (0, 0, 1)}
#: m, how far the ground's boxes reach beyond the blocks.
_GROUND_EXTENT = 50.0
#: m, the largest spacing of a height map's heightfield vertices (the map's resolution divided by a whole number).
HFIELD_SPACING = 0.025
#: m, how far the heightfield reaches beyond the map's grid (holding the border's height, as the plan does).
HFIELD_MARGIN = 1.0
#: m, the heightfield's solid depth below its lowest point.
HFIELD_BASE = 0.1


@dataclass
class SimModel:
    """A compiled MuJoCo model and what maps it to the plan: ``contact_geoms`` (P,) the geom id of
    each contact point's sphere, in ``contact_names`` order; ``link_geoms`` the capsules' ids;
    ``ground_geoms`` the ground's ids (plane, boxes or heightfield)."""

    model: mujoco.MjModel
    contact_names: tuple[str, ...]
    contact_geoms: np.ndarray
    link_geoms: np.ndarray
    ground_geoms: np.ndarray


def _joint(model: pin.Model, j: int) -> tuple[mujoco.mjtJoint, np.ndarray]:
    """(MuJoCo joint type, axis in the joint frame) of Pinocchio joint ``j``; ValueError if it has no one-dof twin."""
    joint = model.joints[j]
    kind = joint.shortname()
    if kind in _AXES:
        hinge = kind.startswith("JointModelR")
        return (mujoco.mjtJoint.mjJNT_HINGE if hinge else mujoco.mjtJoint.mjJNT_SLIDE), np.array(_AXES[kind], float)
    if kind in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        hinge = "Revolute" in kind
        return (mujoco.mjtJoint.mjJNT_HINGE if hinge else mujoco.mjtJoint.mjJNT_SLIDE), np.array(joint.extract().axis)
    raise ValueError(f"joint {model.names[j]!r} is a {kind}: the simulation handles one-dof revolute and prismatic joints only")


def _quat_wxyz(rotation: np.ndarray) -> np.ndarray:
    x, y, z, w = pin.Quaternion(rotation).coeffs()
    return np.array([w, x, y, z])


def build_model(robot: Robot, terrain: Terrain = FLAT, contact_names: tuple[str, ...] | None = None,
                touch_q: dict[str, np.ndarray] | None = None, timestep: float = 1e-3) -> SimModel:
    """The MuJoCo model of ``robot`` on ``terrain`` (see the module docstring).

    ``contact_names`` are the points to give spheres (default: the robot's contact points);
    ``touch_q`` maps a point to the configuration (nq,) at which it first touches, whose world vertical
    places its sphere above it (default: the stance). ``timestep`` is MuJoCo's step in s.
    """
    model = robot.model
    contact_names = tuple(robot.contact_points if contact_names is None else contact_names)
    touch_q = touch_q or {}
    if model.joints[1].shortname() != "JointModelFreeFlyer":
        raise ValueError(f"robot {robot.name!r}: the model's first joint is not a free-flyer")
    spec = mujoco.MjSpec()
    spec.modelname = robot.name
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = timestep
    spec.option.gravity = np.array(model.gravity.linear)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = IMPRATIO
    robot_geom = dict(contype=1, conaffinity=0, condim=3)  # touches the ground only; the ground's friction holds

    bodies = {0: spec.worldbody}
    links = {j for _, j in link_segments(robot)}
    for j in range(1, model.njoints):
        placement, inertia = model.jointPlacements[j], model.inertias[j]
        body = bodies[model.parents[j]].add_body(name=model.names[j], pos=placement.translation,
                                                 quat=_quat_wxyz(placement.rotation))
        body.explicitinertial = True
        body.mass = inertia.mass
        body.ipos = inertia.lever
        i = inertia.inertia
        body.fullinertia = [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]
        bodies[j] = body
        if j == 1:
            body.add_freejoint(name=model.names[j])
            continue
        kind, axis = _joint(model, j)
        iq, iv = model.joints[j].idx_q, model.joints[j].idx_v
        low, high = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
        joint = body.add_joint(name=model.names[j], type=kind, axis=axis, armature=model.armature[iv])
        if np.isfinite(low) and np.isfinite(high) and low < high:
            joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            joint.range = [low, high]
        effort = model.effortLimit[iv]
        motor = spec.add_actuator(name=model.names[j], target=model.names[j], trntype=mujoco.mjtTrn.mjTRN_JOINT)
        motor.set_to_motor()
        if np.isfinite(effort) and effort > 0:
            motor.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            motor.forcerange = [-effort, effort]
        segment = placement.translation
        if j in links:
            bodies[model.parents[j]].add_geom(name=f"link_{model.names[j]}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                                              fromto=np.concatenate([np.zeros(3), segment]), size=[LINK_RADIUS, 0, 0],
                                              rgba=[0.6, 0.6, 0.7, 1], **robot_geom)

    data = model.createData()
    for name in contact_names:
        frame = model.frames[robot.frame_id(name)]
        q = np.asarray(touch_q.get(name, robot.stance_q), dtype=float)
        pin.forwardKinematics(model, data, q)
        up = data.oMi[frame.parentJoint].rotation.T @ np.array([0.0, 0.0, CONTACT_RADIUS])
        bodies[frame.parentJoint].add_geom(name=f"contact_{name}", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                                           pos=frame.placement.translation + up, size=[CONTACT_RADIUS, 0, 0],
                                           rgba=[0.9, 0.3, 0.2, 1], **robot_geom)
    _add_ground(spec, terrain)
    compiled = spec.compile()
    ids = lambda prefix: np.array([g for g in range(compiled.ngeom) if (compiled.geom(g).name or "").startswith(prefix)], dtype=int)
    contact_geoms = np.array([mujoco.mj_name2id(compiled, mujoco.mjtObj.mjOBJ_GEOM, f"contact_{n}") for n in contact_names], dtype=int)
    return SimModel(compiled, contact_names, contact_geoms, ids("link_"), ids("ground"))


def check_terrain(terrain: Terrain) -> None:
    """Raise ValueError for a terrain the simulation cannot build (a height map with blocks)."""
    if terrain.height_map is not None and terrain.blocks:
        raise ValueError("the simulation models a height map or blocks, not both")


def _add_ground(spec: mujoco.MjSpec, terrain: Terrain) -> None:
    """A height map's heightfield; else a plane at the lowest ground height, and boxes up to the ground's height on
    every cell of the grid the blocks' edges draw (each cell: the block's height and friction over it, else z = 0
    and the ground's)."""
    check_terrain(terrain)
    ground = dict(contype=0, conaffinity=1, condim=3, priority=1)  # its friction, not the robot's, holds in a contact
    if terrain.height_map is not None:
        _add_height_map(spec, terrain, ground)
        return
    blocks = terrain.blocks
    floor = min([0.0] + [b.height for b in blocks])
    spec.worldbody.add_geom(name="ground_plane", type=mujoco.mjtGeom.mjGEOM_PLANE, pos=[0, 0, floor], size=[0, 0, 1],
                            friction=[terrain.friction, 0.005, 0.0001], rgba=[0.8, 0.8, 0.8, 1], **ground)
    if not blocks:
        return
    edges = [_distinct(np.concatenate([[-_GROUND_EXTENT, _GROUND_EXTENT]] + [b.bounds[a] for b in blocks])) for a in range(2)]
    for x0, x1 in zip(edges[0][:-1], edges[0][1:]):
        for y0, y1 in zip(edges[1][:-1], edges[1][1:]):
            middle = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
            inside = [b for b in blocks if np.all((b.bounds[:, 0] <= middle) & (middle <= b.bounds[:, 1]))]
            height = inside[0].height if inside else 0.0
            friction = inside[0].friction if inside and inside[0].friction is not None else terrain.friction
            if height - floor < 1e-9:
                continue
            half = [(x1 - x0) / 2, (y1 - y0) / 2, (height - floor) / 2]
            spec.worldbody.add_geom(name=f"ground_box_{x0:g}_{y0:g}", type=mujoco.mjtGeom.mjGEOM_BOX, size=half,
                                    pos=[middle[0], middle[1], (height + floor) / 2], friction=[friction, 0.005, 0.0001],
                                    rgba=[0.7, 0.7, 0.6, 1], **ground)


def _distinct(values: np.ndarray, tolerance: float = 1e-9) -> np.ndarray:
    """The sorted values, those within ``tolerance`` of the one before dropped: two blocks that touch (0.425 + 0.175
    and 1.35 - 0.75) share one edge, not two a rounding apart with an empty cell between them."""
    values = np.sort(values)
    return values[np.r_[True, np.diff(values) > tolerance]]


def _add_height_map(spec: mujoco.MjSpec, terrain: Terrain, ground: dict) -> None:
    """The height map as a heightfield: ``Terrain.height`` sampled every resolution / k (the least whole k that
    brings it to :data:`HFIELD_SPACING` or below, so the map's nodes are vertices) over the map's grid and
    :data:`HFIELD_MARGIN` beyond it, where the plan holds the border's height; beyond that there is no ground
    (the plan keeps over the grid: the problem checks its stances are). MuJoCo's surface is linear over each
    cell's two triangles; the spline between the vertices differs from it by O(spacing^2)."""
    height_map = terrain.height_map
    step = height_map.resolution / np.ceil(height_map.resolution / HFIELD_SPACING - 1e-9)
    margin = step * np.ceil(HFIELD_MARGIN / step - 1e-9)
    (x0, x1), (y0, y1) = height_map.bounds + np.array([-margin, margin])
    x = np.linspace(x0, x1, int(round((x1 - x0) / step)) + 1)
    y = np.linspace(y0, y1, int(round((y1 - y0) / step)) + 1)
    grid_x, grid_y = np.meshgrid(x, y)  # (len(y), len(x)): MuJoCo's rows run along y, its columns along x
    heights = terrain.height(np.stack([grid_x.ravel(), grid_y.ravel()], axis=1))[0].reshape(grid_x.shape)
    low = heights.min()
    elevation = max(heights.max() - low, 1e-6)  # MuJoCo scales data in [0, 1] by it (and refuses 0)
    spec.add_hfield(name="height_map", nrow=len(y), ncol=len(x), size=[(x1 - x0) / 2, (y1 - y0) / 2, elevation, HFIELD_BASE],
                    userdata=((heights - low) / elevation).ravel().tolist())
    spec.worldbody.add_geom(name="ground_height_map", type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="height_map",
                            pos=[(x0 + x1) / 2, (y0 + y1) / 2, low], friction=[terrain.friction, 0.005, 0.0001],
                            rgba=[0.7, 0.7, 0.6, 1], **ground)


def plan_terrain(result: Result) -> Terrain:
    """The plan's ground: the result's terrain, with the result's friction coefficient where it has one."""
    friction = {"friction": result.friction_coefficient} if result.friction_coefficient else {}
    return Terrain.from_dict({**(result.terrain or {}), **friction})


def plan_model(result: Result, robot: Robot, timestep: float) -> SimModel:
    """The MuJoCo model of ``result``'s world (:func:`plan_terrain`): a sphere for each of its contact points, placed
    at the configuration where the plan first has that point touch."""
    q, in_contact = np.asarray(result.q, dtype=float), np.asarray(result.in_contact, dtype=bool)
    touch_q = {name: q[int(np.argmax(in_contact[:, p]))] for p, name in enumerate(result.contact_names) if in_contact[:, p].any()}
    return build_model(robot, plan_terrain(result), tuple(result.contact_names), touch_q, timestep)


def set_gains(model: mujoco.MjModel, kp: np.ndarray, kd: np.ndarray) -> None:
    """Each motor's force becomes ctrl - kp_j (joint position) - kd_j (joint velocity), clipped at the effort
    limit: a PD loop in the drive, run at MuJoCo's every step with its damping integrated implicitly
    (``implicitfast``), stable at gains where a torque held over a 1 ms control period is not
    (docs/simulation.md)."""
    model.actuator_biastype[:] = mujoco.mjtBias.mjBIAS_AFFINE
    model.actuator_biasprm[:, :3] = 0.0
    model.actuator_biasprm[:, 1] = -np.asarray(kp, dtype=float)
    model.actuator_biasprm[:, 2] = -np.asarray(kd, dtype=float)


def to_mujoco(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio's (q, v) as MuJoCo's (qpos, qvel)."""
    rotation = pin.Quaternion(q[6], q[3], q[4], q[5]).normalized().matrix()
    qpos = np.concatenate([q[:3], [q[6], q[3], q[4], q[5]], q[7:]])
    qvel = np.concatenate([rotation @ v[:3], v[3:]])
    return qpos, qvel


def to_pinocchio(qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's (qpos, qvel) as Pinocchio's (q, v)."""
    w, x, y, z = qpos[3:7]
    rotation = pin.Quaternion(w, x, y, z).normalized().matrix()
    q = np.concatenate([qpos[:3], [x, y, z, w], qpos[7:]])
    v = np.concatenate([rotation.T @ qvel[:3], qvel[3:]])
    return q, v
