"""A 3D player for results: meshcat scenes with the robot's meshes, the ground (or terrain) and contact forces.

:func:`write_html` writes one self-contained HTML file (meshcat's static export,
with meshcat's own play/pause/reset buttons and time slider under
"Animations", made light by :mod:`lietraj.viz.compact`); :func:`show_live` plays
the motion in the live meshcat viewer. Open the HTML file with ``#t=0.5``
appended to its URL to show it paused at 0.5 s. Given a simulation (:func:`lietraj.simulate`), the
player also shows the simulated robot, a translucent blue ghost on the same time line.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation
from pinocchio.visualize import MeshcatVisualizer

from lietraj.result import Result
from lietraj.robots import Robot, robot_of, urdf_root_joint
from lietraj.terrain import Terrain
from lietraj.viz.compact import GridMeshVisualizer, compact_page

if TYPE_CHECKING:
    from lietraj.sim.run import SimulationReport

FPS = 30
FORCE_COLOR = 0xE8590C
GROUND_COLOR = 0xD8DDE2
#: The simulated robot's path in the scene (its own checkbox under Controls > Scene) and colour (RGBA).
GHOST = "simulated"
GHOST_RGBA = (0.15, 0.45, 1.0, 0.45)
#: Terrain drawn beyond the motion's bounding box (m), and its mesh's spacing at most (m).
TERRAIN_MARGIN = 0.6
TERRAIN_SPACING = 0.02

# Open the controls on the Animations folder, aim the camera (TARGET, three.js axes) and, once the
# animation is loaded (the scene's last command), tint the ghost's meshes (GHOST: [path, rgba] or null;
# in the page, as a COLLADA mesh's materials are its file's) and pause and seek when the URL ends with
# #t=SECONDS (the browser test uses this).
_PAGE_SCRIPT = """
<script>
(function () {
  viewer.gui.open();
  if (viewer.gui.__folders.Scene) { viewer.gui.__folders.Scene.close(); }
  viewer.controls.target.set(TARGET);
  viewer.controls.update();
  viewer.set_dirty();
  var ghost = GHOST;
  var m = /[#?&]t=([-+0-9.eE]+)/.exec(window.location.hash + window.location.search);
  var timer = setInterval(function () {
    if (viewer.animator.actions.length === 0) { return; }
    clearInterval(timer);
    if (ghost) {
      var rgba = ghost[1];
      var tint = function (material) {
        material = material.clone();
        if (material.color) { material.color.setRGB(rgba[0], rgba[1], rgba[2]); }
        material.opacity = rgba[3];
        material.transparent = true;
        material.depthWrite = false;
        return material;
      };
      viewer.scene_tree.find(ghost[0]).object.traverse(function (o) {
        if (o.material) { o.material = Array.isArray(o.material) ? o.material.map(tint) : tint(o.material); }
      });
      viewer.set_dirty();
    }
    if (!m) { return; }
    var t = parseFloat(m[1]);
    viewer.animator.pause();
    viewer.animator.seek(t);
    viewer.animator.display_progress(t);
  }, 20);
})();
</script>
"""


def visual_models(robot: Robot) -> tuple[pin.Model, pin.GeometryModel]:
    """The robot's model and visual geometry, reduced like ``robot.model`` when joints are locked."""
    if robot.urdf_path is None:
        raise ValueError(f"robot {robot.name!r} has no URDF, so no meshes to show")
    try:
        model, visual = pin.buildModelsFromUrdf(
            str(robot.urdf_path),
            package_dirs=[str(robot.package_dir)] if robot.package_dir else [],
            root_joint=urdf_root_joint(robot.urdf_path),
            geometry_types=pin.GeometryType.VISUAL,
        )
    except ValueError as error:  # a mesh not found
        raise ValueError(f"{error} (package folder: {robot.package_dir}; a task file's [robot] sets it with package_dir)") from None
    if robot.locked_joints:
        ids = [model.getJointId(name) for name in robot.locked_joints]
        model, (visual,) = pin.buildReducedModel(model, [visual], ids, pin.neutral(model))
    return model, visual


def _frame_times(start: float, end: float, fps: float) -> np.ndarray:
    """Times from ``start`` to ``end`` at about ``fps``."""
    return np.linspace(start, end, max(int(np.ceil((end - start) * fps)) + 1, 2))


def _weights(t: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each of ``times`` between samples t[k] and t[k + 1] at weight alpha (held at the ends)."""
    k = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 2)
    return k, np.clip((times - t[k]) / np.maximum(t[k + 1] - t[k], 1e-12), 0.0, 1.0)


def _interpolate(model: pin.Model, q: np.ndarray, k: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Configurations between q[k] and q[k + 1] at alpha, on the manifold."""
    return np.array([pin.interpolate(model, q[i], q[i + 1], a) for i, a in zip(k, alpha)])


def _resample(result: Result, model: pin.Model, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q (on the manifold) and contact positions of ``result`` at ``times``, between the nodes; the forces
    as the plan applies them, each node's over its hold (:class:`~lietraj.phases.TimeGrid`)."""
    k, alpha = _weights(result.times, times)
    w = alpha[:, None, None]
    positions = (1 - w) * result.positions[k] + w * result.positions[k + 1]
    held = [result.grid.node_at(t) for t in times]
    return _interpolate(model, result.q, k, alpha), result.forces[held], positions


def _placements(viz: MeshcatVisualizer, q: np.ndarray) -> np.ndarray:
    """(samples, visuals, 4, 4): the world placement of each visual at each configuration."""
    data, geom_data = viz.model.createData(), viz.visual_model.createData()
    placements = []
    for qi in q:
        pin.forwardKinematics(viz.model, data, qi)
        pin.updateGeometryPlacements(viz.model, data, viz.visual_model, geom_data)
        placements.append([m.homogeneous for m in geom_data.oMg])
    return np.array(placements)


def _simulated_track(viz: MeshcatVisualizer, simulated: SimulationReport, times: np.ndarray) -> tuple[list[str], np.ndarray]:
    """Load the simulated robot under :data:`GHOST` (the same meshes; the page script tints them); its
    visuals' paths and placements at ``times``."""
    viz.loadViewerModel(rootNodeName=GHOST)
    names = [viz.getViewerNodeName(g, pin.GeometryType.VISUAL) for g in viz.visual_model.geometryObjects]
    return names, _placements(viz, _interpolate(viz.model, simulated.q, *_weights(simulated.times, times)))


def _check_simulated(result: Result, simulated: SimulationReport) -> None:
    """A simulation of ``result``'s robot with a trajectory (at least two samples, a time each)."""
    times, q = np.shape(simulated.times), np.shape(simulated.q)
    if len(q) != 2 or q[0] < 2 or times != q[:1]:
        raise ValueError(f"the simulation has no trajectory to show (times of shape {times}, q of shape {q})")
    if q[1] != result.q.shape[1]:
        raise ValueError(f"the simulation has nq={q[1]} but the plan has nq={result.q.shape[1]}")


def _arrow_poses(
    start: np.ndarray, force: np.ndarray, metres_per_newton: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """Shaft pose (rotating +y onto the force), tip position and length of one force arrow."""
    length = float(np.linalg.norm(force)) * metres_per_newton
    pose = np.eye(4)
    pose[:3, 3] = start
    if length > 1e-6:
        pose[:3, :3] = pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), force / np.linalg.norm(force)).matrix()
    return pose, start + pose[:3, 1] * length, length


def _scaled(frame, pose: np.ndarray, scale) -> None:
    frame.set_transform(pose)
    frame.set_property("scale", "vector3", [float(s) for s in scale])


def build_scene(
    viz: MeshcatVisualizer,
    result: Result,
    robot: Robot,
    fps: float = FPS,
    force_scale: float = 0.5,
    simulated: SimulationReport | None = None,
) -> tuple[Animation, np.ndarray]:
    """Load robot, ground and force arrows into ``viz``, and the ``simulated`` robot as a ghost if given.

    ``force_scale`` is the arrow length, in metres, of a force equal to the robot's weight. With
    ``simulated``, the time line runs to the simulation's end, the plan holding its last node.

    Returns
    -------
    animation : meshcat.animation.Animation
        The motion, sampled at ``fps``.
    target : (3,) array
        Where the camera should look, in three.js world axes.
    """
    viewer = viz.viewer
    viz.loadViewerModel(rootNodeName="robot")
    end = float(result.times[-1]) if simulated is None else max(float(result.times[-1]), float(simulated.times[-1]))
    times = _frame_times(float(result.times[0]), end, fps)
    q, forces, positions = _resample(result, viz.model, times)
    tracks = [([viz.getViewerNodeName(g, pin.GeometryType.VISUAL) for g in viz.visual_model.geometryObjects],
               _placements(viz, q))]
    if simulated is not None:
        tracks.append(_simulated_track(viz, simulated, times))

    # The motion's bounding box (mesh origins, contact points, the ground) frames the camera.
    points = np.concatenate([placements[:, :, :3, 3].reshape(-1, 3) for _, placements in tracks] + [positions.reshape(-1, 3)])
    low, high = points.min(axis=0), points.max(axis=0)
    low[2] = min(low[2], 0.0)
    centre, size = 0.5 * (low + high), float(max(np.max(high - low), 0.3))
    height = float(max(robot.stance_q[2], 0.2))
    ground = 2 * size + max(60 * height, 30.0)
    terrain = Terrain.from_dict(result.terrain)
    if terrain.flat:
        viewer["ground"].set_object(mg.Box([ground, ground, 0.01]), mg.MeshLambertMaterial(color=GROUND_COLOR))
        viewer["ground"].set_transform(pin.SE3(np.eye(3), np.array([centre[0], centre[1], -0.0051])).homogeneous)
    else:
        viewer["terrain"].set_object(terrain_mesh(terrain, low[:2] - TERRAIN_MARGIN, high[:2] + TERRAIN_MARGIN),
                                     mg.MeshBasicMaterial(vertexColors=True))
    viewer["/Axes"].set_property("visible", False)
    viewer["/Grid"].set_property("visible", False)
    # Camera: from the right, a little in front and above, looking at the box's centre. meshcat's
    # camera lives in three.js world axes (y up: (x, z, -y)); it looks at the origin until the
    # page script moves the orbit target (see ``write_html``).
    target = np.array([centre[0], centre[2], -centre[1]])
    direction = np.array([0.55, 0.35, 0.75])
    eye = target + (1.05 * size + 0.3) * direction / np.linalg.norm(direction)
    viewer["/Cameras/default/rotated/<object>"].set_property("position", eye.tolist())

    radius = 0.006 + 0.01 * height
    head = 5 * radius
    for name in result.contact_names:
        for part, geometry in (
            ("shaft", mg.Cylinder(1.0, radius)),
            ("head", mg.Cylinder(head, radiusTop=0.0, radiusBottom=2.2 * radius)),
        ):
            node = viewer[f"forces/{name}/{part}/body"]
            node.set_object(geometry, mg.MeshLambertMaterial(color=FORCE_COLOR))
            offset = 0.5 * (1.0 if part == "shaft" else head)  # the cylinder's base at the node's origin
            node.set_transform(pin.SE3(np.eye(3), np.array([0.0, offset, 0.0])).homogeneous)

    metres_per_newton = force_scale / robot.weight
    for names, _ in tracks:
        for name, g in zip(names, viz.visual_model.geometryObjects):  # a mesh's scale is fixed: not animated
            viewer[name].set_property("scale", [float(s) for s in g.meshScale])
    animation = Animation(default_framerate=fps)
    for i, ti in enumerate(times):
        with animation.at_frame(viewer, (ti - times[0]) * fps) as frame:
            for names, placements in tracks:
                for name, placement in zip(names, placements[i]):
                    frame[name].set_transform(placement)
            for j, name in enumerate(result.contact_names):
                pose, tip, length = _arrow_poses(positions[i, j], forces[i, j], metres_per_newton)
                shown = 1.0 if length > 1e-3 else 1e-6
                _scaled(frame[f"forces/{name}/shaft"], pose, (shown, max(length, 1e-6), shown))
                pose[:3, 3] = tip
                _scaled(frame[f"forces/{name}/head"], pose, (shown,) * 3)
    return animation, target


def terrain_mesh(terrain: Terrain, low: np.ndarray, high: np.ndarray) -> mg.TriangularMeshGeometry:
    """The terrain's surface over the rectangle low .. high (x, y) as triangles on a grid as fine as its
    block edges' bands (at most :data:`TERRAIN_SPACING`; float32 and uint32 arrays), shaded by its slope (light from above, ahead and to the
    left, baked into the vertex colours: no lighting needed) and tinted by its height."""
    spacing = min(TERRAIN_SPACING, terrain.edge)
    nx, ny = (int(np.ceil((b - a) / spacing)) + 1 for a, b in zip(low, high))
    x, y = np.meshgrid(np.linspace(low[0], high[0], nx), np.linspace(low[1], high[1], ny), indexing="ij")
    xy = np.stack([x.ravel(), y.ravel()], axis=1)
    height, gradient, _ = terrain.height(xy)
    normal = np.concatenate([-gradient, np.ones((len(xy), 1))], axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    light = np.array([-0.4, 0.3, 1.0]) / np.linalg.norm([-0.4, 0.3, 1.0])
    shade = 0.55 + 0.45 * np.clip(normal @ light, 0.0, 1.0)
    span = max(float(np.ptp(height)), 1e-9)
    tint = (height - height.min()) / span
    base = np.array([0xD8, 0xDD, 0xE2]) / 255.0 * (1 - tint[:, None]) + np.array([0xC9, 0xB8, 0x9B]) / 255.0 * tint[:, None]
    index = np.arange(nx * ny).reshape(nx, ny)
    corner = index[:-1, :-1].ravel()
    faces = np.concatenate([np.stack([corner, corner + ny, corner + ny + 1], axis=1),
                            np.stack([corner, corner + ny + 1, corner + 1], axis=1)])
    vertices = np.column_stack([xy, height]).astype(np.float32)
    return mg.TriangularMeshGeometry(vertices, faces.astype(np.uint32), color=(base * shade[:, None]).astype(np.float32))


def _start(result: Result, open_browser: bool = False, robot: Robot | None = None) -> tuple[MeshcatVisualizer, Robot]:
    """A visualizer for ``result``'s robot (a study robot by name unless given), with its own meshcat server."""
    robot = robot or robot_of(result)
    model, visual = visual_models(robot)
    if result.q.shape[1] != model.nq:
        raise ValueError(f"result has nq={result.q.shape[1]} but robot {result.robot!r} has nq={model.nq}")
    viz = GridMeshVisualizer(model, None, visual)
    with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL
        viz.initViewer(open=open_browser)
    return viz, robot


def _close(viz: MeshcatVisualizer) -> None:
    """Stop the viewer's server process."""
    window = viz.viewer.window
    window.zmq_socket.close(linger=0)
    if window.server_proc is not None:
        window.server_proc.kill()
        window.server_proc.wait()


_LEGEND = """<div style="position: fixed; bottom: 8px; left: 8px; padding: 4px 8px; background: rgba(255, 255, 255, 0.85);
 font: 13px sans-serif; pointer-events: none">planned: the robot's colours &middot;
 <span style="color: COLOR">&#9632; simulated in MuJoCo (VERDICT)</span> &middot; Controls &gt; Scene &gt; GHOST hides it</div>
"""


def _legend(simulated: SimulationReport) -> str:
    """Which robot is which, and the simulation's verdict, over the scene's bottom left corner."""
    red, green, blue, _ = (int(255 * c) for c in GHOST_RGBA)
    verdict = "executed" if simulated.executed else "NOT executed: " + ", ".join(simulated.failed)
    if simulated.fall_reason:
        verdict += f"; {simulated.fall_reason}"
    return _LEGEND.replace("COLOR", f"#{red:02x}{green:02x}{blue:02x}").replace("VERDICT", verdict).replace("GHOST", GHOST)


def write_html(result: Result, path: str | os.PathLike, fps: float = FPS, force_scale: float = 0.5,
               robot: Robot | None = None, simulated: SimulationReport | None = None) -> Path:
    """Write one self-contained, offline HTML file playing ``result`` in real time.

    The file holds the robot's meshes, the ground (the result's terrain as a mesh, :func:`terrain_mesh`),
    contact forces as arrows
    (``force_scale`` metres per body weight) and meshcat's play/pause and time
    slider, packed by :func:`lietraj.viz.compact.compact_page` (2-3.2 MB for the study's tasks). It loops; append ``#t=SECONDS`` to its URL to open it paused there.
    Pass ``robot`` for a robot of your own (study robots are found by name). With ``simulated`` (a
    :class:`lietraj.sim.run.SimulationReport` of ``result``), the simulated robot moves with the plan as a
    translucent ghost under the scene's path :data:`GHOST`, drawn from the same mesh payloads.
    """
    if simulated is not None:
        _check_simulated(result, simulated)
    viz, robot = _start(result, robot=robot)
    try:
        animation, target = build_scene(viz, result, robot, fps, force_scale, simulated)
        viz.viewer.set_animation(animation, play=True, repetitions=1_000_000)
        html = viz.viewer.static_html()
    finally:
        _close(viz)
    shown, legend, ghost = ("", "", "null") if simulated is None else (
        " · planned and simulated", _legend(simulated), json.dumps([["meshcat", GHOST], GHOST_RGBA]))
    title = f"{result.task} · {result.robot} · {result.representation}{shown} · lietraj"
    html = html.replace("<title>MeshCat</title>", f"<title>{title}</title>", 1)
    html = compact_page(html)
    script = _PAGE_SCRIPT.replace("TARGET", ", ".join(f"{x:.4f}" for x in target)).replace("GHOST", ghost)
    html = html.replace("</body>", legend + script + "</body>", 1)
    path = Path(path)
    path.write_text(html, encoding="utf-8")
    return path


def show_live(result: Result, open_browser: bool = True, block: bool = True, fps: float = FPS,
              robot: Robot | None = None) -> str:
    """Play ``result`` in the live meshcat viewer (looping, with meshcat's time slider).

    With ``block`` (the default) this waits for Enter or Ctrl-C, then stops the
    viewer's server. Without it, the server lives until this Python process
    exits. Returns the viewer's URL.
    """
    viz, robot = _start(result, open_browser, robot)
    try:
        animation, _ = build_scene(viz, result, robot, fps)
        viz.viewer.set_animation(animation, play=True, repetitions=1_000_000)
        url = viz.viewer.url()
        print(f"meshcat viewer at {url}")
        if block:
            try:
                input("Press Enter to close the viewer... ")
            except (KeyboardInterrupt, EOFError):
                pass
    except BaseException:
        _close(viz)
        raise
    if block:
        _close(viz)
    return url
