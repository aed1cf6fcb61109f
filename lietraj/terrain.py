"""Terrain: the ground's height h(x, y) and friction coefficient mu(x, y), twice differentiable.

A :class:`Terrain` is flat ground at z = 0 (the default), or a height map (a
grid of heights, bicubic) plus axis-aligned blocks (platforms, stairs, pits),
each with its own friction coefficient. The constraints need h, its gradient
(the surface normal of the friction pyramid) and its second derivatives (the
normal's Jacobian), so the height field is C2 everywhere:

* **Blocks** raise (or, with a negative height, lower) the ground by their
  height over their footprint. Each edge is a quintic smoothstep
  6u^5 - 15u^4 + 10u^3 across ``edge`` metres centred on it (C2: its first and
  second derivatives vanish at both ends), and a block's indicator is the
  product of its four edges' steps. Unlike logistic steps, the smoothstep has
  compact support: a block's top is exactly at its height and the ground
  exactly at its own beyond the edge bands, so a stance a few centimetres from
  an edge stands on level ground (a logistic step of the same width still
  leaves 0.3 mm of a 0.3 m block at 7 widths). Blocks may touch (stairs: the
  two steps blend within one band) but not overlap.
* **A height map** is an interpolating bicubic spline of the grid (scipy's
  ``RectBivariateSpline``, kx = ky = 3: C2, derivatives exact). Beyond the grid
  the height is the border's (h is only continuous there): keep the motion over
  the grid; the problem checks that its start and target stances are.

Friction blends the same way: the ground's coefficient, changed to each
block's over its indicator.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # scipy.interpolate takes 0.5 s to import: only height maps need it
    from scipy.interpolate import RectBivariateSpline

#: The ground's friction coefficient when the terrain does not give one (the study's).
FRICTION_COEFFICIENT = 0.9
#: Width (m) of a block edge's smooth band: the height goes from the ground's to the block's over it.
EDGE_WIDTH = 0.02


@dataclass(frozen=True)
class Block:
    """An axis-aligned block: footprint ``center`` +- ``size`` / 2 (m, x y), raising the ground by ``height``
    (m; negative: a pit), with its friction coefficient (None: the ground's)."""

    center: tuple[float, float]
    size: tuple[float, float]
    height: float
    friction: float | None = None

    def __post_init__(self) -> None:
        if len(self.center) != 2 or len(self.size) != 2 or not np.all(np.isfinite([*self.center, *self.size, self.height])):
            raise ValueError(f"a block needs a finite center and size (x, y) and height, got {self}")
        if min(self.size) <= 0:
            raise ValueError(f"a block's size must be positive, got {tuple(self.size)}")
        if self.friction is not None and not self.friction > 0:
            raise ValueError(f"a block's friction must be positive, got {self.friction}")

    @property
    def bounds(self) -> np.ndarray:
        """(2, 2): [[x_min, x_max], [y_min, y_max]] of the footprint."""
        c, s = np.asarray(self.center, float), np.asarray(self.size, float)
        return np.stack([c - s / 2, c + s / 2], axis=1)


@dataclass(frozen=True, eq=False)
class HeightMap:
    """Heights on a grid: ``heights[i, j]`` (m) at (origin_x + i resolution, origin_y + j resolution)."""

    heights: np.ndarray
    origin: tuple[float, float] = (0.0, 0.0)
    resolution: float = 0.1
    spline: RectBivariateSpline = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        heights = np.asarray(self.heights, dtype=float)
        if heights.ndim != 2 or min(heights.shape) < 4:
            raise ValueError(f"a height map must be a 2-D grid of at least 4 x 4 heights (bicubic), got shape {heights.shape}")
        if not np.all(np.isfinite(heights)):
            raise ValueError("a height map's heights must be finite")
        if len(self.origin) != 2 or not (np.isfinite(self.resolution) and self.resolution > 0):
            raise ValueError(f"a height map needs an origin (x, y) and a positive resolution, got {self.origin}, {self.resolution}")
        heights.flags.writeable = False
        object.__setattr__(self, "heights", heights)
        from scipy.interpolate import RectBivariateSpline

        x, y = (o + self.resolution * np.arange(n) for o, n in zip(self.origin, heights.shape))
        object.__setattr__(self, "spline", RectBivariateSpline(x, y, heights, kx=3, ky=3, s=0))

    @property
    def bounds(self) -> np.ndarray:
        """(2, 2): [[x_min, x_max], [y_min, y_max]] of the grid."""
        low = np.asarray(self.origin, dtype=float)
        return np.stack([low, low + self.resolution * (np.array(self.heights.shape) - 1)], axis=1)

    def evaluate(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Height (n,), gradient (n, 2) and Hessian (n, 2, 2) at the points, the border's beyond the grid."""
        (x0, x1), (y0, y1) = self.bounds
        xc, yc = np.clip(x, x0, x1), np.clip(y, y0, y1)
        inside = np.stack([(x >= x0) & (x <= x1), (y >= y0) & (y <= y1)], axis=1).astype(float)
        ev = self.spline.ev
        gradient = np.stack([ev(xc, yc, dx=1), ev(xc, yc, dy=1)], axis=1) * inside
        hxy = ev(xc, yc, dx=1, dy=1) * inside[:, 0] * inside[:, 1]
        hessian = np.stack([np.stack([ev(xc, yc, dx=2) * inside[:, 0], hxy], axis=1),
                            np.stack([hxy, ev(xc, yc, dy=2) * inside[:, 1]], axis=1)], axis=1)
        return ev(xc, yc), gradient, hessian


def _smoothstep(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The quintic smoothstep 6u^5 - 15u^4 + 10u^3 on [0, 1] (0 below, 1 above) and its two derivatives."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10 + u * (-15 + 6 * u)), 30 * u**2 * (1 - u) ** 2, 60 * u * (1 - u) * (1 - 2 * u)


def _band(x: np.ndarray, low: float, high: float, edge: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """1 over [low, high], 0 outside, each edge a smoothstep across ``edge`` centred on it; and its two derivatives."""
    a, da, dda = _smoothstep((x - low) / edge + 0.5)
    b, db, ddb = _smoothstep((high - x) / edge + 0.5)
    return a * b, (da * b - a * db) / edge, (dda * b - 2 * da * db + a * ddb) / edge**2


class Terrain:
    """The ground: a height map (or flat at z = 0) plus blocks, with friction ``friction`` (the ground's)
    and each block's; block edges smoothed over ``edge`` m (see the module docstring)."""

    def __init__(self, blocks: tuple[Block, ...] | list[Block] = (), height_map: HeightMap | None = None,
                 friction: float = FRICTION_COEFFICIENT, edge: float = EDGE_WIDTH):
        self.blocks, self.height_map = tuple(blocks), height_map
        self.friction, self.edge = float(friction), float(edge)
        if not (np.isfinite(self.friction) and self.friction > 0):
            raise ValueError(f"friction must be positive, got {friction}")
        if not (np.isfinite(self.edge) and self.edge > 0):
            raise ValueError(f"edge must be positive, got {edge}")
        for i, first in enumerate(self.blocks):
            for j in range(i + 1, len(self.blocks)):
                overlap = np.minimum(first.bounds[:, 1], self.blocks[j].bounds[:, 1]) - np.maximum(first.bounds[:, 0], self.blocks[j].bounds[:, 0])
                if np.all(overlap > 1e-9):
                    raise ValueError(f"blocks {i} and {j} overlap (blocks may touch, not overlap)")

    @property
    def flat(self) -> bool:
        """Flat ground at z = 0: the flat-ground rows (bounds c_z = 0, constant friction pyramid)."""
        return not self.blocks and self.height_map is None

    def _indicators(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each block's indicator at the points (blocks, n), its gradient (blocks, n, 2) and Hessian (blocks, n, 2, 2)."""
        n, count = len(xy), len(self.blocks)
        s, ds, dds = np.ones((count, n)), np.zeros((count, n, 2)), np.zeros((count, n, 2, 2))
        for b, block in enumerate(self.blocks):
            (fx, dfx, ddfx), (fy, dfy, ddfy) = (_band(xy[:, a], *block.bounds[a], self.edge) for a in range(2))
            s[b] = fx * fy
            ds[b] = np.stack([dfx * fy, fx * dfy], axis=1)
            dds[b] = np.stack([np.stack([ddfx * fy, dfx * dfy], axis=1), np.stack([dfx * dfy, fx * ddfy], axis=1)], axis=1)
        return s, ds, dds

    def height(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """At the points xy (n, 2): the height h (n,), its gradient (n, 2) and its Hessian (n, 2, 2)."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        n = len(xy)
        if self.height_map is None:
            h, gradient, hessian = np.zeros(n), np.zeros((n, 2)), np.zeros((n, 2, 2))
        else:
            h, gradient, hessian = self.height_map.evaluate(xy[:, 0], xy[:, 1])
        if self.blocks:
            s, ds, dds = self._indicators(xy)
            heights = np.array([block.height for block in self.blocks])
            h = h + heights @ s
            gradient = gradient + np.einsum("b,bni->ni", heights, ds)
            hessian = hessian + np.einsum("b,bnij->nij", heights, dds)
        return h, gradient, hessian

    def edge_bands(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """At the points xy (n, 2): the sum over the blocks of s (1 - s), s a block's indicator, and its gradient
        (n, 2). It is 0 on a block's top and on the ground beside it, and above 0 only on an edge's band, where the
        height blends between the two (the contact rows keep a point in contact off the bands: ``surface_level``)."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        if not self.blocks:
            return np.zeros(len(xy)), np.zeros((len(xy), 2))
        s, ds, _ = self._indicators(xy)
        return np.sum(s * (1.0 - s), axis=0), np.einsum("bn,bni->ni", 1.0 - 2.0 * s, ds)

    def sharp_height(self, xy: np.ndarray) -> np.ndarray:
        """(n,) the height with each block's edges sharp (the simulator's boxes): the block's height over its
        footprint (half-open, so that touching steps meet once), the ground's (the height map's) elsewhere."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        h = np.zeros(len(xy)) if self.height_map is None else self.height_map.evaluate(xy[:, 0], xy[:, 1])[0]
        for block in self.blocks:
            low, high = block.bounds[:, 0], block.bounds[:, 1]
            h = h + block.height * np.all((xy >= low) & (xy < high), axis=1)
        return h

    def friction_at(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """At the points xy (n, 2): the friction coefficient (n,) and its gradient (n, 2)."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        mu, gradient = np.full(len(xy), self.friction), np.zeros((len(xy), 2))
        change = np.array([0.0 if b.friction is None else b.friction - self.friction for b in self.blocks])
        if change.any():
            s, ds, _ = self._indicators(xy)
            mu = mu + change @ s
            gradient = gradient + np.einsum("b,bni->ni", change, ds)
        return mu, gradient

    def outside_map(self, xy: np.ndarray) -> np.ndarray:
        """(n,) bool: the points beyond the height map's grid (none without a map)."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        if self.height_map is None:
            return np.zeros(len(xy), dtype=bool)
        bounds = self.height_map.bounds
        return np.any((xy < bounds[:, 0]) | (xy > bounds[:, 1]), axis=1)

    # ------------------------------------------------------------------ stored with results
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (a height map's heights inline), read back by :meth:`from_dict`."""
        out: dict[str, Any] = {"friction": self.friction, "edge": self.edge}
        out["blocks"] = [{"center": list(b.center), "size": list(b.size), "height": b.height, "friction": b.friction} for b in self.blocks]
        if self.height_map is not None:
            m = self.height_map
            out["height_map"] = {"heights": m.heights.tolist(), "origin": list(m.origin), "resolution": m.resolution}
        return out

    @classmethod
    def from_dict(cls, record: dict[str, Any] | None) -> Terrain:
        """The terrain of :meth:`to_dict` (None: flat ground)."""
        if not record:
            return FLAT
        blocks = [Block(tuple(b["center"]), tuple(b["size"]), b["height"], b.get("friction")) for b in record.get("blocks", [])]
        m = record.get("height_map")
        height_map = None if m is None else HeightMap(np.asarray(m["heights"]), tuple(m["origin"]), m["resolution"])
        return cls(blocks, height_map, record.get("friction", FRICTION_COEFFICIENT), record.get("edge", EDGE_WIDTH))


#: Flat ground at z = 0 with the study's friction coefficient.
FLAT = Terrain()


def surface_frame(gradient: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The surface's frame at points of height gradient (n, 2): unit normal n and tangents t1 (along x), t2 = n x t1,
    as (n, 3, 3) rows [n, t1, t2], and their derivatives with respect to the gradient (n, 2, 3, 3).

    n = (-h_x, -h_y, 1) / |.|, t1 = (1, 0, h_x) / |.|: on flat ground the world's z, x and y axes."""
    count = len(gradient)
    gx, gy = gradient[:, 0], gradient[:, 1]
    normal_raw = np.stack([-gx, -gy, np.ones(count)], axis=1)
    tangent_raw = np.stack([np.ones(count), np.zeros(count), gx], axis=1)
    d_normal_raw = np.zeros((count, 2, 3))
    d_normal_raw[:, 0, 0] = d_normal_raw[:, 1, 1] = -1.0
    d_tangent_raw = np.zeros((count, 2, 3))
    d_tangent_raw[:, 0, 2] = 1.0

    def unit(raw, d_raw):
        length = np.linalg.norm(raw, axis=1)
        u = raw / length[:, None]
        du = (d_raw - np.einsum("nak,nk,nj->naj", d_raw, u, u)) / length[:, None, None]
        return u, du

    n, dn = unit(normal_raw, d_normal_raw)
    t1, dt1 = unit(tangent_raw, d_tangent_raw)
    t2 = np.cross(n, t1)
    dt2 = np.cross(dn, t1[:, None]) + np.cross(n[:, None], dt1)
    return np.stack([n, t1, t2], axis=1), np.stack([dn, dt1, dt2], axis=2)
