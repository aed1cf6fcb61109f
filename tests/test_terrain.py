"""Terrain: the height field and its derivatives, task files with [terrain] (and their errors), the warm
start on the surface, the verifier, the player and the plots on terrain. The terrain rows' Jacobians on the
robots and representations: tests/test_transcription.py and tests/test_constraints.py (tests/cases.py's
TEST_TERRAIN)."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from cases import TEST_TERRAIN, rows_of_label
from fd import assert_jacobian_close, jacobian_fd
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from lietraj.cli import main
from lietraj.io import load_result, save_result
from lietraj.tasks import load_problem, read_task
from lietraj.terrain import FLAT, Block, Terrain, surface_frame
from lietraj.transcription import Transcription
from lietraj.verify import verify
from lietraj.viz.compact import page_commands
from lietraj.warmstart import initial_guess, terrain_shares

STAIRS = Terrain([Block((0.5, 0.0), (0.4, 1.0), 0.15, friction=0.6), Block((1.2, 0.0), (1.0, 1.0), 0.3)])


@settings(max_examples=25, deadline=None)
@given(x=st.floats(-2.5, 2.5), y=st.floats(-2.5, 2.5))
def test_height_gradient_hessian_and_friction_match_finite_differences(x, y):
    """h's gradient and Hessian and mu's gradient against central differences (step 1e-6), over the height
    map, the blocks' wide edges and beyond the grid, where the height is the border's. Not within 1e-4 of
    the lines where h's third derivative jumps (the spline's knots, the ends of the edge bands), where the
    differences' error is O(step) instead of O(step^2), nor of the grid's border, where h is only continuous."""
    point = np.array([x, y])
    kinks = [-2.0 + 0.25 * np.arange(17)] * 2
    for block in TEST_TERRAIN.blocks:
        kinks = [np.concatenate([k, b + TEST_TERRAIN.edge / 2, b - TEST_TERRAIN.edge / 2]) for k, b in zip(kinks, block.bounds)]
    assume(all(np.abs(k - c).min() > 1e-4 for k, c in zip(kinks, point)))
    h, gradient, hessian = TEST_TERRAIN.height(point)
    assert_jacobian_close(gradient, jacobian_fd(lambda p: TEST_TERRAIN.height(p)[0], point), rtol=1e-6)
    assert_jacobian_close(hessian[0], jacobian_fd(lambda p: TEST_TERRAIN.height(p)[1], point), rtol=1e-6)
    assert_jacobian_close(TEST_TERRAIN.friction_at(point)[1], jacobian_fd(lambda p: TEST_TERRAIN.friction_at(p)[0], point), rtol=1e-6)
    assert_jacobian_close(TEST_TERRAIN.edge_bands(point)[1], jacobian_fd(lambda p: TEST_TERRAIN.edge_bands(p)[0], point), rtol=1e-6)


@settings(max_examples=25, deadline=None)
@given(gx=st.floats(-8.0, 8.0), gy=st.floats(-8.0, 8.0))
def test_surface_frame_is_orthonormal_with_the_normal_along_the_gradient(gx, gy):
    frame, d_frame = surface_frame(np.array([[gx, gy]]))
    np.testing.assert_allclose(frame[0] @ frame[0].T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(frame[0]), 1.0)
    np.testing.assert_allclose(np.cross([1.0, 0.0, gx], [0.0, 1.0, gy]) / np.linalg.norm(np.cross([1.0, 0.0, gx], [0.0, 1.0, gy])), frame[0, 0], atol=1e-12)
    numeric = jacobian_fd(lambda g: surface_frame(g.reshape(1, 2))[0], np.array([gx, gy]))
    assert_jacobian_close(d_frame[0].reshape(2, 9).T, numeric, rtol=1e-6)


def test_blocks_are_exact_beyond_their_edge_bands_and_steps_blend():
    """Compact support: the top is at the block's height and the ground at 0 beyond the 2 cm bands; between
    two touching steps the height climbs monotonically from one to the other within one band."""
    h = STAIRS.height(np.array([[0.0, 0.0], [0.29, 0.0], [0.31, 0.4], [0.69, 0.0], [0.71, 0.0], [1.5, 0.49], [1.8, 0.0]]))[0]
    np.testing.assert_array_equal(h, [0.0, 0.0, 0.15, 0.15, 0.3, 0.3, 0.0])
    x = np.linspace(0.68, 0.72, 200)
    assert np.all(np.diff(STAIRS.height(np.stack([x, np.zeros_like(x)], axis=1))[0]) >= 0)
    mu = STAIRS.friction_at(np.array([[0.0, 0.0], [0.5, 0.0], [1.2, 0.0]]))[0]
    np.testing.assert_allclose(mu, [0.9, 0.6, 0.9])
    assert FLAT.flat and not STAIRS.flat


def test_edge_bands_are_zero_on_the_tops_and_the_ground_and_the_sharp_height_is_the_boxes():
    """The band measure is 0 beyond the 2 cm bands (on each top, on the ground, where two steps touch only within
    their shared band) and positive within them; the sharp height is each block's over its footprint."""
    points = np.array([[0.0, 0.0], [0.29, 0.0], [0.31, 0.4], [0.69, 0.0], [0.71, 0.0], [1.8, 0.0], [0.3, 0.0], [0.7, 0.0], [0.705, 0.0]])
    bands = STAIRS.edge_bands(points)[0]
    np.testing.assert_array_equal(bands[:6], 0.0)
    assert np.all(bands[6:] > 0.1)
    np.testing.assert_array_equal(STAIRS.sharp_height(points), [0.0, 0.0, 0.15, 0.15, 0.3, 0.0, 0.15, 0.3, 0.3])
    np.testing.assert_array_equal(FLAT.edge_bands(points)[0], 0.0)


