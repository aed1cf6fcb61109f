"""The player with the simulated robot as a ghost: its own path and tracks, the plan's meshes shared, the CLI."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import umsgpack

from lietraj.cli import main
from lietraj.io import save_result
from lietraj.sim.run import SimulationReport
from lietraj.viz import write_html
from lietraj.viz.compact import SHARED_PAYLOAD, _LOAD, page_commands
from lietraj.viz.player import GHOST

from test_own_robot import solo_task
from test_viz import _ROBOT, _browser, _screenshot, random_motion

GHOST_PATH = f"/meshcat/{GHOST}/visuals/"


def fake_simulation(result, offset: float = 0.4, settle_s: float = 0.5) -> SimulationReport:
    """The plan at 1 kHz, held to ``settle_s`` past its end, its base ``offset`` m to the left: a report
    with a trajectory, as :func:`lietraj.simulate` returns (no MuJoCo)."""
    times = np.arange(result.times[0] + 1e-3, result.times[-1] + settle_s, 1e-3)
    q = result.q[np.clip(np.searchsorted(result.times, times) - 1, 0, len(result.times) - 1)].copy()
    q[:, 1] += offset
    errors = np.zeros(len(result.times))
    return SimulationReport(False, True, ["fell"], {}, times, q, errors, errors, fall_reason="a test")


@pytest.fixture(scope="module")
def pages(synthetic_result, tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("ghost")
    return {"plain": write_html(synthetic_result, folder / "plain.html"),
            "ghost": write_html(synthetic_result, folder / "ghost.html", simulated=fake_simulation(synthetic_result))}


def _visual_spans(html: str) -> dict[str, set[tuple[int, int]]]:
    """Per robot path (robot, ghost), the blob spans of at least SHARED_PAYLOAD bytes its meshes' commands use."""
    spans = json.loads(_LOAD.search(html).group(2))
    found: dict[str, set[tuple[int, int]]] = {"/meshcat/robot/visuals/": set(), GHOST_PATH: set()}
    for command, own in zip(page_commands(html), spans):
        value = umsgpack.unpackb(command)
        for prefix in found:
            if value["type"] == "set_object" and value["path"].startswith(prefix):
                found[prefix] |= {(start, length) for start, length in own if length >= SHARED_PAYLOAD}
    return found


def test_the_ghost_has_its_own_path_and_tracks_to_the_simulations_end(pages, synthetic_result):
    commands = [umsgpack.unpackb(c) for c in page_commands(pages["ghost"].read_text(encoding="utf-8"))]
    drawn = {c["path"] for c in commands if c["type"] == "set_object" and "/visuals/" in c["path"]}
    ghost = {p for p in drawn if p.startswith(GHOST_PATH)}
    assert len(ghost) == 17 and {p.replace(GHOST_PATH, "/meshcat/robot/visuals/") for p in ghost} == drawn - ghost
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    tracks = {a["path"]: a["clip"] for a in animation["animations"]}
    assert ghost <= set(tracks)
    clip = tracks[min(ghost)]
    end = max(key["time"] for track in clip["tracks"] for key in track["keys"]) / clip["fps"]
    assert end == pytest.approx(synthetic_result.times[-1] - synthetic_result.times[0] + 0.5, abs=2 / clip["fps"])


def test_the_ghost_reuses_the_plans_mesh_payloads(pages):
    """The ghost's meshes point at the plan's payloads in the page's blob: the file grows by its tracks only."""
    spans = _visual_spans(pages["ghost"].read_text(encoding="utf-8"))
    assert spans[GHOST_PATH] and spans[GHOST_PATH] <= spans["/meshcat/robot/visuals/"]
    plain, ghost = pages["plain"].stat().st_size, pages["ghost"].stat().st_size
    assert 0 < ghost - plain < 0.02 * plain, f"{plain / 1e6:.3f} MB without the ghost, {ghost / 1e6:.3f} MB with it"


def test_the_largest_study_player_with_a_ghost_is_at_most_5_mb(tmp_path):
    """The Go2's sideflip, every joint at random (test_viz's size test), with its ghost: still at most 5 MB."""
    result = random_motion("sideflip")
    html = write_html(result, tmp_path / "motion.html", simulated=fake_simulation(result, offset=0.0))
    assert html.stat().st_size <= 5_000_000, f"{html.stat().st_size / 1e6:.2f} MB"


