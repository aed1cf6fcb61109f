"""What lietraj solve and lietraj verify print: the exit codes, the verifier's table and a run's summary."""

from __future__ import annotations

import numpy as np

#: What each exit code of ``lietraj solve`` / ``lietraj verify`` means.
EXIT_CODES = {0: "done", 1: "not converged", 2: "bad input", 3: "task not done", 4: "verification failed", 5: "not executed",
              130: "interrupted"}

#: The exit codes of ``lietraj solve`` explained, for its --help (the outputs are written in every case but 2).
SOLVE_EXITS = {0: "converged (or stopped at the first verified iterate: --stop), task done and verified", 1: "the solve did not converge", 2: "nothing solved, nothing written",
               3: "converged, but the motion does not do the task", 4: "converged and task done, but the verifier failed it",
               5: "converged, task done and verified, but not executed in MuJoCo (--simulate)",
               130: "stopped by Ctrl-C; the last iterate is written"}

#: The exit codes of ``lietraj simulate`` explained, for its --help (5 as in ``lietraj solve --simulate``).
SIMULATE_EXITS = {0: "executed, within every limit of docs/simulation.md", 2: "nothing simulated (unreadable file, unknown robot, bad option)",
                  5: "fell, or beyond a limit (the table says which)", 130: "stopped by Ctrl-C"}

#: The exit codes of ``lietraj verify`` explained, for its --help.
VERIFY_EXITS = {0: "every check within its tolerance", 2: "nothing verified (unreadable file, unknown robot)",
                4: "a check beyond its tolerance", 130: "stopped by Ctrl-C"}

#: The unit of each figure of the verify table (a check of lietraj.verify.TOLERANCES, the drift, the feedback torque, the rates).
UNITS = {
    "base_wrench": "N, N m", "torque_excess": "N m", "torque_mismatch": "N m", "friction_excess": "N", "force_bound_excess": "N",
    "contact_height": "m", "contact_on_edge": "m", "slip": "m", "creep": "m", "force_off_contact": "N", "position_mismatch": "m", "penetration": "m", "body_below_ground": "m", "link_below_ground": "m", "joint_position_excess": "rad",
    "joint_velocity_excess": "rad/s", "velocity_integration": "m/s, rad/s", "joint_integration": "rad", "start_position": "m",
    "start_rotation": "rad", "target_position": "m", "target_rotation": "rad", "end_velocity": "m/s, rad/s",
    "linear_momentum": "m/s", "angular_momentum": "rad/s", "com_acceleration": "m/s^2", "ballistic_flight": "m",
    "rollout_base_position": "m", "rollout_base_rotation": "rad", "rollout_com": "m", "rollout_contact_points": "m",
    "drift_position_m": "m", "drift_rotation_rad": "rad", "rollout_feedback_torque": "N m",
    "torque_rate": "N m/s", "torque_rate_share": "1/s", "force_rate": "N/s"}

#: The checks of a flight phase (a node with no point in contact): "n/a" in the verify table of a motion without one.
FLIGHT_CHECKS = ("ballistic_flight", "rollout_base_position", "rollout_base_rotation", "rollout_com", "rollout_contact_points",
                 "rollout_feedback_torque")


def exit_codes_help(meanings: dict[int, str]) -> str:
    """The "exit codes:" block of a command's --help (argparse.RawDescriptionHelpFormatter keeps its lines)."""
    return "exit codes (the last line of the text output says which):\n" + "\n".join(
        f"  {code:<4} {EXIT_CODES[code]}: {why}" for code, why in meanings.items())


def verdict_line(code: int, why: str) -> str:
    """The last line of ``lietraj solve`` and ``lietraj verify``: the verdict, why, and the exit code."""
    return f"verdict: {EXIT_CODES[code]} ({why}), exit {code}"


def has_flight(in_contact) -> bool:
    """Whether a contact schedule (N+1, P) has a node with no point in contact (a flight phase)."""
    contact = np.asarray(in_contact, dtype=bool)
    return bool(contact.size) and not contact.any(axis=1).all()


