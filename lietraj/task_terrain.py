"""The ``[terrain]`` table of a task file (:mod:`lietraj.tasks`): blocks and a height map, validated with
the task reader's error helpers so that every error names the file and the key the same way."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from .terrain import EDGE_WIDTH, FRICTION_COEFFICIENT, Block, HeightMap, Terrain

_TERRAIN_KEYS = {"friction", "edge", "blocks", "height_map"}
_BLOCK_KEYS = {"center", "size", "height", "friction"}
_MAP_KEYS = {"file", "heights", "origin", "resolution"}


def read_terrain_table(table: dict, path: Path, fail: Callable[[str], NoReturn], check_keys: Callable[..., None],
                  number: Callable[..., float]) -> Terrain:
    """The ``[terrain]`` table of the task file at ``path`` (keys: the module docstring)."""
    check_keys(table, _TERRAIN_KEYS, (), "terrain: ")

    def pair(value: Any, key: str) -> tuple[float, float]:
        if not isinstance(value, list) or len(value) != 2:
            fail(f"{key} must be a list of 2 numbers (x, y), got {value!r}")
        return number(value[0], key), number(value[1], key)

    def made(key: str, make: Callable[[], Any]) -> Any:
        try:
            return make()
        except ValueError as error:
            fail(f"{key}: {error}")

    blocks = table.get("blocks", [])
    if not isinstance(blocks, list):
        fail("terrain.blocks must be a list of [[terrain.blocks]] tables")
    parsed = []
    for i, block in enumerate(blocks):
        key = f"terrain.blocks[{i}]"
        check_keys(block, _BLOCK_KEYS, ("center", "size", "height"), f"{key}: ")
        friction = number(block["friction"], f"{key}.friction", positive=True) if "friction" in block else None
        center, size = pair(block["center"], f"{key}.center"), pair(block["size"], f"{key}.size")
        size = tuple(number(extent, f"{key}.size", positive=True) for extent in size)
        height = number(block["height"], f"{key}.height")
        parsed.append(made(key, lambda: Block(center, size, height, friction)))
    height_map = table.get("height_map")
    if height_map is not None:
        check_keys(height_map, _MAP_KEYS, ("origin", "resolution"), "terrain.height_map: ")
        if ("file" in height_map) == ("heights" in height_map):
            fail("terrain.height_map needs one of file (a .npy or .csv grid) or heights (inline rows)")
        heights = map_heights(height_map, path, fail)
        origin = pair(height_map["origin"], "terrain.height_map.origin")
        resolution = number(height_map["resolution"], "terrain.height_map.resolution", positive=True)
        source = f"terrain.height_map.file ({path.parent / str(height_map['file'])})" if "file" in height_map else "terrain.height_map.heights"
        height_map = made(source, lambda: HeightMap(heights, origin, resolution))
    friction = number(table.get("friction", FRICTION_COEFFICIENT), "terrain.friction", positive=True)
    edge = number(table.get("edge", EDGE_WIDTH), "terrain.edge", positive=True)
    return made("terrain", lambda: Terrain(parsed, height_map, friction, edge))


def map_heights(table: dict, path: Path, fail: Callable[[str], NoReturn]) -> np.ndarray:
    """The heights of a ``[terrain.height_map]``: inline, or from its file (relative to the task file)."""
    if "heights" in table:
        rows = table["heights"]
        if not (isinstance(rows, list) and rows and all(isinstance(r, list) and len(r) == len(rows[0]) for r in rows)):
            fail("terrain.height_map.heights must be a list of equally long rows of numbers")
        try:
            return np.array(rows, dtype=float)
        except (TypeError, ValueError):
            fail("terrain.height_map.heights must hold numbers only")
    file = path.parent / str(table["file"])
    if not file.is_file():
        fail(f"terrain.height_map.file: no file {file}")
    try:
        return np.load(file, allow_pickle=False) if file.suffix == ".npy" else np.loadtxt(file, delimiter=",", ndmin=2)
    except (ValueError, OSError) as error:
        fail(f"terrain.height_map.file: cannot read {file} as a {file.suffix or 'csv'} grid ({error})")
