"""Out of reach, said at once: whether a flip's take-off and touch-down can carry the momentum its flight needs.

Before a flip's solve, :func:`flip_reach` bounds by small linear programmes (:mod:`lietraj.reach_lp`, scipy's HiGHS) the most vertical
momentum, and angular momentum about the flip axis, that the joint speed limits and contact force limits let
the robot leave the ground and land with, against what the flight needs; :func:`check_reach` raises ValueError
with one line when even the best is short (``lietraj solve``: exit 2). No solve; about half a second.

**What the flight needs** (:class:`FlightNeeds`), on the problem's nodes: K the last in contact before the
flight, L the first after it, h_k the steps, hbar_k = (h_{k-1} + h_k) / 2. In flight only gravity acts, so in
the transcription's semi-implicit Euler the centre of mass rises dz = v0 D1 - g D2 (D1 = t_L - t_K,
D2 = sum_k h_k sum_{K<j<=k} hbar_j) and lands at v0 - g S (S = sum of the flight nodes' hbar). The base turns
2 pi less the most tilt into the turn the two stances give (their poses, below), over D1, at a rate about the
axis of at most L_a / I_low + W: I_low the least 1 / a.I^-1 a of the locked composite inertia I about the
centre of mass (over the poses and a search over the joint ranges), W the most rate the joints' motion adds
(sum_j |a.I^-1 B_j| times j's speed limit, B the joints' columns of the centroidal momentum matrix). Each need
is less the verifier's tolerance on the momentum (0.2 m/s, 0.2 rad/s times I_low: a plan that verifies may
miss it by that much), and the other side is taken at its lowest centre of mass and most tilt, one grid step
beyond the grid's.

**What the limits give**, at a pose q with the contact points on their stance spots: the velocity v of node K
(at landing, of node L + 1) keeps them at rest (J_c(q) v = 0: the stance holds them still over that interval),
every joint within its speed limit; node K's (L's) contact forces f, each within the force limit and the
friction pyramid, add the impulse hbar (sum f - m g, sum r x f), as the transcription's dynamics let them (the
verified plans take much of their take-off there: the G1 back-flip all its vertical speed). The LP maximises
t with the flight's momentum (A_g(q) v plus or minus the impulse) at least t times each need. The poses
(:func:`stance_poses`): the base raised or lowered, tilted about the axis and shifted along the travel from
the stance's pose, the joints by inverse kinematics holding the contact points, within the joint limits and
the clearance points above the ground. t is the best pose's, the smaller of take-off and touch-down; the
``joints_ratio`` is the same with no impulse (hbar -> 0): a take-off with the feet at rest to the end.

**Assumptions**: joint torques and their inertia are not counted (only speeds and forces); the force bound is
relaxed to f_z <= F and the cone to the pyramid (supersets); the flight's angular momentum is taken along the
axis (a symmetric robot's planar flip); node K + 1's momentum is read at node K's pose; the poses are a grid
and I_low and W come from a search, not a proof. Contact points on one line (two point feet) let the base pivot
about it with no joint moving: that side's t is the cap, and the other side judges. On the flip matrix no flip that verifies gets t below 2.7
(docs/verification.md, "Out of reach, said at once").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import minimize

from .problem import Problem
from .reach_lp import first_best, stance_programmes
from .verify.tolerances import TOLERANCES

#: The stance poses' grid: base height (fractions of its height above the contact points), tilt about the
#: axis (rad) and shift along the travel (fractions of that height).
HEIGHTS = np.linspace(-0.6, 0.3, 7)
TILTS = np.linspace(-1.3, 1.3, 11)
SHIFTS = np.linspace(-0.5, 0.5, 5)
#: How near (m) inverse kinematics must bring each contact point to its stance spot, and its iterations.
IK_TOLERANCE = 1e-4
IK_ITERATIONS = 20
#: The iterations of the search for the least effective inertia, from the stance pose that has the least.
INERTIA_SEARCH = 50


@dataclass(frozen=True)
class FlightNeeds:
    """The flip's flight: the axis (unit, world) and the turn's sign, and the discrete flight's sums ``d1`` (s),
    ``d2`` (s^2), ``fall`` (s); ``inertia`` (kg m^2) and ``joint_rate`` (rad/s): I_low and W (module docstring)."""

    axis: np.ndarray
    sign: float
    d1: float
    d2: float
    fall: float
    inertia: float
    joint_rate: float

    def rise_speed(self, dz: float, gravity: float) -> float:
        """The vertical speed (m/s) at take-off that rises the centre of mass by ``dz`` over the flight."""
        return (dz + gravity * self.d2) / self.d1

    def angular(self, turn: float) -> float:
        """The angular momentum about the axis (N m s) that turns the base by ``turn`` (rad) over the flight, less
        the verifier's tolerance on it (rad/s times the inertia)."""
        return max(0.0, self.inertia * (turn / self.d1 - self.joint_rate - TOLERANCES["angular_momentum"]))


