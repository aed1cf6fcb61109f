"""A light motion.html: STL meshes clustered on a grid, and the scene's commands packed once and gzipped.

Three savings, measured in docs/guide/cli.md ("The player's size"):

* an STL mesh becomes a triangle mesh on a :data:`MESH_CELL` grid (vertex clustering: every vertex
  snapped to its cell, the triangles that collapse dropped), stored as int16 cell coordinates that the
  object's matrix scales back to metres, and drawn flat-shaded as the STL was (COLLADA meshes, which
  carry their own materials, are kept as they are);
* the scene's commands are repacked with single-precision floats, and a payload used by several
  commands (a mesh shared by the left and right legs) is stored once;
* the whole is one gzip stream, base64 in the page, which the browser inflates with its own
  ``DecompressionStream`` and replays command by command, in order.
"""

from __future__ import annotations

import base64
import functools
import gzip
import json
import re
from pathlib import Path

import meshcat.geometry as mg
import numpy as np
import umsgpack
from pinocchio.visualize import MeshcatVisualizer

#: The vertex-clustering grid of STL meshes (m).
MESH_CELL = 0.001
#: A command's payload this long or longer (bytes) is stored once, however many commands use it.
SHARED_PAYLOAD = 4096

_STL_RECORD = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])

# meshcat's static export replays each command through an asynchronous fetch of a data: URL.
_COMMAND = re.compile(
    r'\s*fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)\s*'
    r"\.then\(res => res\.arrayBuffer\(\)\)\s*"
    r"\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);"
)
_VIEWER = "var viewer = new MeshCat.Viewer("
_LOAD = re.compile(r'lietrajLoad\("([A-Za-z0-9+/=]*)", (\[.*?\]\])\);', re.DOTALL)
_LOADER = """
function lietrajJoin(parts) {
  var length = 0, at = 0;
  for (var part of parts) { length += part.length; }
  var joined = new Uint8Array(length);
  for (var part of parts) { joined.set(part, at); at += part.length; }
  return joined;
}
async function lietrajLoad(scene, commands) {
  var text = atob(scene), packed = new Uint8Array(text.length);
  for (var i = 0; i < text.length; i++) { packed[i] = text.charCodeAt(i); }
  var inflate = new DecompressionStream("gzip"), writer = inflate.writable.getWriter();
  writer.write(packed);
  writer.close();
  var reader = inflate.readable.getReader(), chunks = [];
  for (var part = await reader.read(); !part.done; part = await reader.read()) { chunks.push(part.value); }
  var blob = lietrajJoin(chunks);
  for (var spans of commands) {
    var bytes = lietrajJoin(spans.map(function (span) { return blob.subarray(span[0], span[0] + span[1]); }));
    try { viewer.handle_command_bytearray(bytes); } catch (e) { console.error(e); }
  }
}
"""


def read_stl(path: str | Path) -> np.ndarray:
    """The triangles of a binary or ASCII STL file, (T, 3, 3) in the file's units."""
    data = Path(path).read_bytes()
    count = int.from_bytes(data[80:84], "little") if len(data) >= 84 else -1
    if len(data) == 84 + _STL_RECORD.itemsize * count:
        return np.frombuffer(data, _STL_RECORD, count, offset=84)["vertices"].astype(float)
    return np.array(re.findall(rb"vertex\s+(\S+)\s+(\S+)\s+(\S+)", data), dtype=float).reshape(-1, 3, 3)