def test_terrain_round_trips_through_its_dictionary():
    again = Terrain.from_dict(TEST_TERRAIN.to_dict())
    points = np.random.default_rng(0).uniform(-2, 2, size=(50, 2))
    for mine, theirs in zip(TEST_TERRAIN.height(points) + TEST_TERRAIN.friction_at(points), again.height(points) + again.friction_at(points)):
        np.testing.assert_array_equal(mine, theirs)
    assert Terrain.from_dict(None) is FLAT


# ---------------------------------------------------------------- task files

GO2_HOP = '''robot = "go2"
h = 0.02
target_displacement = [0.1, 0.0, 0.0]
[[phases]]
contacts = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]
duration = 0.1
[[phases]]
contacts = []
duration = 0.1
[[phases]]
contacts = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]
duration = 0.1
'''

GRID = np.add.outer(0.01 * np.arange(6), 0.02 * np.arange(5))  # (6, 5) heights


def _map_task(tmp_path, table: str, name: str = "mine.toml"):
    path = tmp_path / name
    path.write_text(GO2_HOP + table)
    return path


def test_height_map_from_npy_csv_or_inline_gives_the_same_terrain(tmp_path):
    """The three sources of a height map; a plane z = 0 over the feet, so the stance stands on it."""
    grid = np.zeros((8, 7))
    np.save(tmp_path / "grid.npy", grid)
    np.savetxt(tmp_path / "grid.csv", grid, delimiter=",")
    inline = "[" + ", ".join("[" + ", ".join("0.0" for _ in row) + "]" for row in grid) + "]"
    terrains = []
    for source in ('file = "grid.npy"', 'file = "grid.csv"', f"heights = {inline}"):
        path = _map_task(tmp_path, f"[terrain]\nfriction = 0.7\n[terrain.height_map]\n{source}\norigin = [-0.5, -0.4]\nresolution = 0.15\n")
        terrains.append(load_problem(path).terrain)
    for terrain in terrains:
        np.testing.assert_array_equal(terrain.height_map.heights, grid)
        assert terrain.friction == 0.7 and tuple(terrain.height_map.bounds[0]) == (-0.5, 0.55)
    assert load_problem(path).mu == 0.7


