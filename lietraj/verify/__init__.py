"""Independent checks of a trajectory from its Pinocchio-format arrays alone (docs/verification.md).

:func:`verify` recomputes the physics with Pinocchio, without the NLP's
residuals, in four groups:

* **at the nodes**: unactuated base wrench, torques (against the effort
  limits and against the stored torques), friction cone (in the terrain's
  surface frame) and force bound with the problem's own mu and force limit,
  contact height, slip and ground penetration of the contact points (from
  forward kinematics of q, against the result's terrain), no joint origin below
  the ground, joint position and velocity limits, and the
  transcription's velocity and joint integration;
* **boundaries**: the start and target configurations reached, v = 0 at both
  ends;
* **beyond the grid**: centroidal consistency (the momentum from q and v
  against the impulse of gravity and the contact forces; the centre of mass
  from q alone against the motion the forces imply, ballistic in flight) and
  a rollout (each flight replayed through forward dynamics with RK4 at h/10
  from the plan's state at its start, the planned torques with the joints
  tracked and the base free; drift of base pose, centre of mass and contact
  points at the flight's end);
* **the representation's discretisation drift**, reported apart (``drift_*``)
  with its own threshold and never a failure: the gap between the base poses
  of the trajectory and the exact rigid-body integration of its base twists.

The transcription's semi-implicit Euler (v_{k+1} = v_k + h a_k, q_{k+1} =
q_k (+) h v_{k+1}) is leapfrog with v_{k+1} the velocity over [t_k, t_{k+1}]:
node k's forces and torques act over [t_k - h/2, t_k + h/2], and the velocity
at node time t_k is (v_k + v_{k+1}) / 2. The checks beyond the grid read the
trajectory that way, so that a sound solution agrees with them to O(h^2). Where
the steps differ (a phase with its own step), interval k lasts h_k = t_{k+1} - t_k,
node k's forces act from the middle of interval k - 1 to the middle of interval k,
hbar_k = (h_{k-1} + h_k) / 2, and v_{k+1} = v_k + hbar_k a_k. A plan made with the trapezoidal
rule (``Result.integration``; :data:`lietraj.problem.INTEGRATION_FORMS`) is read in its own scheme:
velocities at the nodes, every rate and wrench linear over an interval (docs/verification.md, "The
integration").

:func:`task_outcome` decides whether the motion did the task (target reached;
for flips a full turn; for the handstand the base upside down).

A package, one module per group: :mod:`.tolerances`, :mod:`.context` (what every check reads),
:mod:`.nodes`, :mod:`.boundaries`, :mod:`.centroidal`, :mod:`.rollout` (with the drift) and
:mod:`.outcome` (task success); docs/verification.md follows them section by section.
"""

from __future__ import annotations

import numpy as np

from ..result import Result
from ..robots import Robot, robot_of
from .boundaries import boundary_checks, target_error
from .centroidal import centroidal_checks
from .context import Context
from .nodes import node_checks
from .outcome import accumulated_rotation, inverted_fraction, rotation_sum, task_outcome
from .rollout import representation_drift, rollout
from .tolerances import DRIFT_THRESHOLD, ROLLOUT_SUBSTEPS, TARGET_TOLERANCE, TOLERANCES, TRACKING_RATE

#: The report's figures that are no checks (no tolerance): the flight replay's feedback torque, the plan's rates.
FIGURES = ("rollout_feedback_torque", "torque_rate", "torque_rate_share", "force_rate")

__all__ = ["DRIFT_THRESHOLD", "FIGURES", "ROLLOUT_SUBSTEPS", "TARGET_TOLERANCE", "TOLERANCES", "TRACKING_RATE", "Context",
           "accumulated_rotation", "inverted_fraction", "representation_drift", "rotation_sum", "target_error",
           "task_outcome", "verify"]


def verify(result: Result, robot: Robot | None = None) -> dict[str, float | bool | list]:
    """Maxima of the physical violations of ``result``, the representation's drift, and the verdict.

    Keys: every key of :data:`TOLERANCES` (a float, the worst case; NaN where the
    check cannot be made, e.g. no target stored), ``drift_position_m`` and
    ``drift_rotation_rad`` with ``drift_within_threshold`` (:data:`DRIFT_THRESHOLD`),
    ``rollout_feedback_torque`` (N m, the largest joint torque the flight replay's tracking added to
    the planned torques; a figure, not a check), the rates ``torque_rate`` (N m/s), ``torque_rate_share`` (1/s, of
    the joint's effort limit) and ``force_rate`` (N/s) (figures: :func:`.nodes.rate_figures`), ``failed`` (the keys beyond their tolerance, worst
    ratio first), ``not_checked`` and ``passed`` (no key failed). ``robot`` defaults to the result's own (:func:`lietraj.robots.robot_of`).
    """
    ctx = Context(result, robot or robot_of(result))
    report: dict = {}
    report |= node_checks(ctx)
    report |= boundary_checks(ctx)
    report |= centroidal_checks(ctx)
    report |= rollout(ctx)
    figures = {key: float(report[key]) for key in FIGURES}
    report = {key: float(report[key]) for key in TOLERANCES}
    drift = representation_drift(ctx)
    failed = [key for key in TOLERANCES if not report[key] <= TOLERANCES[key] and not np.isnan(report[key])]
    failed.sort(key=lambda key: -report[key] / TOLERANCES[key])
    report |= drift
    report |= figures
    report["drift_within_threshold"] = all(drift[key] <= limit for key, limit in DRIFT_THRESHOLD.items())
    report["failed"] = failed
    report["not_checked"] = [key for key in TOLERANCES if np.isnan(report[key])]
    report["passed"] = not failed
    return report
