"""Result files: exact round trip, clear errors on bad files, CSV export, files that name no path of this install."""

from __future__ import annotations

import csv
import dataclasses
import json
import shutil
import zipfile

import numpy as np
import pytest

import lietraj
import lietraj.robot_spec
import lietraj.robots
import lietraj.urdf
from lietraj.io import ARRAY_FIELDS, export_csv, export_json, load_result, load_trajectory, read_metadata, save_result
from lietraj.robots import robot_of, robots_directory


def test_round_trip_is_exact(synthetic_result, tmp_path):
    path = save_result(synthetic_result, tmp_path / "result.npz")
    assert path == tmp_path / "result.npz" and path.is_file()
    loaded = load_result(path)
    for field in dataclasses.fields(loaded):
        before, after = getattr(synthetic_result, field.name), getattr(loaded, field.name)
        if field.name in ARRAY_FIELDS:
            assert after.dtype == before.dtype and after.shape == before.shape, field.name
            assert after.tobytes() == before.tobytes(), field.name
        else:
            assert after == before and type(after) is type(before), field.name


def test_round_trip_keeps_nan_inf_and_none(synthetic_result, tmp_path):
    failed = dataclasses.replace(
        synthetic_result,
        converged=False,
        status=-1,
        constraint_violation=float("inf"),
        cost=float("nan"),
        task_done=None,
    )
    loaded = load_result(save_result(failed, tmp_path / "failed.npz"))
    assert loaded.constraint_violation == float("inf") and np.isnan(loaded.cost)
    assert loaded.task_done is None and loaded.converged is False and loaded.status == -1


def test_metadata_has_versions_and_date(synthetic_result, tmp_path):
    meta = read_metadata(save_result(synthetic_result, tmp_path / "r.npz"))
    assert set(meta["versions"]) == {"lietraj", "pinocchio", "ipopt"}
    assert all(isinstance(v, str) and v for v in meta["versions"].values())
    assert meta["date"][:2] == "20" and meta["robot"] == "go2" and meta["options"]["tol"] == 1e-6


def _assert_clear_error(path, *words):
    with pytest.raises(ValueError) as error:
        load_result(path)
    message = str(error.value)
    assert str(path) in message
    for word in words:
        assert word in message, message