BAD_TERRAIN = {
    "wrong shape": ("[terrain.height_map]\nheights = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]\norigin = [0, 0]\nresolution = 0.1\n",
                    r"terrain.height_map.heights: a height map must be a 2-D grid of at least 4 x 4 heights.*\(3, 3\)"),
    "ragged rows": ("[terrain.height_map]\nheights = [[0.0, 0.0], [0.0]]\norigin = [0, 0]\nresolution = 0.1\n",
                    "terrain.height_map.heights must be a list of equally long rows"),
    "missing file": ('[terrain.height_map]\nfile = "nowhere.npy"\norigin = [0, 0]\nresolution = 0.1\n',
                     r"terrain.height_map.file: no file .*nowhere.npy"),
    "negative size": ("[[terrain.blocks]]\ncenter = [1.0, 0.0]\nsize = [-0.3, 1.0]\nheight = 0.2\n",
                      r"terrain.blocks\[0\].size must be positive, got -0.3"),
    "block key": ("[[terrain.blocks]]\ncenter = [1.0, 0.0]\nsize = [0.3, 1.0]\nheight = 0.2\ncolour = 3\n",
                  r"terrain.blocks\[0\]: unknown key 'colour'"),
    "overlap": ("[[terrain.blocks]]\ncenter = [1.0, 0.0]\nsize = [0.4, 1.0]\nheight = 0.2\n[[terrain.blocks]]\ncenter = [1.2, 0.0]\nsize = [0.4, 1.0]\nheight = 0.1\n",
                "terrain: blocks 0 and 1 overlap"),
    "stance off the terrain": ("[[terrain.blocks]]\ncenter = [0.0, 0.0]\nsize = [2.0, 2.0]\nheight = 0.2\n",
                               r"terrain: the start stance puts contact point \w+ 0.2000 m below the terrain"),
    "stance off the grid": ("[terrain.height_map]\nheights = " + str(GRID.tolist()) + "\norigin = [2.0, 2.0]\nresolution = 0.1\n",
                            r"terrain: the start stance puts contact point \w+ at .*beyond the height map's grid"),
}


@pytest.mark.parametrize("case", list(BAD_TERRAIN))
def test_bad_terrain_names_the_file_and_the_key_and_exits_2(tmp_path, capsys, case):
    table, message = BAD_TERRAIN[case]
    path = _map_task(tmp_path, table)
    with pytest.raises(ValueError, match=message) as error:
        load_problem(path)
    assert str(error.value).startswith(f"{path}: ") and "\n" not in str(error.value)
    assert main(["solve", str(path), "--out", str(tmp_path / "out"), "--no-viz"]) == 2
    assert re.search(message, capsys.readouterr().err)


def test_a_wrong_shape_in_a_map_file_names_the_file(tmp_path):
    np.save(tmp_path / "line.npy", np.zeros(10))
    path = _map_task(tmp_path, '[terrain.height_map]\nfile = "line.npy"\norigin = [0, 0]\nresolution = 0.1\n')
    with pytest.raises(ValueError, match=r"terrain.height_map.file \(.*line.npy\): a height map must be a 2-D grid.*\(10,\)"):
        read_task(path)


# ---------------------------------------------------------------- problems on terrain


@pytest.fixture(scope="module")
def step_up(tmp_path_factory):
    """A Go2 hop 0.45 m forward onto a 5 cm step (its edge at x = 0.24 m, between the front feet's start at
    0.209 m and the hind feet's landing at 0.272 m), 0.2 s of stance, flight and stance."""
    path = tmp_path_factory.mktemp("step") / "step.toml"
    path.write_text(GO2_HOP.replace("[0.1, 0.0, 0.0]", "[0.45, 0.0, 0.05]").replace("0.1\n", "0.2\n")
                    + "[[terrain.blocks]]\ncenter = [1.24, 0.0]\nsize = [2.0, 1.0]\nheight = 0.05\nfriction = 0.6\n")
    return load_problem(path)


def test_flat_ground_keeps_the_flat_rows_and_bounds(step_up):
    flat = Transcription(load_problem("big-jump"))
    assert not flat.rows_of("surface") and not flat.rows_of("surface_friction") and not flat.rows_of("surface_clearance")
    low, high = flat.variable_bounds()
    assert np.all(low[flat.layout.pos_cols[:, 2]] == 0.0) and np.all(high[flat.layout.pos_cols[:, 2]] == 0.0)
    t = Transcription(step_up)
    assert not t.rows_of("friction") and not t.rows_of("clearance")
    low, high = t.variable_bounds()
    assert np.all(np.isinf(low[t.layout.pos_cols[:, 2]])) and np.all(np.isinf(high[t.layout.pos_cols[:, 2]]))


def test_warm_start_puts_the_contact_points_on_the_surface(step_up):
    """The start's contact run at the start stance's points, the last run at the target stance's (on the
    step), the base moved with them: the surface rows hold exactly, and the kinematics rows of both runs."""
    t = Transcription(step_up)
    z = initial_guess(t.layout)
    g = t.constraints(z, np.zeros(t.n_constraints))
    assert np.abs(g[rows_of_label(t, "surface")]).max() == 0.0
    lay = t.layout
    last = lay.pos_cols[lay.pair_node == lay.n_nodes - 1]
    np.testing.assert_allclose(z[last][:, 2], 0.05, atol=1e-12)
    kinematics = np.concatenate([np.arange(label.start, label.stop) for label in t.rows_of("kinematics")])
    assert np.abs(g[kinematics]).max() < 1e-12
    np.testing.assert_allclose(t.trajectory(z)["q"][-1], step_up.target_q, atol=1e-12)


