"""The ``lietraj robots`` and ``lietraj init`` subcommands: the URDFs installed, and a task file to start from."""

from __future__ import annotations

import json
from pathlib import Path

from .robots import ROBOTS


def add_init_parsers(commands) -> None:
    """The ``robots`` and ``init`` subcommands' arguments (docs/guide/own-robot.md)."""
    robots = commands.add_parser(
        "robots", help="list the legged robots of the installed example-robot-data, for lietraj init --robot",
        description="List example-robot-data's URDFs that have feet (--all: every one): the name that lietraj init --robot takes, the joints, the root "
                    "(a free-flyer added, or the URDF's own floating joint), the feet lietraj init finds (leaf links "
                    "named like feet, lowest at the reference pose), and the URDF as a task file names it. Exit 0.")
    robots.add_argument("--all", action="store_true", help="also the URDFs without feet (arms, hands)")
    robots.add_argument("--json", action="store_true", help="print the list as JSON on standard output")

    init = commands.add_parser(
        "init", help="write a task file to start from: a [robot] table for a URDF and a first hop (docs/guide/own-robot.md)",
        description="Write a task file for a URDF: its [robot] table (the feet found in it, the stance from an SRDF's "
                    "standing state or the URDF's zero pose lowered onto the ground) and a first hop (stance 0.3 s, "
                    "flight 0.15 s, stance 0.3 s, 0.1 m forward), every key with a comment. Exit 0 when written, "
                    "2 on bad input (nothing is written).")
    source = init.add_mutually_exclusive_group(required=True)
    source.add_argument("--urdf", type=Path, metavar="FILE", help="the robot's URDF")
    source.add_argument("--robot", help="an installed robot by name (see: lietraj robots), e.g. solo12, anymal_c_simple")
    init.add_argument("--out", type=Path, default=None, metavar="FILE", help="the task file to write (default: NAME-hop.toml)")
    init.add_argument("--name", default=None, help="the robot's name in the task and its results (default: the robot's or the URDF's)")
    init.add_argument("--feet", default=None, metavar="LINKS", help="comma-separated links to stand on (default: the feet found)")
    init.add_argument("--force", action="store_true", help="overwrite FILE if it exists")


def run_robots(args) -> int:
    """``lietraj robots``: the table, or JSON."""
    from .robot_init import format_robots, installed_robots

    robots = installed_robots(every=args.all)
    if args.json:
        print(json.dumps([{"name": r.name, "urdf": r.urdf_text, "joints": r.joints, "own_floating_joint": r.own_floating_joint,
                           "feet": list(r.feet)} for r in robots], indent=1))
    else:
        print(format_robots(robots))
    return 0


def run_init(args) -> int:
    """``lietraj init``: write the task file, then say how to check and solve it."""
    from .robot_init import init_task, installed_robot

    if args.robot is not None:
        installed = installed_robot(args.robot)
        urdf, name = installed.urdf, args.name or installed.name
    else:
        urdf, name = args.urdf, args.name or args.urdf.stem
        if not urdf.is_file():
            raise FileNotFoundError(f"no URDF at {urdf}")
    if name in ROBOTS:
        if args.name is not None:
            raise ValueError(f"--name {name!r} is a built-in robot's name; choose another")
        name = f"my-{name}"
    out = args.out or Path(f"{name}-hop.toml")
    if out.exists() and not args.force:
        raise ValueError(f"{out} exists; give --force to overwrite it, or another --out")
    feet = args.feet.split(",") if args.feet else None
    text = init_task(urdf, out, name, feet)
    out.write_text(text)
    print(f"wrote {out}: next, lietraj check {out}, then lietraj solve {out} --simulate")
    return 0