def cluster(triangles: np.ndarray, cell: float = MESH_CELL) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering: (V, 3) int16 cell coordinates and (F, 3) faces of ``triangles`` (T, 3, 3) on a
    grid of ``cell``; triangles whose corners share a cell, and repeated triangles, are dropped."""
    cells = np.round(triangles.reshape(-1, 3) / cell).astype(np.int64)
    if cells.size and np.abs(cells).max() > np.iinfo(np.int16).max:
        raise ValueError(f"a mesh reaches {np.abs(cells).max() * cell:.0f} m from its origin, beyond the player's grid")
    vertices, index = np.unique(cells, axis=0, return_inverse=True)
    faces = index.reshape(-1, 3)
    faces = np.unique(faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])], axis=0)
    used, index = np.unique(faces, return_inverse=True)
    return vertices[used].astype(np.int16), index.reshape(-1, 3)


def _array(values: np.ndarray, dtype: str, code: int, name: str) -> dict:
    """A three.js buffer attribute of ``values`` as the typed array ``name`` (a msgpack ext of meshcat's)."""
    return {"itemSize": values.shape[1] if values.ndim == 2 else 1, "type": name,
            "array": umsgpack.Ext(code, np.ascontiguousarray(values, dtype=dtype).tobytes()), "normalized": False}


class GridMesh(mg.Geometry):
    """A triangle mesh in int16 grid coordinates, which the object's matrix scales by ``cell`` metres."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, cell: float):
        super().__init__()
        self.vertices, self.faces, self.cell = vertices, faces, cell

    def intrinsic_transform(self) -> np.ndarray:
        return np.diag([self.cell, self.cell, self.cell, 1.0])

    def lower(self, object_data) -> dict:
        small = len(self.vertices) <= np.iinfo(np.uint16).max
        index = _array(self.faces.ravel(), "<u2", 0x14, "Uint16Array") if small else _array(self.faces.ravel(), "<u4", 0x16, "Uint32Array")
        return {"uuid": self.uuid, "type": "BufferGeometry",
                "data": {"attributes": {"position": _array(self.vertices, "<i2", 0x13, "Int16Array")}, "index": index}}


@functools.lru_cache(maxsize=256)
def _clustered(path: str, cell: float) -> tuple[np.ndarray, np.ndarray]:
    return cluster(read_stl(path), cell)


def grid_mesh(path: str | Path, rgba: np.ndarray, cell: float = MESH_CELL) -> mg.Mesh:
    """The STL file at ``path`` clustered on a grid of ``cell`` (:func:`cluster`), flat-shaded in ``rgba``."""
    vertices, faces = _clustered(str(path), cell)
    red, green, blue, alpha = (float(c) for c in rgba)
    material = mg.MeshPhongMaterial(color=int(red * 255) * 65536 + int(green * 255) * 256 + int(blue * 255),
                                    opacity=alpha, flatShading=True)
    return mg.Mesh(GridMesh(vertices, faces, cell), material)


class GridMeshVisualizer(MeshcatVisualizer):
    """pinocchio's meshcat visualizer, drawing STL meshes as :func:`grid_mesh` does."""

    def loadMeshFromFile(self, geometry_object):
        if Path(geometry_object.meshPath).suffix.lower() == ".stl":
            return grid_mesh(geometry_object.meshPath, geometry_object.meshColor)
        return super().loadMeshFromFile(geometry_object)


def _payloads(value, found: list) -> list:
    """The strings, bytes and msgpack exts of at least :data:`SHARED_PAYLOAD` bytes inside ``value``."""
    if isinstance(value, dict):
        for item in value.values():
            _payloads(item, found)
    elif isinstance(value, list):
        for item in value:
            _payloads(item, found)
    elif isinstance(value, (str, bytes, umsgpack.Ext)) and len(getattr(value, "data", value)) >= SHARED_PAYLOAD:
        found.append(value)
    return found


def pack_commands(commands: list[bytes]) -> tuple[bytes, list[list[list[int]]]]:
    """The commands (msgpack, in order) repacked with single-precision floats: one blob, in which every
    large payload is stored once, and each command's spans (start, length) in it."""
    pieces: dict[bytes, int] = {}
    blob = bytearray()

    def span(piece: bytes) -> list[int]:
        if piece not in pieces:
            pieces[piece] = len(blob)
            blob.extend(piece)
        return [pieces[piece], len(piece)]

    spans = []
    for command in commands:
        value = umsgpack.unpackb(command)
        packed, at, own = umsgpack.packb(value, force_float_precision="single"), 0, []
        for payload in _payloads(value, []):
            encoded = umsgpack.packb(payload)
            start = packed.index(encoded, at)
            own += [span(packed[at:start]), span(encoded)]
            at = start + len(encoded)
        spans.append(own + [span(packed[at:])])
    return bytes(blob), spans


def compact_page(html: str) -> str:
    """meshcat's static page with its commands replaced by one gzipped blob, replayed in order (``lietrajLoad``)."""
    commands = [base64.b64decode(m) for m in _COMMAND.findall(html)]
    if not commands or _VIEWER not in html:
        raise ValueError("meshcat's static page is not in the form lietraj knows (its commands not found)")
    blob, spans = pack_commands(commands)
    scene = base64.b64encode(gzip.compress(blob, compresslevel=9, mtime=0)).decode()
    html = _COMMAND.sub("", html)
    start = html.index(_VIEWER)
    end = html.index(";", start) + 1
    call = f'\nlietrajLoad("{scene}", {json.dumps(spans, separators=(",", ":"))});\n'
    return html[:start] + _LOADER + html[start:end] + call + html[end:]


def page_commands(html: str) -> list[bytes]:
    """The scene's commands (msgpack) of a page :func:`compact_page` wrote, in the order it replays them."""
    match = _LOAD.search(html)
    if match is None:
        raise ValueError("no lietraj scene in this page")
    blob = gzip.decompress(base64.b64decode(match.group(1)))
    return [b"".join(blob[start:start + length] for start, length in spans) for spans in json.loads(match.group(2))]
