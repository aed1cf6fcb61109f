"""A problem's options in three typed groups: its :class:`Formulation` (the forms its rows and its warm
start take, each from a tuple of names), its :class:`Costs` and its :class:`Target` pose. Each checks its
values when made; their defaults are the only ones (a task file without a key gets them: :mod:`lietraj.tasks`)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from numbers import Real

import numpy as np

#: The forms of the force bound on each contact force (the same set, |f| <= F, written as different rows):
#: ``norm`` sqrt(|f|^2 + eps^2) <= sqrt(F^2 + eps^2) (the paper's ||f|| <= F, eps keeping the row
#: differentiable at f = 0), ``scaled`` |f|^2 / F <= F, ``squared`` |f|^2 <= F^2.
FORCE_BOUND_FORMS = ("norm", "scaled", "squared")

#: eps of the ``norm`` form, N: at f = 0 its gradient is 0 instead of undefined; beyond 1 N it differs
#: from ||f|| by less than 5e-7 N.
FORCE_NORM_SMOOTHING = 1e-3

#: The node dynamics tau_k = M(q_k) a_k + b(q_k, .) - J^T f_k (b: Coriolis, centrifugal, gravity): ``node``
#: b(q_k, v_k), the paper's; ``average`` (h_{k-1} b(q_k, v_k) + h_k b(q_k, v_{k+1})) / (h_{k-1} + h_k), the
#: velocity terms of the two intervals meeting at node k, each weighed by the half interval it covers
#: (:func:`~lietraj.phases.average_weights`; b(q_N, v_N) at the last node). With semi-implicit Euler, ``average`` makes
#: the change of centroidal momentum between the intervals' midpoints the impulse of the forces to
#: second order, also across a velocity jump (an impact, a push-off) and where the step changes;
#: ``node`` leaves a first-order error that fast rotations exploit (docs/verification.md).
DYNAMICS_FORMS = ("node", "average")

#: The contact rows of a contact group whose points sit on one rigid body (a flat foot's corners):
#: ``all`` gives every point its height and no-slip rows (the paper's); ``independent`` keeps only as
#: many as the body's placement on the ground has, 3 heights (2 for a line of points) and 3 slip
#: rows (one point's x and y, a second point's move across the line between them), and drops the
#: rest, which follow from the others and make the equality Jacobian rank-deficient
#: (docs/performance.md, "Cost against the horizon": an iteration's cost about linear in the horizon, but
#: more iterations on some short tasks); ``auto``, the default, is ``all`` up to
#: :data:`INDEPENDENT_ROWS_FROM_NODES` nodes and ``independent`` from there on (:func:`resolve_contact_rows`).
CONTACT_ROW_FORMS = ("auto", "all", "independent")

#: The node count from which ``contact_rows = "auto"`` means ``independent`` (docs/performance.md, "Cost against
#: the horizon": below it the per-iteration saving is small and some tasks take more iterations; above it the
#: saving grows with the horizon).
INDEPENDENT_ROWS_FROM_NODES = 100


def resolve_contact_rows(form: str, n_nodes: int) -> str:
    """The contact rows a problem of ``n_nodes`` nodes gets under ``form``: ``all`` or ``independent``."""
    if form != "auto":
        return form
    return "independent" if n_nodes >= INDEPENDENT_ROWS_FROM_NODES else "all"


#: The warm start's contact variables (:func:`lietraj.warmstart.initial_guess`): ``stance``, the study's (docs/study-settings.md) (each
#: point's position where the start stance puts it on the ground, its force m g / n along the world's z);
#: ``frame``, the paper's reference code's (every position at the world's origin, each force m g / n along
#: its contact frame's own z axis at the node's warm-start pose).
WARM_START_CONTACTS = ("stance", "frame")

#: The warm start's flights (nodes with no contact; :func:`lietraj.warmstart.initial_guess`): ``still``,
#: the study's (the base where the stance puts it, v = 0); ``turning``, the base turning at the orientation
#: hint's rate (its angular velocity); ``ballistic``, that and the base on the parabola of a free fall from
#: lift-off to touch-down at the same height, with that fall's velocity (:func:`lietraj.warmstart.ballistic_flights`;
#: docs/performance.md, "The flips' warm start": ``turning`` takes fewer iterations on the three verified flips).
WARM_START_FLIGHTS = ("still", "turning", "ballistic")

#: The integration between nodes k and k + 1 over interval k's step h_k: ``euler`` semi-implicit Euler,
#: v_{k+1} = v_k + hbar_k a_k, x_{k+1} = x_k (+) h_k V_{k+1}, s_{k+1} = s_k + h_k v_{k+1} (the paper's:
#: v_{k+1} is the velocity over the interval; first order in the configurations); ``trapezoid`` the
#: trapezoidal rule with velocities at the nodes, v_{k+1} = v_k + h_k (a_k + a_{k+1}) / 2,
#: x_{k+1} = x_k (+) h_k (V_k + V_{k+1}) / 2 on the Lie group, s_{k+1} = s_k + h_k (v_k + v_{k+1}) / 2
#: (second order in both), which needs the dynamics at the nodes' own velocities, ``dynamics = "node"``
#: (docs/verification.md, "The integration").
INTEGRATION_FORMS = ("euler", "trapezoid")

#: A contact point's take-off, at the first node it is off the ground: ``free`` anywhere above the ground (the
#: paper's: its velocity over the take-off interval jumps from rest to the flight's, its legs pulled up with the
#: ground still pushing, a push no simulator can give: the Go2 side-flip's feet 3 to 15 cm up 25 ms after their
#: last contact node, at 2 to 6 m/s); ``on_ground`` still within :data:`TAKE_OFF_RISE` of the ground there
#: (clearance rows bounded above too); ``at_rest`` exactly where it last touched, on the ground and not slid
#: (clearance rows bounded above by 0, and :class:`~lietraj.constraints.no_slip.RestSlip`): its position is the
#: same at three nodes, so it does not accelerate at its last contact node while the ground pushes, as a rigid
#: contact does. Under ``on_ground`` the Go2 side-flip's feet still slide 11 cm in the take-off interval, at up
#: to 170 m/s^2 at the last contact node, and MuJoCo, holding them, gives 70 to 80 % of the planned turn's
#: momentum under the plan's own torques (docs/simulation.md).
TAKE_OFF_FORMS = ("free", "on_ground", "at_rest")

#: A contact point's touch-down, at its last node before it touches: ``free`` anywhere above the ground (the paper's:
#: it lands at the flight's speed, the impact stopped within one node: the Go2 side-flip's feet at 2.7 to 3.3 m/s
#: down and 1 to 2 m/s sideways, whose impact MuJoCo takes in the knees, at twice their speed limit); ``at_rest``
#: already where it lands, on the ground and not sliding (clearance row bounded above by 0 there, and
#: :class:`~lietraj.constraints.no_slip.RestSlip`): the leg has met the ground at rest, as ``take_off = "at_rest"``
#: leaves it; ``slow`` the same rows bounded by :data:`TOUCH_DOWN_SPEED` instead of 0: it comes down and across at
#: most that fast over its last interval in the air, so the ground need not stop a foot that sweeps sideways (the
#: Go2 side-flip's feet met it at 3 to 4 m/s across, and slid 4 to 21 cm in MuJoCo: docs/simulation.md).
TOUCH_DOWN_FORMS = ("free", "at_rest", "slow")

#: m/s, under ``touch_down = "slow"``: how fast a point may move down, and along each horizontal axis, over its last
#: interval before it touches (its height and horizontal offset there at most this times the interval). At 0.5 the
#: Go2 side-flip's touch-downs came 56 ms off the plan's in MuJoCo; at 1.0 within 41 ms (docs/simulation.md).
TOUCH_DOWN_SPEED = 1.0

#: The friction rows' pyramid: ``pyramid`` |f_t1|, |f_t2| <= mu f_n (the paper's: along a diagonal it allows
#: |f_t| = 1.41 mu f_n, beyond the Coulomb cone |f_t| <= mu f_n that MuJoCo and the ground have: the Go2 side-flip's
#: take-off used 1.27 f_n with mu = 0.9); ``inscribed`` the pyramid inside that cone, |f_t1|, |f_t2| <= mu f_n / sqrt(2)
#: (every force it allows, the cone does: at most 29 % less along an axis).
FRICTION_CONE_FORMS = ("pyramid", "inscribed")

#: mu's factor in the friction rows under each form of :data:`FRICTION_CONE_FORMS`.
FRICTION_CONE_SCALE = {"pyramid": 1.0, "inscribed": 0.5**0.5}

#: m, how high above the ground a point may be at its first node off it under ``take_off = "on_ground"``.
TAKE_OFF_RISE = 1e-3

#: Each option of a :class:`Formulation`, and its forms.
FORMS = {"force_bound": FORCE_BOUND_FORMS, "dynamics": DYNAMICS_FORMS, "contact_rows": CONTACT_ROW_FORMS,
         "integration": INTEGRATION_FORMS, "warm_start_contacts": WARM_START_CONTACTS,
         "warm_start_flight": WARM_START_FLIGHTS, "take_off": TAKE_OFF_FORMS,
         "touch_down": TOUCH_DOWN_FORMS, "friction_cone": FRICTION_CONE_FORMS}


def check_form(option: str, value: str) -> str:
    """``value``, if it is one of the forms of ``option`` (:data:`FORMS`); else ValueError."""
    if value not in FORMS[option]:
        raise ValueError(f"{option} must be one of {', '.join(FORMS[option])}, got {value!r}")
    return value


@dataclass(frozen=True)
class Formulation:
    """How the NLP is written (the task is the same): the forms of its rows and of its warm start, each
    one of its tuple's names (:data:`FORCE_BOUND_FORMS`, :data:`DYNAMICS_FORMS`, :data:`CONTACT_ROW_FORMS`,
    :data:`INTEGRATION_FORMS`, :data:`WARM_START_CONTACTS`, :data:`WARM_START_FLIGHTS`, :data:`TAKE_OFF_FORMS`,
    :data:`TOUCH_DOWN_FORMS`, :data:`FRICTION_CONE_FORMS`); ``trapezoid`` needs
    ``dynamics = "node"``."""

    force_bound: str = "norm"
    dynamics: str = "average"
    contact_rows: str = "auto"
    integration: str = "euler"
    warm_start_contacts: str = "stance"
    warm_start_flight: str = "still"
    take_off: str = "free"
    touch_down: str = "free"
    friction_cone: str = "pyramid"

    def __post_init__(self) -> None:
        for field in fields(self):
            check_form(field.name, getattr(self, field.name))
        if self.integration == "trapezoid" and self.dynamics != "node":
            raise ValueError(f'integration = "trapezoid" reads the dynamics at the nodes\' own velocities: set dynamics = "node" '
                             f'(got dynamics = "{self.dynamics}")')


@dataclass(frozen=True)
class Costs:
    """The cost's weights: J = sum_k c_k (w_q |s_k - s_stance|^2 + w_a |a_joints,k|^2), c_k the time node
    k stands for over the step h; both 0 (the default) make the solve a feasibility problem."""

    w_q: float = 0.0
    w_a: float = 0.0

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, Real) or not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{field.name} must be a number >= 0, got {value!r}")
            object.__setattr__(self, field.name, float(value))


@dataclass(frozen=True)
class Target:
    """The target pose: the start's base moved by ``displacement`` (m, world x y z) and turned by
    ``rotation`` (a 3 x 3 rotation matrix in the world frame, about the base's origin: the target's base
    orientation is ``rotation`` times the start's; None: not turned). Array-likes are kept as tuples of floats (hashable)."""

    displacement: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation: tuple[tuple[float, float, float], ...] | None = None

    def __post_init__(self) -> None:
        displacement = np.asarray(self.displacement, dtype=float)
        if displacement.shape != (3,) or not np.all(np.isfinite(displacement)):
            raise ValueError(f"target displacement must be 3 finite numbers (m), got {self.displacement!r}")
        object.__setattr__(self, "displacement", tuple(float(d) for d in displacement))
        if self.rotation is not None:
            rotation = np.asarray(self.rotation, dtype=float)
            if rotation.shape != (3, 3) or not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-9) or np.linalg.det(rotation) < 0:
                raise ValueError(f"target rotation must be a 3 x 3 rotation matrix, got {rotation.tolist()}")
            object.__setattr__(self, "rotation", tuple(tuple(float(r) for r in row) for row in rotation))
