"""Ground footprints of obstacle geoms, their rasterisation onto an occupancy grid, and their
vertical extents.

Every supported geom projects onto the ground plane as ``centre + A·disc ⊕ Σ [-1, 1]·g_i``: an
ellipse plus a zonotope (docs/scenes.md, "Occupancy grids"). A cell is covered when the footprint
overlaps its interior with positive area (:data:`~mfrl.world.scene.limits.TOUCH_TOL` of slack).
Onto the vertical axis every geom projects to an interval, :func:`vertical_extent`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mfrl.world.grid import OccupancyGrid
from mfrl.world.scene.limits import TOUCH_TOL

__all__ = ["Footprint", "footprint_cells", "rasterise", "vertical_extent"]


@dataclass(frozen=True)
class Footprint:
    """A ground-plane footprint ``centre + A·disc ⊕ Σ [-1, 1]·g_i``: an ellipse plus a zonotope.

    Every supported geom projects to one: a box to a zonotope (no ellipse), a sphere or ellipsoid
    to an ellipse, a capsule or cylinder to an ellipse swept along its projected axis.
    """

    centre: np.ndarray  # (2,)
    gens: np.ndarray  # (k, 2) zonotope generators (half edges)
    axes: np.ndarray | None  # (2, 2) ellipse semi-axes as orthogonal columns, None for a point

    @classmethod
    def of(cls, geom_type: str, pos: np.ndarray, rot: np.ndarray, size: np.ndarray) -> Footprint:
        """The footprint of a geom of ``geom_type`` at world ``pos`` and rotation ``rot``."""
        P = rot[:2, :]  # world xy of the geom's local axes
        s = size
        if geom_type == "box":
            return cls._make(pos[:2], (P * s).T, None)
        if geom_type == "sphere":
            return cls._make(pos[:2], np.zeros((0, 2)), s[0] * np.eye(2))
        if geom_type == "ellipsoid":
            return cls._make(pos[:2], np.zeros((0, 2)), P * s)
        if geom_type == "capsule":
            return cls._make(pos[:2], (P[:, 2] * s[1])[None], s[0] * np.eye(2))
        if geom_type == "cylinder":
            return cls._make(pos[:2], (P[:, 2] * s[1])[None], s[0] * P[:, :2])
        raise ValueError(f"unsupported obstacle type {geom_type!r}")

    @classmethod
    def _make(cls, centre: np.ndarray, gens: np.ndarray, ellipse: np.ndarray | None) -> Footprint:
        """Normalise ``ellipse`` (the image of the unit ball under this 2 x k map)."""
        gens = list(gens)
        axes = None
        if ellipse is not None:
            U, S, _ = np.linalg.svd(ellipse, full_matrices=False)
            if S[1] > 1e-12:
                axes = U * S
            elif S[0] > 1e-12:  # flat ellipse: a segment, part of the zonotope
                gens.append(U[:, 0] * S[0])
        gens = np.array([g for g in gens if np.hypot(*g) > 1e-12]).reshape(-1, 2)
        return cls(np.asarray(centre, dtype=float), gens, axes)

    def half_extent(self) -> np.ndarray:
        """Half widths of the axis-aligned bounding box."""
        ext = np.abs(self.gens).sum(axis=0)
        if self.axes is not None:
            ext = ext + np.sqrt((self.axes**2).sum(axis=1))
        return ext

    def overlaps(self, centres: np.ndarray, half: float) -> np.ndarray:
        """Positive-area overlap with squares of half width ``half`` (strict containment at 0)."""
        out = np.zeros(len(centres), dtype=bool)
        near = np.all(np.abs(centres - self.centre) < self.half_extent() + half, axis=1)
        if not near.any():
            return out
        d = self.centre - centres[near]
        gens = self.gens
        if half > 0:
            gens = np.vstack([gens, [[half, 0.0], [0.0, half]]])
        # The footprint meets the open square iff its ellipse part meets the open zonotope
        # square ⊕ (-gens); mapping the ellipse to the unit disc, iff that zonotope lies nearer
        # than 1 to the origin. Without an ellipse: iff the centre lies inside it.
        if self.axes is None:
            out[near] = _signed_distance(d, _zonotope(gens)) < -TOUCH_TOL
        else:
            S = np.linalg.norm(self.axes, axis=0)
            inv = (self.axes / S**2).T  # inverse of the orthogonal-column matrix
            sd = _signed_distance(d @ inv.T, _zonotope(gens @ inv.T))
            out[near] = sd < 1.0 - TOUCH_TOL / S.max()
        return out


def footprint_cells(
    fp: Footprint, grid: OccupancyGrid
) -> tuple[tuple[slice, slice], np.ndarray] | None:
    """The cells of ``grid`` that ``fp`` overlaps: the slices of its bounding box and the mask
    within them (None when the box misses the grid). Only the box's cells are tested."""
    half = 0.5 * grid.cell_size
    reach = fp.half_extent() + half
    box = []
    for axis, n in enumerate(grid.shape):
        lo = (fp.centre[axis] - reach[axis] - grid.origin[axis]) / grid.cell_size - 0.5
        hi = (fp.centre[axis] + reach[axis] - grid.origin[axis]) / grid.cell_size - 0.5
        box.append((min(max(math.floor(lo), 0), n), min(max(math.ceil(hi) + 1, 0), n)))
    (x0, x1), (y0, y1) = box
    if x0 >= x1 or y0 >= y1:
        return None
    where = (slice(x0, x1), slice(y0, y1))
    if fp.axes is None and (np.abs(fp.gens).min(axis=1) == 0.0).all():
        # An axis-aligned rectangle: a cell is covered when its centre lies strictly inside the
        # rectangle grown by the cell, axis by axis (what the general test below computes).
        grown = np.abs(fp.gens).sum(axis=0) + half - TOUCH_TOL
        inside = [
            np.abs(fp.centre[k] - (grid.origin[k] + (np.arange(a, b) + 0.5) * grid.cell_size))
            < grown[k]
            for k, (a, b) in enumerate(box)
        ]
        return where, inside[0][:, None] & inside[1][None, :]
    ix, iy = np.meshgrid(np.arange(x0, x1), np.arange(y0, y1), indexing="ij")
    centres = np.stack(
        [
            grid.origin[0] + (ix.ravel() + 0.5) * grid.cell_size,
            grid.origin[1] + (iy.ravel() + 0.5) * grid.cell_size,
        ],
        axis=1,
    )
    return where, fp.overlaps(centres, half).reshape(x1 - x0, y1 - y0)