def format_verify(report: dict, flight: bool = True) -> str:
    """The verifier's report, one line per check: value and unit, tolerance, verdict; the drift after.

    A check that cannot be made (NaN, e.g. no target stored) says "not checked"; without a ``flight``
    phase the flight checks (:data:`FLIGHT_CHECKS`) do not apply and say "n/a"."""
    from .verify import DRIFT_THRESHOLD, TOLERANCES

    def line(key: str, bound: str, verdict: str) -> str:
        applies = flight or key not in FLIGHT_CHECKS
        value = f"{report.get(key, float('nan')):10.3e}" if applies else f"{'-':>10}"
        return f"  {key:<24} {value} {UNITS.get(key, ''):<10} {bound}  {verdict if applies else 'n/a (no flight phase)'}"

    def check(key: str, limit: float) -> str:
        value = report.get(key, float("nan"))
        return "not checked" if value != value else ("ok" if value <= limit else "FAILED")

    lines = [line(key, f"tolerance {limit:.0e}", check(key, limit)) for key, limit in TOLERANCES.items()]
    lines += [line(key, f"threshold {limit:.0e}", "(a figure, not a failure)") for key, limit in DRIFT_THRESHOLD.items()]
    if "rollout_feedback_torque" in report:
        lines.append(line("rollout_feedback_torque", "added by the flight replay's joint tracking", "(a figure)"))
    for key, what in (("torque_rate", "a joint torque's largest change"), ("torque_rate_share", "the same in effort limits"),
                      ("force_rate", "a force component's largest change")):
        if key in report:
            lines.append(line(key, what, "(a figure)"))
    verdict = "passed" if report.get("passed") else "FAILED: " + ", ".join(report.get("failed", []))
    return "\n".join(lines + [f"verify -> {verdict}"])


def _limits_phrase(record: dict) -> str:
    """Which joint limits a run had: the URDF's (--stock-limits, or a task file without [joint_limits]), or the
    URDF's with the task file's [joint_limits] keys named."""
    overrides = [] if record["stock_limits"] else record.get("joint_limit_overrides")
    if overrides is None:  # a summary written before the key existed
        return "joint limits with the task file's [joint_limits], if any"
    if not overrides:
        return "the URDF's joint limits" + (" (--stock-limits)" if record["stock_limits"] else "")
    return f"the URDF's joint limits with the task file's [joint_limits] for {', '.join(overrides)}"


def _rates_phrase(record: dict) -> str:
    """The rate bounds a run had (nothing where it had none)."""
    bounds = ([f"force rate {record['force_rate']:g} N per node step"] if record.get("force_rate") else []) + \
        ([f"torque rate {record['torque_rate']:g} effort limits per second"] if record.get("torque_rate") else [])
    return "; " + ", ".join(bounds) if bounds else ""


def format_summary(record: dict, flight: bool = True) -> str:
    """A human-readable block of a run's summary (``flight``: whether the motion has a flight phase)."""
    lines = [
        f"task {record['task']} ({record['robot']}), representation {record['representation']}",
        f"formulation: {record['dynamics']} dynamics, {record.get('integration', 'euler')} integration, "
        f"force bound {record['force_bound']}, {record.get('contact_rows', 'all')} contact rows, "
        + _limits_phrase(record) + _rates_phrase(record)
        + (f"; warm start from {record['warm_start']}" if record.get("warm_start") else ""),
        *([] if not record.get("refinement") else ["grid refinement: " + " -> ".join(
            f"h {level['h']:g} s ({level['iterations']} iterations{'' if level['converged'] else ', not converged'})"
            for level in record["refinement"])]),
        f"status {record['status']}: {record['message']}" + ("  [interrupted]" if record["interrupted"] else ""),
        f"converged {record['converged']}, task done {record['task_done']}"
        + ("" if record["flip_angle_rad"] is None else f", flip angle {record['flip_angle_rad']:.3f} rad")
        + ("" if record.get("inverted_fraction") is None else f", base upside down at {record['inverted_fraction']:.0%} of its inverted phase"),
        f"iterations {record['iterations']}, evaluations: objective {record['obj_evals']}, gradient {record['grad_evals']}, "
        f"constraints {record['con_evals']}, Jacobian {record['jac_evals']}",
        f"cost {record['cost']:.6g}, constraint violation {record['constraint_violation']:.2e}",
        f"wall time {record['wall_time_s']:.2f} s ({record['callback_time_s']:.2f} s in lietraj's callbacks)",
        f"size: {record['n_nodes']} nodes, {record['n_variables']} variables, {record['n_constraints']} constraints, "
        f"{record['jac_nnz']} Jacobian non-zeros",
        *([] if not record.get("phase_durations") else ["phase durations: " + ", ".join(
            f"{d:.4g}" for d in record["phase_durations"]) + f" s (total {sum(record['phase_durations']):.4g} s)"
            + (f"; each free within +-{record['free_durations']:.0%}" if record.get("free_durations") else "")]),
        "verify:",
        format_verify(record["verify"], flight),
    ]
    if record.get("diagnostics"):
        worst = record.get("diagnostics_worst", {})
        lines.append(f"chart ({record['representation']}): " + ", ".join(
            f"{name} {value:.3g}" + (f" (worst {worst[name][0]:.3g} at iteration {worst[name][1]})" if name in worst else "")
            for name, value in record["diagnostics"].items()))
    return "\n".join(lines)
