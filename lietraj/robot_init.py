"""A task file to start from for a robot of your own: ``lietraj robots`` and ``lietraj init``.

:func:`installed_robots` lists example-robot-data's URDFs that a ``[robot]`` table can load;
:func:`init_task` writes a first hop for a URDF: its feet (leaf links whose names look like feet,
the lowest at the reference pose), its stance (an SRDF's standing state, else the URDF's zero pose
lowered onto the ground) and three phases, each key with a comment.
"""

from __future__ import annotations

import functools
import re
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .robots import GRAVITY
from .urdf import PACKAGE, PARENT_TYPES, ContactPoint, find_frame, lower_to_ground, portable_path, robots_directory, urdf_model, urdf_root_joint

#: A leaf link with one of these words in its name is a foot candidate (any case; words split at
#: non-letters and at camel case: ``LFoot`` and ``FL_FOOT`` are feet, ``TorsoLeft`` is not a sole).
FOOT_WORDS = frozenset({"foot", "feet", "toe", "toes", "sole", "ankle", "heel", "contact"})
_WORD = re.compile(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+")


def looks_like_a_foot(name: str) -> bool:
    """Whether a link's name has a word of :data:`FOOT_WORDS`."""
    return any(word.lower() in FOOT_WORDS for word in _WORD.findall(name))
#: m: candidates this close to the lowest one stand on the ground at the reference pose.
FOOT_HEIGHT_TOLERANCE = 0.02
#: The SRDF states that are a robot standing, in order of preference.
STANDING_STATES = ("standing", "half_sitting", "stand")
#: The first hop: stance, flight, stance durations (s), the node step (s) and the forward target (m).
HOP_DURATIONS = (0.3, 0.15, 0.3)
HOP_STEP = 0.025
HOP_FORWARD = 0.1
#: The first hop's acceleration cost (s^4/rad^2): none. On ANYmal C, 1e-6 and 1e-4 drove the knees to their torque
#: limit and, with a force-rate bound of 20 per second or more, 1e-4 did not converge in 200 iterations
#: (docs/guide/own-robot.md, docs/bench-own-robot.txt).
HOP_W_A = 0.0
#: The first hop's force-rate bound, per second, as a share of the robot's weight per foot: a foot's force may
#: change by at most this many times its share of m g in one second (Solo-12 fell at 20, executed at 40).
HOP_FORCE_RATE = 40.0
#: The first hop's torque-rate bound (1/s): each joint torque may change by at most this many times its effort limit
#: in one second. On init's hops of ANYmal C, Solo-12, A1, Go1 and HyQ the same iterations (+-1) and verdicts as
#: without; with w_a = 1e-4 and no force rate ANYmal C took 65 iterations instead of 117, its peak rate 20 limits
#: per second instead of 45.6; 10 cost three shipped examples their execution (docs/bench-smooth.txt).
HOP_TORQUE_RATE = 20.0
#: An effort (N m) or velocity (rad/s) limit at least this large is a URDF's placeholder, not an actuator's.
PLACEHOLDER_LIMIT = 1000.0


@dataclass(frozen=True)
class Feet:
    """The feet found in a URDF: ``feet`` stand on the ground at the reference pose; ``candidates`` are
    every foot-like leaf link with its height (m) there, lowest first; ``named``: whether any leaf link's
    name looks like a foot's (if none does, the candidates are every leaf link)."""

    feet: tuple[str, ...]
    candidates: tuple[tuple[str, float], ...]
    named: bool


@dataclass(frozen=True)
class InstalledRobot:
    """A URDF of the installed example-robot-data that a ``[robot]`` table can load."""

    name: str
    urdf: Path
    joints: int
    own_floating_joint: bool
    feet: tuple[str, ...]

    @property
    def urdf_text(self) -> str:
        """The URDF as a task file names it: ``package://example-robot-data/...``."""
        return portable_path(self.urdf, self.urdf.parent)


def _readable_urdf(path: Path) -> bool:
    """Whether ``path`` is a URDF with a named ``<robot>`` (Pinocchio prints to the terminal on the others)."""
    try:
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError:
        return False
    return root.tag == "robot" and bool(root.get("name"))


def mesh_package_dir(urdf: Path) -> Path | None:
    """The folder that holds the packages the URDF's ``package://PACKAGE/...`` meshes name: the parent of
    a folder of that name above the URDF, or, for ``example-robot-data``, the installed one's. None if the
    URDF names no package, or not all of them are found in one folder."""
    uris = [e.get("filename", "") for e in ElementTree.parse(urdf).getroot().iter("mesh")]
    packages = {uri[len("package://"):].split("/")[0] for uri in uris if uri.startswith("package://")}
    if not packages:
        return None
    folders = set()
    for package in packages:
        above = [folder.parent for folder in urdf.resolve().parents if folder.name == package]
        if not above and package == PACKAGE.removeprefix("package://").rstrip("/"):
            above = [robots_directory().parent.parent]
        folders.add(above[0] if above else None)
    return folders.pop() if len(folders) == 1 and None not in folders else None


def standing_state(urdf: Path, model: pin.Model) -> tuple[Path, str] | None:
    """The SRDF beside the URDF's package (``<package>/srdf/``) and its standing state, if it ships one:
    the SRDF named as the URDF, else the one whose name is the longest start of the URDF's (``solo`` for
    ``solo12``), with a state of :data:`STANDING_STATES`."""
    folder = urdf.parent.parent / "srdf"
    srdfs = sorted(folder.glob("*.srdf")) if folder.is_dir() else []
    matching = sorted((s for s in srdfs if urdf.stem.startswith(s.stem)), key=lambda s: -len(s.stem))
    for srdf in matching:
        model = model.copy()
        try:
            pin.loadReferenceConfigurations(model, str(srdf), False)
        except (RuntimeError, ValueError):
            continue
        states = [entry.key() for entry in model.referenceConfigurations]
        for state in STANDING_STATES:
            if state in states:
                return srdf, state
    return None


def reference_pose(model: pin.Model, urdf: Path) -> tuple[np.ndarray, tuple[Path, str] | None]:
    """The pose to find the feet at: the SRDF's standing state if there is one, else the zero pose with each
    one-coordinate joint moved into its limits (Laikago's calves cannot be straight)."""
    standing = standing_state(urdf, model)
    if standing is not None:
        with_states = model.copy()
        pin.loadReferenceConfigurations(with_states, str(standing[0]), False)
        return np.array(with_states.referenceConfigurations[standing[1]]), standing
    q = pin.neutral(model)
    for joint in range(2, model.njoints):
        if model.nqs[joint] == 1:
            i = model.idx_qs[joint]
            q[i] = np.clip(q[i], model.lowerPositionLimit[i], model.upperPositionLimit[i])
    return q, None


def find_feet(model: pin.Model, q: np.ndarray) -> Feet:
    """The leaf links (no joint hangs from them) whose names look like feet (:func:`looks_like_a_foot`; every leaf
    link if none does), and of those the ones within :data:`FOOT_HEIGHT_TOLERANCE` of the lowest at ``q``."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    parents = {f.parentFrame for f in model.frames if f.type in (pin.FrameType.JOINT, pin.FrameType.FIXED_JOINT)}
    leaves = [(f.name, float(data.oMf[i].translation[2])) for i, f in enumerate(model.frames)
              if f.type == pin.FrameType.BODY and i not in parents and i > 0]
    named = [leaf for leaf in leaves if looks_like_a_foot(leaf[0])]
    candidates = sorted(named or leaves, key=lambda leaf: leaf[1])
    if not candidates:
        return Feet((), (), False)
    lowest = candidates[0][1]
    feet = tuple(sorted(name for name, z in candidates if z <= lowest + FOOT_HEIGHT_TOLERANCE))
    return Feet(feet, tuple(candidates), bool(named))


def _package_name(urdf: Path, robots: Path) -> str:
    """``anymal_c_simple`` for ``anymal_c_simple_description/...``, ``talos`` for ``talos_data/...``."""
    return re.sub(r"_(description|data)$", "", urdf.relative_to(robots).parts[0])


@functools.lru_cache(maxsize=2)
def installed_robots(every: bool = False) -> tuple[InstalledRobot, ...]:
    """The URDFs of the installed example-robot-data that load with a free-flyer root and have feet (leaf
    links named like feet; ``every``: also the others, arms and hands), by name: the file's (``solo12``)
    where the package holds several URDFs, else the package's (``anymal_c_simple``); the package's and the
    file's where that name is taken twice."""
    robots = robots_directory()
    urdfs = [u for u in sorted(robots.rglob("*.urdf")) if _readable_urdf(u)]
    stems = [u.stem for u in urdfs]
    packages = [_package_name(u, robots) for u in urdfs]
    names = [stem if packages.count(package) > 1 and stems.count(stem) == 1 else package
             for stem, package in zip(stems, packages)]
    names = [f"{package}_{stem}" if names.count(name) > 1 else name for name, stem, package in zip(names, stems, packages)]
    found = []
    for urdf, name in zip(urdfs, names):
        try:
            model = urdf_model(urdf)
        except (ValueError, RuntimeError):
            continue
        q, _ = reference_pose(model, urdf)
        feet = find_feet(model, q)
        if every or feet.named:
            found.append(InstalledRobot(name, urdf, model.nv - 6, urdf_root_joint(urdf) is None, feet.feet))
    return tuple(found)


def installed_robot(name: str) -> InstalledRobot:
    """The installed robot of that name (:func:`installed_robots`); ValueError naming them if none."""
    robots = installed_robots(every=True)
    for robot in robots:
        if robot.name == name:
            return robot
    raise ValueError(f"no installed robot {name!r} (lietraj robots --all lists them)")


def format_robots(robots: tuple[InstalledRobot, ...]) -> str:
    """The table ``lietraj robots`` prints."""
    rows = [("name", "joints", "root", "feet", "urdf")]
    rows += [(r.name, str(r.joints), "own floating" if r.own_floating_joint else "free-flyer added",
              str(len(r.feet)), r.urdf_text) for r in robots]
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row[:4], widths)) + "  " + row[4] for row in rows]
    return "\n".join(lines)


