"""Plots, the self-contained HTML player, and the player rendered in headless Chromium."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from PIL import Image

import umsgpack

from lietraj import load_problem, load_robot
from lietraj.io import trajectory_result
from lietraj.result import Result
from lietraj.viz import plot_result, write_html
from lietraj.viz.compact import page_commands
from lietraj.viz.player import visual_models
from lietraj.viz.plots import body_turns, tilt, verdict


@pytest.fixture(scope="module")
def html_path(synthetic_result, tmp_path_factory) -> Path:
    return write_html(synthetic_result, tmp_path_factory.mktemp("player") / "motion.html")


def _meshcat_servers() -> list[int]:
    """Our child processes running a meshcat server (Linux /proc)."""
    pids = []
    for entry in Path("/proc").iterdir():
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (entry / "cmdline").read_bytes()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == os.getpid() and b"meshcat.servers.zmqserver" in cmdline:
            pids.append(int(entry.name))
    return pids


# ---------------------------------------------------------------- plots


def test_plot_png_written(synthetic_result, tmp_path):
    path = plot_result(synthetic_result, tmp_path / "plots.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = np.asarray(Image.open(path).convert("RGB"))
    assert image.shape[0] >= 800 and image.shape[1] >= 800
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 200  # lines, text, shading: not a blank page
    assert (image < 128).any(axis=2).mean() > 0.01  # some dark ink (text, axes)


def test_body_turns_follow_a_flip_through_gimbal_lock():
    """A back-flip with some yaw and a little roll: Euler angles jump near pitch -90 deg, the body turns do not."""
    pitch = np.linspace(0.0, -2 * np.pi, 80)
    q = np.zeros((len(pitch), 7))
    q[:, 3:7] = [pin.Quaternion(pin.rpy.rpyToMatrix(0.0, p, 0.3)).coeffs() for p in pitch]
    turns = body_turns(q)
    assert np.allclose(turns[:, 1], pitch, atol=1e-9) and np.allclose(turns[:, [0, 2]], 0.0, atol=1e-9)
    assert np.allclose(tilt(q), np.abs(np.angle(np.exp(1j * pitch))), atol=1e-7)
    q[:, 3:7] = [pin.Quaternion(pin.rpy.rpyToMatrix(0.05 * np.sin(p), p, 0.3)).coeffs() for p in pitch]
    steps = np.abs(np.diff(body_turns(q), axis=0))
    assert steps.max() < 0.1 and abs(body_turns(q)[-1, 1] + 2 * np.pi) < 0.05


# ---------------------------------------------------------------- HTML player


def test_html_is_self_contained(html_path):
    html = html_path.read_text(encoding="utf-8")
    assert html_path.stat().st_size > 1_000_000  # the meshes are inside
    assert not re.search(r"<script[^>]*\bsrc\s*=", html, re.IGNORECASE)
    assert not re.search(r"<link[^>]*\bhref\s*=\s*[\"']?(https?:)?//", html, re.IGNORECASE)
    assert "MeshCat.Viewer" in html and "viewer.animator.seek" in html
    assert 'fetch("' not in html
    assert "synthetic_trot" in html  # the title
    commands = [umsgpack.unpackb(c) for c in page_commands(html)]
    visuals = [c for c in commands if c["type"] == "set_object" and c["path"].startswith("/meshcat/robot/visuals/")]
    assert len(visuals) == 17 and sum(c["type"] == "set_animation" for c in commands) == 1  # Go2's 17 visuals


def random_motion(task: str) -> Result:
    """A study task's nodes, robot and contacts, with every joint at random within its limits at every node,
    the base turning a full turn and moving 1 m (its page is as large as a plan's: docs/guide/cli.md)."""
    problem = load_problem(task)
    model, n = problem.robot.model, problem.n_nodes
    rng = np.random.default_rng(0)
    q = np.tile(problem.start_q, (n, 1))
    q[:, 7:] = rng.uniform(np.maximum(model.lowerPositionLimit[7:], -np.pi), np.minimum(model.upperPositionLimit[7:], np.pi), (n, model.nq - 7))
    q[:, 0] += np.linspace(0.0, 1.0, n)
    q[:, 3:7] = [pin.Quaternion(pin.rpy.rpyToMatrix(0.0, angle, 0.0)).coeffs() for angle in np.linspace(0.0, 2 * np.pi, n)]
    zeros = np.zeros((n, model.nv))
    in_contact = problem.in_contact()[:, : len(problem.robot.contact_points)]
    forces = rng.normal(0.0, 100.0, in_contact.shape + (3,)) * in_contact[..., None]
    arrays = dict(times=problem.times, q=q, v=zeros, a=zeros, tau=zeros[:, 6:], forces=forces, in_contact=in_contact)
    return trajectory_result(arrays, {"robot": problem.robot.name, "contact_names": problem.robot.contact_points}, task)


@pytest.mark.parametrize("task", ["walk", "backflip", "sideflip"])  # each study robot's longest study task
def test_a_study_tasks_player_is_at_most_5_mb(task, tmp_path):
    """The meshes clustered and shared, the scene gzipped: at most 5 MB (it was 16-21 MB), still holding every visual."""
    result = random_motion(task)
    html = write_html(result, tmp_path / "motion.html")
    assert html.stat().st_size <= 5_000_000, f"{html.stat().st_size / 1e6:.2f} MB"
    commands = [umsgpack.unpackb(c) for c in page_commands(html.read_text(encoding="utf-8"))]
    drawn = {c["path"].rsplit("/", 1)[1] for c in commands if c["type"] == "set_object" and "/visuals/" in c["path"]}
    assert drawn == {g.name for g in visual_models(load_robot(result.robot))[1].geometryObjects}


def test_clustering_keeps_a_mesh_within_half_a_cell():
    """A sphere tessellated every 1.3 mm, on a 4 mm grid: fewer triangles, every vertex within half a cell's
    diagonal of the sphere, and no triangle with two corners in one cell."""
    from lietraj.viz.compact import cluster

    theta, phi = np.meshgrid(np.linspace(0.0, np.pi, 120), np.linspace(0.0, 2 * np.pi, 240), indexing="ij")
    points = 0.05 * np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)
    a, b, c, d = points[:-1, :-1], points[1:, :-1], points[1:, 1:], points[:-1, 1:]
    triangles = np.concatenate([np.stack([a, b, c], axis=-2), np.stack([a, c, d], axis=-2)]).reshape(-1, 3, 3)
    vertices, faces = cluster(triangles, 0.004)
    radius = np.linalg.norm(vertices * 0.004, axis=1)
    assert len(faces) < 0.2 * len(triangles) and vertices.dtype == np.int16
    assert np.abs(radius - 0.05).max() <= 0.5 * np.sqrt(3) * 0.004
    assert np.all((faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0]))