def test_the_page_says_which_robot_is_which(pages):
    html = pages["ghost"].read_text(encoding="utf-8")
    assert "planned and simulated" in re.search(r"<title>(.*?)</title>", html).group(1)
    assert "simulated in MuJoCo (NOT executed: fell; a test)" in html and f'var ghost = [["meshcat", "{GHOST}"]' in html
    assert "simulated in MuJoCo" not in pages["plain"].read_text(encoding="utf-8")


@pytest.mark.parametrize("change, message", [(lambda q: q[:1], "no trajectory"), (lambda q: q[:, :-1], "nq=")])
def test_a_simulation_without_a_trajectory_is_refused(synthetic_result, tmp_path, change, message):
    report = fake_simulation(synthetic_result)
    report.q = change(report.q)
    with pytest.raises(ValueError, match=message):
        write_html(synthetic_result, tmp_path / "ghost.html", simulated=report)
    assert not (tmp_path / "ghost.html").exists()


def test_simulate_html_writes_the_player_with_the_ghost(go2_hop, tmp_path, capsys):
    path = save_result(go2_hop, tmp_path / "hop.npz")
    assert main(["simulate", str(path), "--html", str(tmp_path / "player" / "sim.html")]) == 0
    assert f"wrote {tmp_path / 'player' / 'sim.html'}" in capsys.readouterr().out
    commands = [umsgpack.unpackb(c) for c in page_commands((tmp_path / "player" / "sim.html").read_text(encoding="utf-8"))]
    assert any(c["type"] == "set_object" and c["path"].startswith(GHOST_PATH) for c in commands)


def test_solve_simulate_puts_the_ghost_into_motion_html(go2_hop, tmp_path, monkeypatch):
    """The solve (here the hop, as test_simulate does) and its simulation: motion.html holds the ghost
    (the plots left empty, for time)."""
    import lietraj.run
    import lietraj.viz.plots

    monkeypatch.setattr(lietraj.run, "run_task", lambda *args, **kwargs: go2_hop)
    for name in ("plot_result", "plot_simulation"):
        monkeypatch.setattr(lietraj.viz.plots, name, lambda *args: Path(args[-1]).touch())
    assert main(["solve", str(solo_task(tmp_path)), "--simulate", "--out", str(tmp_path / "out"), "--quiet"]) == 0
    html = (tmp_path / "out" / "motion.html").read_text(encoding="utf-8")
    assert "simulated in MuJoCo (executed)" in html and _visual_spans(html)[GHOST_PATH]


@pytest.mark.parametrize("where, message", [("file", "cannot write the outputs"), ("folder", "is a folder"), ("missing", "no trajectory file")])
def test_a_bad_html_path_or_missing_trajectory_is_one_line_and_exit_2(go2_hop, tmp_path, capsys, where, message):
    """Refused before the simulation runs."""
    path = save_result(go2_hop, tmp_path / "hop.npz")
    html = {"file": path / "sim.html", "folder": tmp_path, "missing": tmp_path / "sim.html"}[where]
    trajectory = tmp_path / "missing.npz" if where == "missing" else path
    assert main(["simulate", str(trajectory), "--html", str(html)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "sim.html").exists()


def test_the_ghost_renders_blue_in_headless_chromium(pages, tmp_path):
    """With the plan hidden, the ghost changes the picture, in blue; the page logs no script error (_screenshot)."""
    browser = _browser()
    ghost = ['["meshcat", "simulated"]']
    images = {name: _screenshot(browser, pages["ghost"], 0.5, tmp_path, name, hide)
              for name, hide in (("ghost", _ROBOT), ("empty", _ROBOT + ghost))}
    changed = np.abs(images["ghost"] - images["empty"]).max(axis=2) > 20
    assert changed.mean() > 0.01, f"the ghost changes {changed.mean():.1%} of the picture"
    red, _, blue = (images["ghost"][changed][:, c].mean() for c in range(3))
    assert blue - red > 30, f"the ghost is not blue (mean red {red:.0f}, blue {blue:.0f})"