@dataclass(frozen=True)
class Side:
    """The best of one side (take-off or touch-down): ratio t, at which pose (its tilt into the turn, rad, and
    centre of mass height, m), the needs there (vertical N s, angular N m s) and what bound it; ``joints_ratio``:
    the best t with no node's force impulse (hbar -> 0: the joints' speeds alone, the limit of a fine step)."""

    ratio: float
    tilt: float
    com_height: float
    vertical: float
    angular: float
    binding: str
    joints_ratio: float
    hbar: float


@dataclass(frozen=True)
class Reach:
    """What :func:`flip_reach` found: each side's best; ``ratio`` the smaller, below 1 out of reach."""

    take_off: Side
    touch_down: Side
    flight: float
    poses: tuple[int, int]

    @property
    def ratio(self) -> float:
        return min(self.take_off.ratio, self.touch_down.ratio)

    @property
    def joints_ratio(self) -> float:
        """The smaller side's ratio from the joints' speeds alone (no node's impulse)."""
        return min(self.take_off.joints_ratio, self.touch_down.joints_ratio)

    @property
    def reachable(self) -> bool:
        return self.ratio >= 1.0

    def line(self) -> str:
        """One line: the binding side's needs, the ratios, the pose and what bound it; below 1 from the joints
        alone, that a take-off or touch-down with the feet at rest throughout (rigid contact) cannot do it."""
        name, side = min((("take-off", self.take_off), ("touch-down", self.touch_down)), key=lambda s: s[1].ratio)
        share = f"up to {side.ratio:.2f} times" if self.reachable else f"at most {side.ratio:.2f} of"
        text = (f"flip {'within' if self.reachable else 'out of'} reach: its {self.flight:.3f} s flight needs at {name} "
                f"{side.vertical:.1f} N s vertical and {side.angular:.1f} N m s about the axis; the joint speed and contact "
                f"force limits give {share} that (best pose: base tilted {side.tilt:+.2f} rad into the turn, centre of "
                f"mass {side.com_height:.3f} m up), bound by {side.binding}")
        if self.reachable and self.joints_ratio < 1.0:
            weak = min((self.take_off, self.touch_down), key=lambda s: s.joints_ratio)
            text += (f"; the joints' speeds alone give {self.joints_ratio:.2f}: with the feet at rest up to the take-off and from "
                     f"the touch-down (rigid contact) it cannot be done, and a plan can take the rest only from one node's "
                     f"force impulse (over its {weak.hbar:.4f} s; it shrinks with the step)")
        return text


def flight_span(problem: Problem) -> tuple[int, int]:
    """(K, L): the last node in contact before the flip's flight (the orientation hint's, else the upside-down
    row's) and the first after it."""
    inside = problem.orientation_hint.first if problem.orientation_hint else (problem.upside_down_nodes or (None,))[0]
    if inside is None or problem.schedule[inside]:
        raise ValueError("the reach check needs a flip: an orientation hint or upside-down row in a flight phase "
                         "(lietraj solve --no-reach-check skips it)")
    first, last = inside, inside
    while first > 0 and not problem.schedule[first - 1]:
        first -= 1
    while last + 1 < problem.n_nodes and not problem.schedule[last + 1]:
        last += 1
    if first == 0 or last + 1 == problem.n_nodes:
        raise ValueError("the reach check needs the flip's flight between two stances (lietraj solve --no-reach-check skips it)")
    return first - 1, last + 1


def _hbar(problem: Problem, node: int) -> float:
    """The time node ``node``'s forces act over: (h_{k-1} + h_k) / 2."""
    return float(problem.steps[node - 1] + problem.steps[node]) / 2


def free_fall(problem: Problem, take_off: int, touch_down: int) -> tuple[float, float, float]:
    """(D1, D2, S) of the module docstring: the transcription's free fall from node K's pose to node L's."""
    d2 = sum(problem.steps[k] * sum(_hbar(problem, j) for j in range(take_off + 1, k + 1)) for k in range(take_off, touch_down))
    return (float(problem.times[touch_down] - problem.times[take_off]), float(d2),
            float(sum(_hbar(problem, j) for j in range(take_off + 1, touch_down))))


