"""Each representation's chart diagnostics, on states built to sit at its singularity and away from it;
the per-iteration record of a solve; the study's diagnostic report from stored rows."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from lietraj.representations import REPRESENTATIONS, get_representation
from lietraj.study.diagnostics import THRESHOLDS, WORSE, diagnostics_markdown, first_crossing, plot_diagnostics


def _rpy_nodes(pitches):
    return np.array([[0.1, 0.0, 1.0, 0.2, pitch, -0.3] for pitch in pitches])


def _quaternion_nodes(rhos):
    return np.array([[0.0, 0.0, 1.0, *rho] for rho in rhos])


@pytest.mark.parametrize("name", list(REPRESENTATIONS))
def test_every_representation_declares_its_figures(name):
    rep = get_representation(name)
    xs = np.array([rep.from_pose(pin.SE3.Identity())] * 3)
    figures = rep.diagnostics(xs)
    assert set(figures) == set(rep.diagnostic_worse) and figures
    assert all(WORSE[k] == v for k, v in rep.diagnostic_worse.items()) and set(rep.diagnostic_worse) <= set(THRESHOLDS)
    for key, value in figures.items():  # the identity is as far from every singularity as a chart gets
        assert first_crossing([value], key) is None, key


def test_rpy_at_gimbal_lock_and_away():
    rep = get_representation("rpy")
    locked = rep.diagnostics(_rpy_nodes([0.0, math.pi / 2 - 1e-9, 0.3]))
    assert locked["min_pitch_distance_rad"] == pytest.approx(1e-9, abs=1e-12)
    assert locked["max_rate_condition"] > 1e9  # about 2 / distance
    away = rep.diagnostics(_rpy_nodes([0.0, 0.3, -0.5]))
    assert away["min_pitch_distance_rad"] == pytest.approx(math.pi / 2 - 0.5)
    assert 1.0 <= away["max_rate_condition"] < 3.0
    wrapped = rep.diagnostics(_rpy_nodes([-math.pi / 2 + 2 * math.pi + 0.05]))  # the pitch is wrapped first
    assert wrapped["min_pitch_distance_rad"] == pytest.approx(0.05)


@pytest.mark.parametrize("name", ["quat1", "quat2"])
def test_plain_quaternions_at_zero_and_at_a_sign_change(name):
    rep = get_representation(name)
    unit = np.array([0.0, np.sin(0.4), 0.0, np.cos(0.4)])
    through_zero = rep.diagnostics(_quaternion_nodes([unit, 1e-6 * unit, -unit]))
    assert through_zero["min_quaternion_norm"] == pytest.approx(1e-6)
    assert through_zero["min_neighbour_alignment"] == pytest.approx(-1.0)
    smooth = rep.diagnostics(_quaternion_nodes([unit, 1.1 * unit, np.array([0.0, np.sin(0.5), 0.0, np.cos(0.5)])]))
    assert smooth["min_quaternion_norm"] == pytest.approx(1.0)
    assert smooth["min_neighbour_alignment"] == pytest.approx(np.cos(0.1))


def test_quat3_norm_spread():
    rep = get_representation("quat3")
    unit = np.array([0.0, 0.0, 0.0, 1.0])
    spread = rep.diagnostics(_quaternion_nodes([unit, 4.0 * unit, 0.5 * unit]))
    assert spread["quaternion_norm_spread"] == pytest.approx(8.0) and spread["min_quaternion_norm"] == pytest.approx(0.5)
    assert rep.diagnostics(_quaternion_nodes([unit, unit]))["quaternion_norm_spread"] == pytest.approx(1.0)


def test_se3_near_two_pi_and_away():
    rep = get_representation("se3")
    axis = np.array([0.0, 1.0, 0.0])
    near = rep.diagnostics(np.array([np.r_[0.1, 0.0, 0.2, 1.99 * math.pi * axis], np.zeros(6)]))
    assert near["max_rotation_angle_rad"] == pytest.approx(1.99 * math.pi)
    assert near["max_jexp_condition"] > 1e2  # 199 for a pure rotation of 1.99 pi
    assert first_crossing([near["max_jexp_condition"]], "max_jexp_condition") == 0
    away = rep.diagnostics(np.array([np.r_[0.1, 0.0, 0.2, 0.5 * axis]]))
    assert away["max_rotation_angle_rad"] == pytest.approx(0.5) and away["max_jexp_condition"] < 2.0


def _row(rep, converged, series):
    worse = get_representation(rep).diagnostic_worse
    worst = {k: [max(v) if worse[k] == "max" else min(v), 0] for k, v in series.items()}
    return dict(task="backflip", representation=rep, sigma=1e-3, seed=0, run_status="ok", converged=converged,
                diagnostics_series=series, diagnostics_worst=worst)


def test_report_counts_threshold_crossings_and_draws_the_figure(tmp_path):
    rows = [_row("rpy", False, {"min_pitch_distance_rad": [1.0, 0.5, 0.05, 0.01], "max_rate_condition": [1, 2, 400, 1e4]}),
            _row("rpy", True, {"min_pitch_distance_rad": [1.0, 0.9], "max_rate_condition": [1, 1.2]}),
            _row("se3", True, {"max_rotation_angle_rad": [0.1, 6.2], "max_jexp_condition": [1, 120]})]
    text = diagnostics_markdown(rows, ("backflip",))
    assert "| backflip | rpy | max_rate_condition | 1/1 | 2 | 0/1 |" in text
    assert "| backflip | se3 | max_jexp_condition | 0/0 | – | 1/1 |" in text
    assert diagnostics_markdown(rows, ("walk",)) is None
    png = plot_diagnostics(rows, "backflip", tmp_path / "d.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert plot_diagnostics(rows, "sideflip", tmp_path / "e.png") is None
