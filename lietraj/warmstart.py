"""Warm starts (SPEC.md): every node at the start pose, v = a = 0, weight shared by the contacts.

An optional orientation hint turns the base over one phase, and Gaussian noise
can be added reproducibly.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .layout import Layout


def initial_guess(layout: Layout, sigma: float = 0.0, seed: int | None = None) -> np.ndarray:
    """The decision vector (n,) of the warm start of ``layout``'s problem, plus N(0, sigma^2) noise drawn
    from ``seed``. The layout is a transcription's (``Transcription(problem).layout``).

    Base: the start pose in the representation's coordinates; over the hint's
    nodes the base is turned about the hint's world axis (coordinates chosen
    continuous along the hint).
    Contact forces: m g / (points in contact at the node) along z; contact
    positions: the start pose's contact points on the ground.
    """
    t, problem = layout, layout.problem
    model, rep = t.model, t.rep
    z = np.zeros(t.n_variables)
    start = pin.XYZQUATToSE3(problem.start_q[:7])
    data = model.createData()
    pin.framesForwardKinematics(model, data, problem.start_q)
    previous = None
    for k in range(problem.n_nodes):
        pose = start
        angle = None if problem.orientation_hint is None else problem.orientation_hint.angle_at(k)
        hinted = angle is not None
        if hinted:
            turn = pin.exp3(np.asarray(problem.orientation_hint.axis) * angle)
            pose = pin.SE3(turn @ start.rotation, start.translation)
        x = rep.from_pose(pose, previous=previous if hinted else None)
        previous = x
        z[t.base_idx[k]] = x
        z[t.joint_idx[k]] = problem.start_q[7:]
        n_contacts = len(t.force_idx[k])
        for j, index in t.force_idx[k].items():
            z[index] = (0.0, 0.0, problem.weight / n_contacts)
            position = data.oMf[t.frame_ids[j]].translation.copy()
            position[2] = 0.0
            z[t.pos_idx[k][j]] = position
    if sigma:
        z += np.random.default_rng(seed).normal(0.0, sigma, size=z.shape)
    return z