def test_write_html_closes_the_viewer_server(synthetic_result, tmp_path):
    if not Path("/proc/self/stat").exists():
        pytest.skip("needs /proc")
    before = set(_meshcat_servers())
    write_html(synthetic_result, tmp_path / "again.html")
    assert set(_meshcat_servers()) <= before


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        found = shutil.which(name)
        if found:
            return found
    return None


def _hiding(paths: list[str]) -> str:
    """A script that hides these meshcat paths once the player has loaded its animation."""
    calls = "".join(f'  viewer.set_property({path}, "visible", false);\n' for path in paths)
    return ("<script>\nvar hideTimer = setInterval(function () {\n  if (viewer.animator.actions.length === 0) { return; }\n"
            f"  clearInterval(hideTimer);\n{calls}}}, 20);\n</script>\n")


#: The robot and the force arrows: hidden, the background the robot is checked against.
_ROBOT = ['["meshcat", "robot"]', '["meshcat", "forces"]']


def _browser() -> str:
    browser = _chromium()
    if browser is None:
        message = "Chromium not found; install it with: apt-get install chromium"
        if "CI" in os.environ:
            pytest.fail(message + " (required when CI is set)")
        pytest.skip(message)
    return browser


def _screenshot(browser: str, html: Path, t: float, tmp_path: Path, name: str, hide: list[str] = ()) -> np.ndarray:
    """The player at time t in headless Chromium (800 x 600, software GL), with the paths ``hide`` hidden;
    fails if the page logs a script error."""
    page = html
    if hide:
        page = tmp_path / f"{name}.html"
        page.write_text(html.read_text(encoding="utf-8").replace("</body>", _hiding(hide) + "</body>", 1), encoding="utf-8")
    command = [
        browser, "--headless", "--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
        "--disable-gpu", "--no-first-run", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", f"--user-data-dir={tmp_path / ('profile-' + name)}", "--window-size=800,600",
        "--virtual-time-budget=5000", "--enable-logging=stderr", "--v=0", f"--screenshot={tmp_path / (name + '.png')}", f"{page.as_uri()}#t={t}",
    ]  # fmt: skip
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        _, err = process.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
        pytest.fail(f"chromium took over 120 s for the {name} screenshot")
    png = tmp_path / f"{name}.png"
    assert png.is_file(), f"no {name} screenshot; chromium said:\n{err.decode(errors='replace')[-2000:]}"
    errors = [line for line in err.decode(errors="replace").splitlines() if ":CONSOLE" in line and "Error" in line]
    assert not errors, f"the {name} page logged script errors:\n" + "\n".join(errors[:5])
    return np.asarray(Image.open(png).convert("RGB"), dtype=np.int16)