def test_truncated_file(synthetic_result, tmp_path):
    good = save_result(synthetic_result, tmp_path / "good.npz").read_bytes()
    path = tmp_path / "truncated.npz"
    path.write_bytes(good[: len(good) // 2])
    _assert_clear_error(path, "truncated or corrupted")


def test_corrupted_file(synthetic_result, tmp_path):
    data = bytearray(save_result(synthetic_result, tmp_path / "good.npz").read_bytes())
    middle = len(data) // 2
    data[middle : middle + 64] = bytes(64)  # zero a block inside the compressed arrays
    path = tmp_path / "corrupted.npz"
    path.write_bytes(bytes(data))
    _assert_clear_error(path, "truncated or corrupted")


def test_foreign_npz(tmp_path):
    path = tmp_path / "foreign.npz"
    np.savez(path, x=np.arange(3))
    _assert_clear_error(path, "not a lietraj result", "metadata")


def test_foreign_zip_and_text(tmp_path):
    archive = tmp_path / "archive.npz"
    with zipfile.ZipFile(archive, "w") as z:
        z.writestr("readme.txt", "hello")
    _assert_clear_error(archive, "not a lietraj result")
    text = tmp_path / "notes.npz"
    text.write_text("time,x\n0,1\n")
    _assert_clear_error(text, "not an .npz")


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="no result file"):
        load_result(tmp_path / "nothing.npz")


def test_csv_header_and_rows(synthetic_result, tmp_path):
    path = export_csv(synthetic_result, tmp_path / "trajectory.csv")
    with open(path, newline="") as file:
        lines = file.read().splitlines()
    meta = [line for line in lines if line.startswith("#")]
    rows = list(csv.reader(line for line in lines if not line.startswith("#")))
    header, body = rows[0], rows[1:]
    r = synthetic_result
    nj, p = r.v.shape[1] - 6, len(r.contact_names)
    assert meta[0] == '# format = "lietraj-trajectory"' and '# robot = "go2"' in meta
    assert len(body) == len(r.times)
    assert len(header) == 1 + 7 + nj + 2 * (6 + nj) + nj + 3 * p + p == len(set(header))
    assert header[:8] == ["time", "base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw"]
    assert "q_FL_hip_joint" in header and "v_RR_calf_joint" in header and "tau_FR_thigh_joint" in header
    assert "v_base_wz" in header and "a_base_vx" in header and "a_FL_hip_joint" in header
    assert header[-p - 3 : -p] == ["RR_contact_fx", "RR_contact_fy", "RR_contact_fz"] and header[-1] == "RR_contact_active"
    table = np.array(body, dtype=float)
    assert np.allclose(table[:, 0], r.times)
    assert np.allclose(table[:, header.index("base_z")], r.q[:, 2])
    assert np.allclose(table[:, header.index("tau_FL_hip_joint")], r.tau[:, 0])
    assert np.allclose(table[:, header.index("a_base_wy")], r.a[:, 4])
    assert np.allclose(table[:, -p - 1], r.forces[:, -1, 2])
    assert np.array_equal(table[:, -p:] > 0.5, r.in_contact)


@pytest.mark.parametrize("suffix", [".csv", ".json"])
def test_trajectory_round_trip(synthetic_result, tmp_path, suffix):
    """Exported CSV and JSON read back to the same trajectory, schedule and metadata, to the last bit."""
    r = dataclasses.replace(synthetic_result, friction_coefficient=0.7, force_limit=321.0, target_q=synthetic_result.q[-1].copy())
    path = tmp_path / f"trajectory{suffix}"
    (export_csv if suffix == ".csv" else export_json)(r, path)
    back = load_trajectory(path)
    for name in ("times", "q", "v", "a", "tau", "forces", "in_contact", "target_q"):
        assert np.array_equal(getattr(back, name), getattr(r, name)), name
    assert back.contact_names == r.contact_names and back.robot == "go2"
    assert back.friction_coefficient == 0.7 and back.force_limit == 321.0 and back.start_q is None


def test_trajectory_file_errors_are_named(tmp_path):
    path = tmp_path / "other.json"
    path.write_text('{"times": [0, 1]}')
    with pytest.raises(ValueError, match="other.json is not a readable trajectory: missing q"):
        load_trajectory(path)
    with pytest.raises(ValueError, match="unknown trajectory format '.txt'"):
        (tmp_path / "x.txt").write_text("1")
        load_trajectory(tmp_path / "x.txt")


def _without_column(lines: list[str], name: str) -> list[str]:
    """The CSV's lines with one column dropped from the header and every row."""
    header = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    index = lines[header].split(",").index(name)
    return lines[:header] + [",".join(v for j, v in enumerate(line.split(",")) if j != index) for line in lines[header:]]


CSV_DAMAGE = {
    "a dropped joint column": (lambda lines: _without_column(lines, "q_FL_hip_joint"), "missing column(s) q_FL_hip_joint"),
    "a dropped force column": (lambda lines: _without_column(lines, "FL_contact_fz"), "missing column(s) FL_contact_fz"),
    "a dropped name": (lambda lines: [line.replace(",v_RR_calf_joint,", ",", 1) for line in lines], "missing column(s) v_RR_calf_joint"),
    "a short row": (lambda lines: lines[:-1] + [lines[-1].rpartition(",")[0]], "line 25 has 83 values, but the header names 84 columns"),
    "a long row": (lambda lines: lines[:-2] + [lines[-2] + ",0", lines[-1]], "line 24 has 85 values, but the header names 84 columns"),
    "text for a number": (lambda lines: lines[:-1] + ["fast," + lines[-1].partition(",")[2]], "line 25, column time: 'fast' is not a number"),
    "an unknown column": (lambda lines: [lines[i] + (",colour" if i == 3 else ",1" if i > 3 else "") for i in range(len(lines))],
                          "unknown column(s) colour"),
    "a bad metadata line": (lambda lines: lines[:1] + ["# robot = go2"] + lines[2:], "line 2 is not a '# key = JSON value' metadata line"),
}


@pytest.mark.parametrize("damage", list(CSV_DAMAGE))
def test_a_damaged_csv_is_named_in_lietraj_s_words(synthetic_result, tmp_path, damage):
    """Each damage gets one message that names the file and what is wrong (the column, the line), not
    numpy's parser hints ("use `usecols`") nor only the sizes it leads to ("nq=18 against 19")."""
    lines = export_csv(synthetic_result, tmp_path / "good.csv").read_text().splitlines()
    assert lines[3].startswith("time,") and len(lines) == 4 + 21
    change, message = CSV_DAMAGE[damage]
    path = tmp_path / "damaged.csv"
    path.write_text("\n".join(change(lines)) + "\n")
    with pytest.raises(ValueError) as error:
        load_trajectory(path)
    text = str(error.value)
    assert text.startswith(f"{path} is not a readable trajectory: ") and message in text, text
    assert "usecols" not in text and "\n" not in text


@pytest.fixture
def another_install(tmp_path, monkeypatch):
    """example-robot-data as another install has it: under another prefix (a link to this one's files)."""
    share = robots_directory().parent
    prefix = tmp_path / "other-prefix" / "share"
    prefix.mkdir(parents=True)
    (prefix / share.name).symlink_to(share, target_is_directory=True)

    def install():
        for module in (lietraj.urdf, lietraj.robots, lietraj.robot_spec):
            monkeypatch.setattr(module, "robots_directory", lambda: prefix / share.name / "robots")
        return prefix
    return install


def _recorded_text(path) -> str:
    """What a file records, as written: a result's metadata JSON, or a trajectory file's text."""
    return str(np.load(path)["metadata"]) if path.suffix == ".npz" else path.read_text()


@pytest.mark.parametrize("suffix", [".npz", ".csv", ".json"])
@pytest.mark.parametrize("robot", ["go2", "my-dog"])
def test_a_file_moved_to_another_folder_and_install_still_verifies(go2_hop, tmp_path, another_install, suffix, robot):
    """A built-in robot by its name, a robot of your own by its spec, its files by package:// (none of this
    install's paths): the file moved to another folder, under another prefix of example-robot-data, verifies."""
    result = dataclasses.replace(go2_hop, robot=robot)
    (tmp_path / "a").mkdir()
    written = {".npz": save_result, ".csv": export_csv, ".json": export_json}[suffix](result, tmp_path / "a" / f"hop{suffix}")
    text = _recorded_text(written)
    assert str(robots_directory().parent.parent) not in text and "site-packages" not in text
    assert "package://example-robot-data/robots/go2_description/urdf/go2.urdf" in text
    moved = tmp_path / "b" / "c" / written.name
    moved.parent.mkdir(parents=True)
    written.rename(moved)
    prefix = another_install()
    trajectory = load_trajectory(moved)
    assert trajectory.robot_spec["urdf_path"] == str(prefix / "example-robot-data/robots/go2_description/urdf/go2.urdf")
    robot_model = robot_of(trajectory)
    assert robot_model.urdf_path.is_relative_to(prefix)
    assert lietraj.verify(trajectory, robot_model)["passed"]


def test_a_urdf_of_your_own_is_named_relative_to_the_file(go2_hop, tmp_path):
    """A URDF outside example-robot-data: the result names it relative to its own folder, and a project
    folder moved whole (the URDF, the result) still verifies."""
    project = tmp_path / "project"
    (project / "robot").mkdir(parents=True)
    urdf = project / "robot" / "dog.urdf"
    shutil.copy(go2_hop.robot_urdf, urdf)
    spec = {**go2_hop.robot_spec, "name": "dog", "urdf_path": str(urdf), "package_dir": None}
    (project / "runs").mkdir()
    saved = save_result(dataclasses.replace(go2_hop, robot="dog", robot_spec=spec, robot_urdf=str(urdf)), project / "runs" / "result.npz")
    meta = json.loads(_recorded_text(saved))
    assert meta["robot_spec"]["urdf_path"] == meta["robot_urdf"] == "../robot/dog.urdf"
    moved = tmp_path / "elsewhere" / "project"
    moved.parent.mkdir()
    project.rename(moved)
    loaded = load_result(moved / "runs" / "result.npz")
    assert loaded.robot_spec["urdf_path"] == str(moved / "runs" / "../robot/dog.urdf")
    assert lietraj.verify(loaded)["passed"]


JSON_DAMAGE = {
    "a ragged row": (lambda r: r["q"][3].pop(), "q must be numbers, 21 x * (in rows of equal length)"),
    "a node short": (lambda r: r["forces"].pop(), "forces is 20 x 4 x 3, not 21 x 4 x 3 (N+1 = 21 times, P = 4 contact_names)"),
    "a contact name short": (lambda r: r["contact_names"].pop(), "forces is 21 x 4 x 3, not 21 x 3 x 3"),
    "text for a number": (lambda r: r["times"].__setitem__(2, "soon"), "times must be numbers, 21"),
    "a number for a list": (lambda r: r.__setitem__("times", 3), "times and contact_names must be lists"),
}


@pytest.mark.parametrize("damage", list(JSON_DAMAGE))
def test_a_damaged_json_trajectory_is_named_in_lietraj_s_words(synthetic_result, tmp_path, damage):
    record = json.loads(export_json(synthetic_result, tmp_path / "good.json").read_text())
    change, message = JSON_DAMAGE[damage]
    change(record)
    path = tmp_path / "damaged.json"
    path.write_text(json.dumps(record))
    with pytest.raises(ValueError) as error:
        load_trajectory(path)
    text = str(error.value)
    assert text.startswith(f"{path} is not a readable trajectory: ") and message in text, text
    assert "reshape" not in text and "inhomogeneous" not in text