def stance_poses(problem: Problem, q_ref: np.ndarray, points: tuple[str, ...], axis: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """``q_ref`` and the poses (q, tilt about ``axis`` from ``q_ref``'s, rad) of the grid (module docstring) that
    hold ``points`` where ``q_ref`` puts them, within the joint limits, the clearance points above the ground."""
    robot = problem.robot
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, q_ref)
    ids = [robot.frame_id(point) for point in points]
    spots = np.array([data.oMf[i].translation for i in ids])
    base = data.oMi[1].copy()
    height = base_height(problem, q_ref, points)
    travel = np.cross(axis, [0.0, 0.0, 1.0])
    clear = [robot.frame_id(point) for point in problem.clearance_points]
    poses = [(q_ref.copy(), 0.0)]  # the stance's own pose (lietraj.preflight.check_boundaries: above the ground)
    for dz in HEIGHTS * height:
        for shift in SHIFTS * height:
            for tilts in (TILTS[TILTS >= 0], TILTS[TILTS < 0][::-1]):  # outward from upright, each from the last
                q = q_ref.copy()
                for tilt in tilts:
                    q[:3] = base.translation + [0.0, 0.0, dz] + shift * travel
                    q[3:7] = pin.Quaternion(pin.AngleAxis(tilt, axis).matrix() @ base.rotation).coeffs()
                    if not _hold_points(model, data, q, ids, spots):
                        break  # the row ends at the first tilt the legs do not reach
                    if _clear(problem, data, q, clear):
                        poses.append((q.copy(), float(tilt)))
    return poses


def base_height(problem: Problem, q: np.ndarray, points: tuple[str, ...]) -> float:
    """The base's height (m) above the mean of ``points`` at q: the unit of the grid's heights and shifts."""
    robot = problem.robot
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return float(data.oMi[1].translation[2] - np.mean([data.oMf[robot.frame_id(point)].translation[2] for point in points]))


def _hold_points(model: pin.Model, data: pin.Data, q: np.ndarray, ids: list[int], spots: np.ndarray) -> bool:
    """Move q's joints (in place, within their limits) until the frames ``ids`` are at ``spots``; whether they got there."""
    low, high = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
    damping, joints, spots = 1e-6 * np.eye(model.nv - 6), q[7:], spots.ravel()
    for _ in range(IK_ITERATIONS):
        pin.computeJointJacobians(model, data, q)  # and the joints' placements: only the frames ``ids`` are updated
        error = np.concatenate([pin.updateFramePlacement(model, data, i).translation for i in ids]) - spots
        if np.abs(error).max() < IK_TOLERANCE:
            return True
        jacobian = np.concatenate([pin.getFrameJacobian(model, data, i, pin.LOCAL_WORLD_ALIGNED)[:3, 6:] for i in ids])
        np.clip(joints - np.linalg.solve(jacobian.T @ jacobian + damping, jacobian.T @ error), low, high, out=joints)
    return False


def _clear(problem: Problem, data, q: np.ndarray, frames: list[int]) -> bool:
    """Whether the frames ``frames`` are at q above the terrain (within the IK tolerance)."""
    pin.framesForwardKinematics(problem.robot.model, data, q)
    points = np.array([data.oMf[i].translation for i in frames]).reshape(-1, 3)
    return bool(np.all(points[:, 2] - problem.terrain.height(points[:, :2])[0] > -IK_TOLERANCE))


def inertia_bounds(problem: Problem, poses: list[np.ndarray], axis: np.ndarray) -> tuple[float, float]:
    """(I_low, W) of the module docstring: over ``poses`` and a search over the joints' ranges from the most tucked."""
    model = problem.robot.model
    data = model.createData()
    low, high = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
    speed = model.velocityLimit[6:]

    def about_axis(q: np.ndarray) -> tuple[float, float]:
        momentum = pin.computeCentroidalMap(model, data, q)
        locked, joints = momentum[3:, 3:6], momentum[3:, 6:]  # the base's angular velocity is in its own frame
        per_joint = np.linalg.solve(locked, joints).T @ (data.oMi[1].rotation.T @ axis)
        return 1.0 / float(axis @ data.oMi[1].rotation @ np.linalg.solve(locked, axis)), float(np.abs(per_joint) @ speed)

    tucked = min(poses, key=lambda q: about_axis(q)[0])
    found = minimize(lambda joints: about_axis(np.concatenate([tucked[:7], joints]))[0], tucked[7:], bounds=list(zip(low, high)),
                     method="L-BFGS-B", options={"maxiter": INERTIA_SEARCH})
    figures = np.array([about_axis(q) for q in [*poses, np.concatenate([tucked[:7], found.x])]])
    return float(figures[:, 0].min()), float(figures[:, 1].max())