def _number(x: float) -> str:
    """A float for TOML, exactly (a rounded joint at its limit would leave it)."""
    return repr(float(x))


def _stance_lines(model: pin.Model, q: np.ndarray) -> list[str]:
    """``stance = [...]`` over several lines, each joint's value with its name."""
    base = ", ".join(_number(x) for x in q[:7])
    lines = ["stance = [", f"    {base},   # base x y z (m), quaternion x y z w"]
    for joint in range(2, model.njoints):
        i, n = model.idx_qs[joint], model.nqs[joint]
        values = ", ".join(_number(x) for x in q[i:i + n])
        lines.append(f"    {values},   # {model.names[joint]} (rad)")
    return lines + ["]"]


def _limit_comments(model: pin.Model) -> list[str]:
    """A commented ``[joint_limits]`` table when the URDF's limits look like placeholders."""
    effort, velocity = model.effortLimit[6:], model.velocityLimit[6:]
    if not len(effort) or (effort.max() < PLACEHOLDER_LIMIT and velocity.max() < PLACEHOLDER_LIMIT):
        return []
    return ["",
            f"# The URDF's limits look like placeholders (up to {effort.max():g} N m, {velocity.max():g} rad/s): the plan",
            "# may ask for torques the actuators do not have. Give your actuators' limits (a name or a pattern):",
            "# [joint_limits]",
            '# "*" = { effort = 2.7, velocity = 30.0 }   # N m, rad/s'
            ]