def rasterise(fp: Footprint, grid: OccupancyGrid, blocked: np.ndarray) -> None:
    """Mark in ``blocked`` (shaped as ``grid``) the cells that ``fp`` overlaps."""
    cells = footprint_cells(fp, grid)
    if cells is not None:
        where, mask = cells
        blocked[where] |= mask


def vertical_extent(
    geom_type: str, pos: np.ndarray, rot: np.ndarray, size: np.ndarray
) -> tuple[float, float]:
    """``(bottom, top)`` heights of a geom at world ``pos`` and rotation ``rot``: exact, the
    support of the shape along world z."""
    up = rot[2, :]  # world z in the geom's local axes
    s = size
    if geom_type == "box":
        half = float(np.abs(up) @ s)
    elif geom_type == "sphere":
        half = float(s[0])
    elif geom_type == "ellipsoid":
        half = float(np.linalg.norm(up * s))
    elif geom_type == "capsule":
        half = float(abs(up[2]) * s[1] + s[0])
    elif geom_type == "cylinder":
        half = float(abs(up[2]) * s[1] + s[0] * math.hypot(up[0], up[1]))
    else:
        raise ValueError(f"unsupported obstacle type {geom_type!r}")
    return float(pos[2]) - half, float(pos[2]) + half


def _zonotope(gens: np.ndarray) -> np.ndarray:
    """Counter-clockwise vertices of ``{Σ t_i g_i : |t_i| <= 1}`` (a single vertex if empty)."""
    if len(gens) == 0:
        return np.zeros((1, 2))
    g = np.where(((gens[:, 1] < 0) | ((gens[:, 1] == 0) & (gens[:, 0] < 0)))[:, None], -gens, gens)
    g = g[np.argsort(np.arctan2(g[:, 1], g[:, 0]))]
    steps = np.vstack([2 * g, -2 * g])
    return -g.sum(axis=0) + np.vstack([np.zeros(2), np.cumsum(steps, axis=0)[:-1]])


def _signed_distance(points: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """Signed distance of each point to the convex CCW polygon ``verts`` (negative inside)."""
    a = verts
    e = np.roll(verts, -1, axis=0) - a
    ap = points[:, None, :] - a[None, :, :]
    length2 = (e**2).sum(axis=1)
    t = np.clip((ap * e).sum(axis=2) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    dist = np.linalg.norm(ap - t[..., None] * e, axis=2).min(axis=1)
    cross = e[:, 0] * ap[..., 1] - e[:, 1] * ap[..., 0]
    inside = (cross > 0).all(axis=1) if len(verts) >= 3 else np.zeros(len(points), dtype=bool)
    return np.where(inside, -dist, dist)
