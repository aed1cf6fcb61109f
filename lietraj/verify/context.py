"""What every check reads: the trajectory, the model, the steps and the scheme, the contact frames, the limits, the phases."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..formulation import check_form
from ..phases import average_weights
from ..problem import FORCE_LIMIT_IN_WEIGHTS
from ..result import Result
from ..robots import Robot
from ..terrain import FRICTION_COEFFICIENT, Terrain


class Context:
    """What every check needs: the model, the step, the contact frames, the limits, the phases."""

    def __init__(self, result: Result, robot: Robot):
        self.result, self.robot = result, robot
        self.model = model = robot.model
        self.data = model.createData()
        if len(result.times) < 2:
            raise ValueError("a trajectory to verify needs at least two nodes")
        self.grid = result.grid  # a phase may have its own step
        self.times, self.n = self.grid.times, len(self.grid.times)
        self.steps, self.node_steps = self.grid.steps, self.grid.holds  # each interval's step, each node's hold
        self.next_weight = average_weights(self.steps)
        if result.q.shape[1] != model.nq or result.v.shape[1] != model.nv:
            raise ValueError(f"trajectory has nq={result.q.shape[1]}, nv={result.v.shape[1]}; robot {robot.name!r} has nq={model.nq}, nv={model.nv}")
        for name in ("q", "v", "a", "tau", "forces"):
            if not np.all(np.isfinite(getattr(result, name))):
                raise ValueError(f"the trajectory's {name} has non-finite entries")
        self.frames = [robot.frame_id(name) for name in result.contact_names]
        self.mass = robot.mass
        self.gravity = np.array(model.gravity.linear)
        weight = self.mass * float(np.linalg.norm(self.gravity))
        mu = getattr(result, "friction_coefficient", None)
        limit = getattr(result, "force_limit", None)
        self.mu = FRICTION_COEFFICIENT if mu is None else float(mu)
        self.force_limit = FORCE_LIMIT_IN_WEIGHTS * weight if limit is None else float(limit)
        self.dynamics = check_form("dynamics", getattr(result, "dynamics", None) or "node")
        integration = check_form("integration", getattr(result, "integration", None) or "euler")  # results from before the option: Euler's
        self.integration, self.trapezoid = integration, integration == "trapezoid"
        self.terrain = Terrain.from_dict({**(getattr(result, "terrain", None) or {}), "friction": self.mu})
        self.contact = np.asarray(result.in_contact, dtype=bool)
        self.forces = np.where(self.contact[..., None], result.forces, 0.0)
        changes = [k for k in range(1, self.n) if not np.array_equal(self.contact[k], self.contact[k - 1])]
        starts = [0] + changes
        self.phases = list(zip(starts, starts[1:] + [self.n - 1]))  # (first node, the next phase's first node)
        self.positions = np.zeros((self.n, len(self.frames), 3))  # contact points by forward kinematics of q
        self.com = np.zeros((self.n, 3))
        for k, q in enumerate(result.q):
            self.positions[k], self.com[k] = points_and_com(self, q)

    def interval_velocities(self) -> np.ndarray:
        """(N, nv) each interval's velocity as the plan's scheme reads it: v_{k+1} (Euler's velocity over
        interval k), or the mean of its ends (v_k + v_{k+1}) / 2 (the trapezoid's, velocities at the nodes)."""
        v = self.result.v
        return 0.5 * (v[:-1] + v[1:]) if self.trapezoid else v[1:]

    def fext(self, q: np.ndarray, forces: np.ndarray) -> pin.StdVec_Force:
        """World-frame forces at the contact points as Pinocchio's joint-local external forces (needs oMi of q)."""
        model, data = self.model, self.data
        out = pin.StdVec_Force()
        out.extend([pin.Force.Zero() for _ in range(model.njoints)])
        for frame_id, force in zip(self.frames, forces):
            if not force.any():
                continue
            frame = model.frames[frame_id]
            joint = frame.parentJoint
            local = data.oMi[joint].rotation.T @ force
            out[joint] = out[joint] + pin.Force(local, np.cross(frame.placement.translation, local))
        return out


def points_and_com(ctx: Context, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions of the contact points (P, 3) and the CoM at q."""
    pin.framesForwardKinematics(ctx.model, ctx.data, q)
    points = np.array([ctx.data.oMf[f].translation for f in ctx.frames]).reshape(-1, 3)
    return points, pin.centerOfMass(ctx.model, ctx.data, q)