@pytest.fixture(scope="module")
def step_result(step_up):
    import lietraj

    result = lietraj.solve(step_up)
    assert result.converged, result.message
    return result


def test_a_hop_onto_a_step_converges_lands_on_it_and_verifies(step_result, tmp_path):
    """Solved with se3: the landing feet on the step's top, the node checks against the terrain within
    their tolerances; the result file keeps the terrain, and against flat ground the feet would float."""
    assert np.allclose(step_result.positions[-1, :, 2], 0.05, atol=1e-6)
    report = step_result.verify  # solve verified it
    node_checks = ("friction_excess", "contact_height", "penetration", "body_below_ground", "base_wrench")
    assert all(report[key] <= 1e-4 for key in node_checks), {key: report[key] for key in node_checks}
    again = load_result(save_result(step_result, tmp_path / "step.npz"))
    assert Terrain.from_dict(again.terrain).blocks == Terrain.from_dict(step_result.terrain).blocks
    assert verify(dataclasses.replace(step_result, terrain=None))["contact_height"] > 0.049
    assert report["contact_on_edge"] <= 1e-3
    under_feet = Terrain([Block((1.272, 0.0), (2.0, 1.0), 0.05)])  # its edge moved under the hind feet's landing, at 0.272 m
    assert verify(dataclasses.replace(step_result, terrain=under_feet.to_dict()))["contact_on_edge"] > 5e-3




def test_player_draws_the_terrain_and_plots_its_profile(step_result, tmp_path):
    from lietraj.viz import plot_result, write_html

    html = write_html(step_result, tmp_path / "motion.html").read_text(encoding="utf-8")
    commands = page_commands(html)
    terrain = [c for c in commands if b"/meshcat/terrain" in c]
    assert terrain and b"BufferGeometry" in terrain[0] and not any(b"/meshcat/ground" in c for c in commands)
    flat = write_html(dataclasses.replace(step_result, terrain=None), tmp_path / "flat.html").read_text(encoding="utf-8")
    assert not any(b"/meshcat/terrain" in c for c in page_commands(flat))
    assert plot_result(step_result, tmp_path / "plots.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


EXAMPLES = ("talos-box-jump", "go2-gap-jump", "g1-stairs")


@pytest.mark.parametrize("name", EXAMPLES)
def test_example_tasks_load_on_their_terrain_outside_the_study(name):
    """The examples in problems/ load by name (their stances on their terrain) and are none of the study's
    tasks; the warm start moves the base from the start to the target stance."""
    from lietraj.tasks import STUDY_TASKS

    problem = load_problem(name)
    assert not problem.terrain.flat and name not in STUDY_TASKS
    t = Transcription(problem)
    point_share, base_share = terrain_shares(t.layout)
    assert base_share[0] == 0.0 and base_share[-1] == 1.0 and np.all(np.diff(base_share) >= -1e-12)


def test_go2_gap_jump_solves_and_passes_every_check():
    """The gap example end to end (15 iterations here): converged, done, and verified beyond the grid, the flight
    over the gap replayed through forward dynamics included (the average dynamics, the default), and no point in
    contact on the gap's edge bands."""
    from lietraj.run import run_task

    result = run_task("go2-gap-jump")
    assert result.dynamics == "average" and result.converged and result.task_done
    assert result.verify["passed"], result.verify["failed"]
    assert result.verify["contact_on_edge"] == 0.0


def test_the_study_code_version_reads_no_example_task(tmp_path, monkeypatch):
    """The study's cache key hashes the study's task files only: an example added beside them keeps it."""
    import shutil

    import lietraj.tasks
    from lietraj.study.store import code_version
    from lietraj.tasks import STUDY_TASKS, problems_directory

    for task in STUDY_TASKS:
        shutil.copy(problems_directory() / f"{task}.toml", tmp_path)
    monkeypatch.setattr(lietraj.tasks, "problems_directory", lambda: tmp_path)
    before = code_version.__wrapped__()
    (tmp_path / "my-example.toml").write_text(GO2_HOP)
    assert code_version.__wrapped__() == before
    (tmp_path / "walk.toml").write_text(GO2_HOP)
    assert code_version.__wrapped__() != before