def test_player_renders_in_headless_chromium(html_path, tmp_path):
    browser = _browser()
    shots = {"early": (0.1, []), "late": (0.7, []), "background": (0.1, _ROBOT)}
    # one at a time: three browsers at once starve a loaded 2-core machine
    images = {name: _screenshot(browser, html_path, t, tmp_path, name, hide) for name, (t, hide) in shots.items()}

    centre = (slice(150, 450), slice(200, 550))  # left of meshcat's control panel

    def changed(a: np.ndarray, b: np.ndarray) -> float:
        return float((np.abs(a[centre] - b[centre]).max(axis=2) > 20).mean())

    # The whole Go2 covers about 6 % of this region; with meshes missing it is under 3 %.
    assert changed(images["early"], images["background"]) > 0.03, "the robot is not (fully) drawn in the centre"
    assert changed(images["late"], images["background"]) > 0.03, "the robot is not (fully) drawn in the centre"
    assert changed(images["early"], images["late"]) > 0.01, "the robot does not move between 0.1 s and 0.7 s"


def test_clustered_meshes_render_in_headless_chromium(tmp_path):
    """The G1 (STL meshes, drawn from the 1 mm grid) standing still: the robot changes the centre of the picture."""
    still = random_motion("backflip")
    still.q[:] = load_problem("backflip").start_q
    html = write_html(still, tmp_path / "g1.html")
    browser = _browser()
    robot, background = (_screenshot(browser, html, 0.1, tmp_path, name, hide) for name, hide in (("g1", []), ("empty", _ROBOT)))
    drawn = float((np.abs(robot - background)[150:450, 200:550].max(axis=2) > 20).mean())
    assert drawn > 0.08, f"the G1 changes {drawn:.1%} of the centre"


def test_terrain_renders_in_headless_chromium(synthetic_result, tmp_path):
    """A 0.3 m block beside the trotting Go2 is drawn: with the robot hidden, the picture differs from the same
    terrain with the block at height 0 (flat) where the block stands."""
    import dataclasses

    from lietraj.terrain import Block, Terrain

    browser = _browser()
    images = {}
    for name, height in (("block", 0.3), ("flat", 0.0)):
        terrain = Terrain([Block((0.9, 0.0), (0.6, 0.8), height)])
        html = write_html(dataclasses.replace(synthetic_result, terrain=terrain.to_dict()), tmp_path / f"{name}.html")
        images[name] = _screenshot(browser, html, 0.1, tmp_path, name, _ROBOT)
    drawn = float((np.abs(images["block"] - images["flat"]).max(axis=2) > 20).mean())
    assert drawn > 0.02, f"the block changes {drawn:.1%} of the picture"


def test_plot_title_gives_the_three_verdicts(go2_hop):
    """The title says converged, task done and verified, each in words, and names the worst failed checks."""
    import dataclasses

    assert verdict(go2_hop) == "converged, task done, verified"
    failed = dataclasses.replace(go2_hop, verify={"passed": False, "failed": ["slip", "a", "b", "c"]})
    assert verdict(failed) == "converged, task done, verification FAILED: slip, a, b and 1 more"
    assert verdict(dataclasses.replace(go2_hop, verify={})).endswith("not verified (no verifier report)")
    assert verdict(dataclasses.replace(go2_hop, converged=False, status=-1)) == "NOT converged (status -1)"
    assert verdict(dataclasses.replace(go2_hop, task_done=False)).startswith("converged, task NOT done")