def init_task(urdf: Path, out: Path, name: str | None = None, feet: list[str] | None = None) -> str:
    """The text of a task file at ``out`` for the URDF: its ``[robot]`` table and a first hop.

    ``feet`` names the foot links (default: :func:`find_feet`'s). ValueError, in one line, if the URDF
    does not load, names no such link, or its feet do not stand level at the stance."""
    urdf = Path(urdf).resolve()
    model = urdf_model(urdf)
    q, standing = reference_pose(model, urdf)
    found = find_feet(model, q)
    if feet is None:
        if not found.feet:
            raise ValueError(f"{urdf.name}: no leaf link to stand on; name the feet with --feet LINK,LINK,..")
        feet = list(found.feet)
    unknown = [f for f in feet if find_frame(model, f, PARENT_TYPES) is None]
    if unknown:
        raise ValueError(f"{urdf.name} has no links {unknown} (foot candidates: {', '.join(c for c, _ in found.candidates)})")
    points = [ContactPoint(f"{foot}_contact", foot, (0.0, 0.0, 0.0)) for foot in feet]
    stance = lower_to_ground(model, q, points)
    _check_level(model, stance, points)
    name = name or urdf.stem
    lines = _hop_header(name, urdf, out, pin.computeTotalMass(model) * GRAVITY / len(feet))
    lines += _robot_table(model, name, urdf, out.resolve().parent, standing, stance, feet, found)
    lines += _limit_comments(model)
    lines += _hop_phases(feet)
    return "\n".join(lines) + "\n"


