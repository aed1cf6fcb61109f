"""The formulation options of a problem: the forms its rows (and its warm start) can take, each a tuple
of names, and the check that a problem's choice of them holds together."""

from __future__ import annotations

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
#: more iterations on some tasks, so it is an option, not the default).
CONTACT_ROW_FORMS = ("all", "independent")


#: The warm start's contact variables (:func:`lietraj.warmstart.initial_guess`): ``stance``, SPEC.md's (each
#: point's position where the start stance puts it on the ground, its force m g / n along the world's z);
#: ``frame``, the paper's reference code's (every position at the world's origin, each force m g / n along
#: its contact frame's own z axis at the node's warm-start pose).
WARM_START_CONTACTS = ("stance", "frame")

#: The integration between nodes k and k + 1 over interval k's step h_k: ``euler`` semi-implicit Euler,
#: v_{k+1} = v_k + hbar_k a_k, x_{k+1} = x_k (+) h_k V_{k+1}, s_{k+1} = s_k + h_k v_{k+1} (the paper's:
#: v_{k+1} is the velocity over the interval; first order in the configurations); ``trapezoid`` the
#: trapezoidal rule with velocities at the nodes, v_{k+1} = v_k + h_k (a_k + a_{k+1}) / 2,
#: x_{k+1} = x_k (+) h_k (V_k + V_{k+1}) / 2 on the Lie group, s_{k+1} = s_k + h_k (v_k + v_{k+1}) / 2
#: (second order in both), which needs the dynamics at the nodes' own velocities, ``dynamics = "node"``
#: (docs/verification.md, "The integration").
INTEGRATION_FORMS = ("euler", "trapezoid")


def check_forms(force_bound: str, dynamics: str, contact_rows: str, integration: str,
                warm_start_contacts: str) -> None:
    """Raise ValueError unless each form is one of its options and they go together."""
    for name, value, forms in (("force_bound", force_bound, FORCE_BOUND_FORMS), ("dynamics", dynamics, DYNAMICS_FORMS),
                               ("contact_rows", contact_rows, CONTACT_ROW_FORMS),
                               ("integration", integration, INTEGRATION_FORMS),
                               ("warm_start_contacts", warm_start_contacts, WARM_START_CONTACTS)):
        if value not in forms:
            raise ValueError(f"{name} must be one of {', '.join(forms)}, got {value!r}")
    if integration == "trapezoid" and dynamics != "node":
        raise ValueError(f'integration = "trapezoid" reads the dynamics at the nodes\' own velocities: set dynamics = "node" '
                         f'(got dynamics = "{dynamics}")')