@dataclass(frozen=True)
class _Stance:
    """One side's stance poses: (q, signed tilt in the turn's direction, centre-of-mass height), the contact
    points, the node whose velocity the LP reads, and whether it is the landing."""

    poses: list[tuple[np.ndarray, float, float]]
    points: tuple[str, ...]
    node: int
    landing: bool
    base_height: float

    def most_tilt(self) -> float:
        """The most tilt the stance gives the turn: the grid's, one step further (a pose between may reach it)."""
        return max(tilt for _, tilt, _ in self.poses) + float(TILTS[1] - TILTS[0])

    def lowest(self) -> float:
        """The lowest centre of mass: the grid's, one height step lower."""
        return min(height for _, _, height in self.poses) - float(HEIGHTS[1] - HEIGHTS[0]) * self.base_height


def flip_reach(problem: Problem) -> Reach:
    """The reach of the problem's flip (module docstring): needs a flight between two stances, fixed phase
    durations, the flip axis (``success.flip_axis``) and the turn's sign from the orientation hint (else both signs
    are tried); ValueError otherwise."""
    if problem.flip_axis is None:
        raise ValueError("the reach check needs a flip axis ([flip], or success.flip_axis; lietraj solve --no-reach-check skips it)")
    if problem.free_durations:
        raise ValueError("the reach check needs fixed phase durations: this problem's are decisions "
                         "(lietraj solve --no-reach-check skips it)")
    take_off, touch_down = flight_span(problem)
    axis = np.asarray(problem.flip_axis, dtype=float)
    model, data = problem.robot.model, problem.robot.model.createData()
    gravity = float(np.linalg.norm(model.gravity.linear))
    d1, d2, fall = free_fall(problem, take_off, touch_down)
    raw = [stance_poses(problem, q, problem.schedule[node], axis)
           for q, node in ((problem.start_q, take_off), (problem.target_q, touch_down))]
    inertia, rate = inertia_bounds(problem, [q for poses in raw for q, _ in poses], axis)
    hint = problem.orientation_hint
    best = None
    for sign in (math.copysign(1.0, hint.angle),) if hint is not None and hint.angle else (1.0, -1.0):
        flight = FlightNeeds(axis, sign, d1, d2, fall, inertia, rate)
        off, on = (_Stance([(q, side * sign * tilt, float(pin.centerOfMass(model, data, q)[2])) for q, tilt in poses],
                           problem.schedule[node], node, landing, base_height(problem, q_ref, problem.schedule[node]))
                   for poses, q_ref, node, landing, side in ((raw[0], problem.start_q, take_off, False, 1.0),
                                                             (raw[1], problem.target_q, touch_down, True, -1.0)))
        sides = [_best_side(problem, flight, here, other, _hbar(problem, here.node), gravity)
                 for here, other in ((off, on), (on, off))]
        reach = Reach(*sides, d1, (len(off.poses), len(on.poses)))
        if best is None or reach.ratio > best.ratio:
            best = reach
    return best


def _best_side(problem: Problem, flight: FlightNeeds, here: _Stance, other: _Stance, hbar: float, gravity: float) -> Side:
    """The best pose of ``here`` (take-off or touch-down), the other side at its most generous: its centre of mass
    lowest and its tilt the most; each need less the verifier's tolerance on the momentum (a plan that verifies
    may miss it by that much)."""
    lowest, most_tilt = other.lowest(), other.most_tilt()
    needs = []
    for _, tilt, height in here.poses:
        rise = flight.rise_speed(height - lowest if here.landing else lowest - height, gravity)
        speed = gravity * flight.fall - rise if here.landing else rise
        needs.append((problem.robot.mass * max(0.0, speed - TOLERANCES["linear_momentum"]),
                      flight.angular(2 * math.pi - tilt - most_tilt)))
    # per pose: with node K's (L's) impulse over hbar, and the joints alone (hbar 0)
    programmes = stance_programmes(problem, [q for q, _, _ in here.poses], here.points, (hbar, 0.0), needs, flight.axis,
                                   flight.sign, here.landing)
    best, ratio, binding = first_best(problem, [impulse for impulse, _ in programmes])
    joints = max(0.0, first_best(problem, [alone for _, alone in programmes])[1])
    _, tilt, height = here.poses[best]
    return Side(ratio, tilt, height, *needs[best], binding, joints, hbar)


def check_reach(problem: Problem) -> Reach:
    """:func:`flip_reach`, raising ValueError with its one line when the flip is out of reach."""
    reach = flip_reach(problem)
    if not reach.reachable:
        raise ValueError(reach.line() + " (lietraj solve --no-reach-check solves it anyway)")
    return reach