def _hop_header(name: str, urdf: Path, out: Path, weight_share: float) -> list[str]:
    """The file's opening comment and the hop's top-level keys; ``weight_share`` (N): m g over the feet."""
    n_steps = [round(d / HOP_STEP) for d in HOP_DURATIONS]
    return [
        f"# A first hop for {name} ({urdf.name}), written by lietraj init. Check it with `lietraj check {out.name}`,",
        f"# solve it with `lietraj solve {out.name} --simulate`. Every key: docs/guide/task-files.md; how to choose",
        "# the step, the durations and the costs: docs/guide/own-robot.md.",
        f'description = "{name} hops {HOP_FORWARD:g} m forward (lietraj init)"',
        "",
        f"h = {HOP_STEP}   # s, the node step: {n_steps[0]} intervals per stance, {n_steps[1]} in the flight",
        f"target_displacement = [{HOP_FORWARD}, 0.0, 0.0]   # m, world x y z: where the base lands, from its start",
        "w_q = 0.0   # 1/rad^2: the cost of the joints' distance to the stance (0: none)",
        f"w_a = {HOP_W_A!r}   # s^4/rad^2: the cost of the joints' accelerations (0: none; 0 and w_q = 0: a feasibility problem)",
        f"force_rate = {HOP_FORCE_RATE * weight_share * HOP_STEP:.4g}   # N per node step: how much a foot's force may change "
        "from a node to the next, and",
        f"    # its last force before it lifts off: {HOP_FORCE_RATE:g} times its share of the weight ({weight_share:.4g} N) "
        f"per second at h = {HOP_STEP} s",
        f"torque_rate = {HOP_TORQUE_RATE:g}   # 1/s: each joint torque may change by at most {HOP_TORQUE_RATE:g} times its effort "
        f"limit per second ({1000 / HOP_TORQUE_RATE:g} ms from none to the limit)",
    ]


def _robot_table(model: pin.Model, name: str, urdf: Path, folder: Path, standing: tuple[Path, str] | None,
                 stance: np.ndarray, feet: list[str], found: Feet) -> list[str]:
    """The ``[robot]`` table, its paths as a file in ``folder`` names them."""
    urdf_text = portable_path(urdf, folder)
    lines = ["", "[robot]", f'name = "{name}"',
             f'urdf = "{urdf_text}"   # a free-flyer root is added unless the URDF declares its own floating joint']
    package_dir = None if urdf_text.startswith(PACKAGE) else mesh_package_dir(urdf)
    if package_dir is not None:
        lines.append(f'package_dir = "{portable_path(package_dir, folder)}"   # where the URDF\'s package:// meshes are')
    elif not urdf_text.startswith(PACKAGE):
        lines.append('# package_dir = "FOLDER"   # the folder of the packages its package:// meshes name, if any '
                     '(for the player; or solve with --no-viz)')
    if standing is not None:
        srdf_text = portable_path(standing[0], folder)
        lines.append(f'stance = {{ srdf = "{srdf_text}", state = "{standing[1]}" }}   # lowered onto the ground by lietraj')
    else:
        lines += ["# the URDF's zero pose (each joint within its limits), lowered onto the ground (Pinocchio's order;",
                  "# the feet's points on z = 0):"]
        lines += _stance_lines(model, stance)
    lines += ["", "# The contact groups, one per foot: a point on each foot link (offset [x, y, z] m in the link's frame).",
              "[robot.contacts]"]
    lines += [f'{foot} = [{{ frame = "{foot}_contact", parent = "{foot}" }}]' for foot in feet]
    if len(feet) < 3:
        lines += ["# Two points cannot hold a moment about the line between them: give each flat foot its four corners",
                  "# (one group of four points; docs/guide/own-robot.md, \"The robots tried\")."]
    others = [(c, z) for c, z in found.candidates if c not in feet]
    if others:
        lines.append("# Other foot-like leaf links (height at the reference pose): name them with lietraj init --feet")
        lines += [f"#   {c}: {z - found.candidates[0][1]:+.3f} m from the lowest" for c, z in others]
    return lines


def _hop_phases(feet: list[str]) -> list[str]:
    """The hop's three ``[[phases]]``: stance, flight, stance."""
    groups = "[" + ", ".join(f'"{f}"' for f in feet) + "]"
    lines = []
    for title, contacts, duration in zip(("stance: the push-off", "flight: no foot on the ground", "stance: the landing"),
                                         (groups, "[]", groups), HOP_DURATIONS):
        lines += ["", f"[[phases]]   # {title}", f"contacts = {contacts}", f"duration = {duration}   # s, a whole number of steps h"]
    return lines


def _check_level(model: pin.Model, q: np.ndarray, points: list[ContactPoint]) -> None:
    """ValueError unless every point is within 1 mm of the ground at ``q`` (what a stance needs)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    heights = {p.parent_frame: float(data.oMf[find_frame(model, p.parent_frame, PARENT_TYPES)].translation[2]) for p in points}
    high = {f: round(z, 4) for f, z in heights.items() if abs(z) > 1e-3}
    if high:
        raise ValueError(f"the feet do not stand level at the reference pose (heights off the ground, m: {high}); "
                         f"choose the feet with --feet LINK,LINK,.. or write the stance by hand")
