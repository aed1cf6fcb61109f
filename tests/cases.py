"""Shared cases of the transcription tests: small problems that hold every constraint kind, random states."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pinocchio as pin
from fd import jacobian_fd

from lietraj import Costs, Formulation, Phase, Target, build_problem, load_robot
from lietraj.problem import SuccessSpec
from lietraj.terrain import Block, HeightMap, Terrain
from lietraj.transcription import Transcription

#: The small built-in robot (milliseconds) and the three study robots.
ROBOTS = ("tiny", "go2", "g1", "talos")


@functools.cache
def robot(name):
    return load_robot(name)


#: Terrain for the derivative tests: a smooth height map over [-2, 2]^2 and two blocks with wide edges
#: (0.4 m) and their own friction, so that random states put contact and free points where the height's
#: gradient and second derivatives and the friction's gradient are all non-zero.
_grid = np.linspace(-2.0, 2.0, 17)
TEST_TERRAIN = Terrain(
    [Block((0.3, 0.2), (0.6, 0.8), 0.15, friction=0.5), Block((-0.5, -0.4), (0.5, 0.6), -0.1, friction=1.2)],
    HeightMap(0.1 * np.sin(2.0 * _grid[:, None]) * np.cos(1.5 * _grid[None, :]) + 0.05 * _grid[:, None], (-2.0, -2.0), 0.25),
    friction=0.8, edge=0.4,
)

#: The terrains of the transcription tests: flat ground (the flat-ground kinds' rows) and TEST_TERRAIN (the terrain kinds').
TERRAINS = ("flat", "terrain")


def small_problem(robot_name: str, representation: str, terrain: str = "flat"):
    """Five nodes that hold every constraint kind of the terrain: all contacts, one group, flight, all
    contacts; with the whole-body clearance, so the clearance rows hold free contact points and joint
    origins, an upside-down row and flip-plane rows (about a tilted axis). Its phases have steps of their own (0.05, 2 x 0.025, 0.03 s
    nominal), so that every row that reads a step reads unequal ones, and the last two phases' durations
    are decisions (a step variable per interval, rows holding them equal, a total-duration row), so that
    every row that reads a step has its columns on them, at a phase's edge on two phases' (the torque-rate rows
    per second there, per step h_k in the first phase); its feet keep their independent contact rows (``no_turn``
    among them), and its points leave the ground at rest (``rest_slip``); its friction rows use 80 % of mu (``friction_share``).
    On TEST_TERRAIN the stance is not checked (the rows' derivatives are the point here)."""
    r = robot(robot_name)
    groups = tuple(r.contact_groups)
    phases = [Phase(groups, 0.05), Phase(groups[:1], (0.04, 0.06), h=0.025), Phase((), (0.02, 0.04), h=0.03)]
    problem = build_problem(r, representation, phases, h=0.05, target=Target((0.1, 0.0, 0.0)), costs=Costs(w_q=0.3, w_a=0.2),
                            formulation=Formulation(contact_rows="independent", take_off="at_rest"), force_rate=100.0, torque_rate=10.0, body_clearance=True,
                            upside_down_phase=1, success=SuccessSpec(flip_axis=(0.0, 0.6, 0.8)), flip_tilt=0.3,
                            total_duration=(0.1, 0.14), friction_share=0.8)
    return problem if terrain == "flat" else dataclasses.replace(problem, terrain=TEST_TERRAIN)


def rest_problem(robot_name: str, representation: str):
    """A short hop whose points leave and meet the ground at rest (``take_off`` and ``touch_down`` "at_rest"): the
    rest_slip rows of both events, and the clearance rows bounded at 0 on either side of the flight."""
    r = robot(robot_name)
    groups = tuple(r.contact_groups)
    phases = [Phase(groups, 0.05), Phase((), 0.05, h=0.025), Phase(groups, 0.05)]
    return build_problem(r, representation, phases, h=0.05, target=Target((0.05, 0.0, 0.0)),
                         formulation=Formulation(take_off="at_rest", touch_down="at_rest"))


def trapezoid_problem(robot_name: str, representation: str):
    """The small problem under the trapezoidal integration with the node dynamics it needs (its free
    durations kept: every trapezoid row has its duration columns)."""
    return small_problem(robot_name, representation).with_formulation(dynamics="node", integration="trapezoid")


@functools.cache
def small_transcription(robot_name: str, representation: str, terrain: str = "flat") -> Transcription:
    return Transcription(small_problem(robot_name, representation, terrain))


def random_pose(rng: np.random.Generator, spread: float) -> pin.SE3:
    """exp6 of N(0, spread^2) with the rotation angle capped at 1.2 rad: the pose differences of the
    boundary and integration rows (at most 2.4 rad) then stay away from angle pi, where Pinocchio's log3 has round-off
    of ~1e-15 / (pi - angle)^2 that central differences divide by their step (tests/test_representations.py
    covers angles near pi with a step adapted to that)."""
    xi = rng.normal(scale=spread, size=6)
    angle = np.linalg.norm(xi[3:])
    if angle > 1.2:
        xi[3:] *= 1.2 / angle
    return pin.exp6(xi)


def random_state(t: Transcription, seed: int, spread: float) -> np.ndarray:
    """A decision vector with joints near stance (+- spread), random base pose, twists, forces."""
    rng = np.random.default_rng(seed)
    lay = t.layout
    z = rng.normal(scale=spread, size=t.n_variables)
    stance = t.problem.robot.stance_q[7:]
    low, high = lay.model.lowerPositionLimit[7:], lay.model.upperPositionLimit[7:]
    for k in range(t.problem.n_nodes):
        z[lay.joint_idx[k]] = np.clip(stance + spread * rng.normal(size=lay.nj), low, high)
        z[lay.base_idx[k]] = lay.rep.from_pose(random_pose(rng, spread / 2))
        if lay.nx == 7:
            z[lay.base_idx[k]][3:] *= rng.uniform(0.5, 2.0)
        for index in lay.force_idx[k].values():
            z[index] = rng.normal(scale=100.0, size=3)
    z[lay.step_idx] = rng.uniform(*t.problem.free_step_bounds.T)  # each its own: the rows that hold them equal are tested too
    return z


def rows_of_label(t: Transcription, label: str) -> np.ndarray:
    return np.concatenate([np.arange(row.start, row.stop) for row in t.rows_of(label)])


def fd_jacobian(t: Transcription, z: np.ndarray) -> np.ndarray:
    return jacobian_fd(lambda y: t.constraints(y, np.zeros(t.n_constraints)), z, eps=1e-6)
