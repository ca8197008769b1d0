"""The 2-D obstacle-avoidance simulator (thesis simulator 1): a kinematic skill rung.

A disc robot of radius ``robot_radius`` flies at constant ``speed``; an action turns it by
``turn_deg`` (or not), spread evenly over the ``substeps`` of ``action_dt``, and collisions are
checked after every substep. The world (:class:`World`) is an arena walled by four segments,
static circles, static boxes (four segments each) and moving circles: *bouncing* ones move at a
constant speed and reflect off walls, boxes and static circles (they pass through each other);
*oscillating* ones (a scene's mocap obstacles, ``mfrl:motion``) follow
``p0 + amplitude * sin(2 pi t / period + phase)``. Rangefinder beams start at the robot's centre;
ray casting against all circles and segments at once is vectorised with numpy
(:func:`cast_rays`). A crash (the robot's disc overlapping an obstacle or a wall) gives the crash
penalty and respawns the robot at a random place with ``clearance`` m of free space around it
and a random heading; the world keeps moving.

Worlds come from :func:`random_world` (obstacle counts, sizes and speeds from
:class:`~mfrl.gpq.config.WorldConfig`, positions from the seed) or :func:`world_from_scene` (the
obstacles of a scene file at one level: boxes by their footprint rectangle, cylinders, spheres,
capsules and ellipsoids by their footprint's circumscribed circle).

Over 400 lines on purpose: one small simulator (dynamics, beams, obstacles, episodes) whose parts
share one state; each part alone is short.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mfrl.core import Transition
from mfrl.gpq.config import TaskConfig, WorldConfig
from mfrl.gpq.skill import TURN, SkillRung, beam_angles, discretise, reward_of
from mfrl.world.scene import Scene

__all__ = [
    "Sim2D",
    "World",
    "cast_rays",
    "clearance",
    "random_world",
    "segment_distance",
    "world_from_scene",
]

_EPS = 1e-12


# --- geometry --------------------------------------------------------------------------------
def cast_rays(
    origin: np.ndarray,
    directions: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    segments: np.ndarray,
    range_max: float,
) -> np.ndarray:
    """Distance along each unit ray ``(B, 2)`` from ``origin`` to the first circle or segment.

    ``centres (N, 2)``, ``radii (N,)``, ``segments (M, 2, 2)``; no hit within ``range_max``
    reads ``range_max``. A ray starting inside a circle reads 0.
    """
    o = np.asarray(origin, dtype=np.float64)
    u = np.asarray(directions, dtype=np.float64)
    best = np.full(u.shape[0], float(range_max))
    if len(radii):
        w = centres - o  # (N, 2)
        b = u @ w.T  # (B, N): projection of each centre on each ray
        c = np.einsum("ij,ij->i", w, w) - radii**2  # (N,): < 0 when the origin is inside
        disc = b * b - c
        t = b - np.sqrt(np.maximum(disc, 0.0))
        hit = (disc >= 0) & (t >= 0)
        t = np.where(c < 0, 0.0, np.where(hit, t, np.inf))
        best = np.minimum(best, t.min(axis=1))
    if len(segments):
        p = segments[:, 0]  # (M, 2)
        e = segments[:, 1] - p
        w = p - o
        denom = u[:, 0:1] * e[:, 1] - u[:, 1:2] * e[:, 0]  # cross(u, e), (B, M)
        safe = np.where(np.abs(denom) > _EPS, denom, np.inf)
        t = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / safe  # cross(w, e) / cross(u, e)
        s = (w[:, 0] * u[:, 1:2] - w[:, 1] * u[:, 0:1]) / safe  # cross(w, u) / cross(u, e)
        hit = (t >= 0) & (s >= 0) & (s <= 1) & np.isfinite(safe)
        best = np.minimum(best, np.where(hit, t, np.inf).min(axis=1))
    return best


def segment_distance(points: np.ndarray, segments: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances ``(P, M)`` from points ``(P, 2)`` to segments ``(M, 2, 2)`` and closest points
    ``(P, M, 2)``."""
    p = segments[:, 0]
    e = segments[:, 1] - p
    return _segment_distance(points, p, e, 1.0 / np.maximum(np.einsum("ij,ij->i", e, e), _EPS))


def _segment_distance(points, p, e, inv_l2) -> tuple[np.ndarray, np.ndarray]:
    ap = points[:, None, :] - p[None]
    t = np.clip(np.einsum("pmi,mi->pm", ap, e) * inv_l2, 0.0, 1.0)
    closest = p[None] + t[..., None] * e[None]
    diff = points[:, None, :] - closest
    return np.sqrt(np.einsum("pmi,pmi->pm", diff, diff)), closest


def _box_corners(centre: np.ndarray, half: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """The corners ``(4, 2)``, counter-clockwise, of ``centre + axes @ [-half, half]``."""
    ex, ey = axes[:, 0] * half[0], axes[:, 1] * half[1]
    corners = np.array([centre - ex - ey, centre + ex - ey, centre + ex + ey, centre - ex + ey])
    (ax, ay), (bx, by) = corners[1] - corners[0], corners[2] - corners[1]
    if ax * by - ay * bx < 0:  # mirrored axes
        corners = corners[::-1].copy()
    return corners


def _edges(polygon: np.ndarray) -> np.ndarray:
    """The edges ``(k, 2, 2)`` of a closed polygon ``(k, 2)``."""
    return np.stack([polygon, np.roll(polygon, -1, axis=0)], axis=1)


def inside_boxes(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Whether each point ``(P, 2)`` lies strictly inside any convex CCW polygon ``(nb, 4, 2)``."""
    if not len(boxes):
        return np.zeros(len(points), dtype=bool)
    return _inside(points, boxes, np.roll(boxes, -1, axis=1) - boxes)


def _inside(points: np.ndarray, a: np.ndarray, e: np.ndarray) -> np.ndarray:
    ap = points[:, None, None, :] - a[None]  # (P, nb, 4, 2)
    cross = e[None, ..., 0] * ap[..., 1] - e[None, ..., 1] * ap[..., 0]
    return (cross > 0).all(axis=2).any(axis=1)


# --- the world -------------------------------------------------------------------------------
@dataclass
class World:
    """Obstacles of the 2-D simulator; :meth:`advance` moves the moving ones."""

    bounds: tuple[float, float, float, float]  # arena (xmin, ymin, xmax, ymax), walled
    static_centres: np.ndarray  # (S, 2)
    static_radii: np.ndarray  # (S,)
    boxes: np.ndarray  # (nb, 4, 2) corners of static boxes, counter-clockwise
    moving_centres: np.ndarray  # (K, 2), current positions
    moving_radii: np.ndarray  # (K,)
    velocities: np.ndarray  # (K, 2), bouncing obstacles (zero for oscillating ones)
    origins: np.ndarray  # (K, 2), oscillating obstacles: centre of the motion
    amplitudes: np.ndarray  # (K, 2), zero for bouncing ones
    omegas: np.ndarray  # (K,), 2 pi / period
    phases: np.ndarray  # (K,), rad
    time: float = 0.0
    segments: np.ndarray = field(init=False)  # (M, 2, 2): arena walls and box edges
    _initial: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self.boxes = np.asarray(self.boxes, dtype=np.float64).reshape(-1, 4, 2)
        self.segments = np.concatenate([_arena_segments(self.bounds), *map(_edges, self.boxes)])
        p = self.segments[:, 0]
        e = self.segments[:, 1] - p
        self._seg = (p, e, 1.0 / np.maximum(np.einsum("ij,ij->i", e, e), _EPS))
        self._box_edges = np.roll(self.boxes, -1, axis=1) - self.boxes
        self._oscillating = np.any(self.amplitudes != 0, axis=1)
        self._initial = {"c": self.moving_centres.copy(), "v": self.velocities.copy()}

    def restart(self) -> None:
        """Put the moving obstacles back where and how they started (time 0)."""
        self.time = 0.0
        self.moving_centres = self._initial["c"].copy()
        self.velocities = self._initial["v"].copy()

    @property
    def centres(self) -> np.ndarray:
        """Every circle's centre, static first."""
        return np.vstack([self.static_centres, self.moving_centres])

    @property
    def radii(self) -> np.ndarray:
        return np.concatenate([self.static_radii, self.moving_radii])

    def advance(self, dt: float) -> None:
        """Move the moving obstacles by ``dt`` seconds."""
        self.time += dt
        if not len(self.moving_radii):
            return
        osc = self._oscillating
        if osc.any():
            arg = self.omegas[osc] * self.time + self.phases[osc]
            self.moving_centres[osc] = (
                self.origins[osc] + self.amplitudes[osc] * np.sin(arg)[:, None]
            )
        bounce = ~osc
        if bounce.any():
            c = self.moving_centres[bounce] + self.velocities[bounce] * dt
            v = self.velocities[bounce]
            r = self.moving_radii[bounce]
            c, v = self._bounce(c, v, r)
            self.moving_centres[bounce] = c
            self.velocities[bounce] = v

    def _bounce(self, c: np.ndarray, v: np.ndarray, r: np.ndarray):
        """Reflect velocities off the deepest contact with a segment or static circle."""
        depth = np.full(len(r), 0.0)
        normal = np.zeros_like(c)
        if len(self.segments):
            dist, closest = _segment_distance(c, *self._seg)
            j = np.argmin(dist, axis=1)
            rows = np.arange(len(r))
            dmin = dist[rows, j]
            pen = r - dmin
            n = c - closest[rows, j]
            n /= np.maximum(dmin, _EPS)[:, None]
            use = pen > depth
            depth = np.where(use, pen, depth)
            normal[use] = n[use]
        if len(self.static_radii):
            w = c[:, None, :] - self.static_centres[None]
            dist = np.sqrt(np.einsum("kni,kni->kn", w, w))
            pen = (r[:, None] + self.static_radii[None]) - dist
            j = np.argmax(pen, axis=1)
            rows = np.arange(len(r))
            p = pen[rows, j]
            n = w[rows, j] / np.maximum(dist[rows, j], _EPS)[:, None]
            use = p > depth
            depth = np.where(use, p, depth)
            normal[use] = n[use]
        hit = depth > 0
        if hit.any():
            vn = np.einsum("ij,ij->i", v, normal)
            toward = hit & (vn < 0)
            v = v - np.where(toward, 2.0 * vn, 0.0)[:, None] * normal
            c = c + np.where(hit, depth, 0.0)[:, None] * normal
        return c, v

    def clearance(self, point: np.ndarray) -> float:
        """Distance from ``point`` to the nearest obstacle or wall (negative inside a circle)."""
        return float(clearance(np.asarray(point, dtype=np.float64)[None], self)[0])


def clearance(points: np.ndarray, world: World) -> np.ndarray:
    """Distance from each point ``(P, 2)`` to the nearest obstacle surface or wall; negative
    inside a circle, -1 inside a box."""
    out = np.full(len(points), np.inf)
    radii = world.radii
    if len(radii):
        w = points[:, None, :] - world.centres[None]
        d = np.sqrt(np.einsum("pni,pni->pn", w, w)) - radii[None]
        out = np.minimum(out, d.min(axis=1))
    if len(world.segments):
        out = np.minimum(out, _segment_distance(points, *world._seg)[0].min(axis=1))
    if len(world.boxes):
        out = np.where(_inside(points, world.boxes, world._box_edges), -1.0, out)
    return out


def _arena_segments(bounds: tuple[float, float, float, float]) -> np.ndarray:
    xmin, ymin, xmax, ymax = bounds
    c = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]], dtype=np.float64)
    return _edges(c)


def random_world(cfg: WorldConfig, rng: np.random.Generator) -> World:
    """Static circles, boxes and bouncing circles of random sizes, speeds and places.

    Obstacles are placed without overlapping each other (with a 1 m gap) where possible.
    """
    h = cfg.half_size
    bounds = (-h, -h, h, h)
    placed: list[tuple[np.ndarray, float]] = []  # (centre, bounding radius)

    def place(radius: float) -> np.ndarray:
        c = rng.uniform(-h + radius, h - radius, 2)
        for _ in range(200):
            if all(np.linalg.norm(c - p) >= radius + q + 1.0 for p, q in placed):
                break
            c = rng.uniform(-h + radius, h - radius, 2)
        placed.append((c, radius))
        return c

    s_r = rng.uniform(*cfg.static_radius, cfg.n_static)
    s_c = np.array([place(r) for r in s_r]).reshape(-1, 2)
    boxes = []
    for _ in range(cfg.n_boxes):
        half = rng.uniform(*cfg.box_half, 2)
        centre = place(float(np.hypot(*half)))
        yaw = rng.uniform(0, math.pi)
        axes = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
        boxes.append(_box_corners(centre, half, axes))
    m_r = rng.uniform(*cfg.moving_radius, cfg.n_moving)
    m_c = np.array([place(r) for r in m_r]).reshape(-1, 2)
    speed = rng.uniform(*cfg.moving_speed, cfg.n_moving)
    ang = rng.uniform(-math.pi, math.pi, cfg.n_moving)
    vel = np.stack([speed * np.cos(ang), speed * np.sin(ang)], axis=1).reshape(-1, 2)
    k = cfg.n_moving
    return World(
        bounds=bounds,
        static_centres=s_c,
        static_radii=s_r,
        boxes=np.array(boxes).reshape(-1, 4, 2),
        moving_centres=m_c,
        moving_radii=m_r,
        velocities=vel,
        origins=m_c.copy(),
        amplitudes=np.zeros((k, 2)),
        omegas=np.zeros(k),
        phases=np.zeros(k),
    )


def world_from_scene(scene: Scene, level: int = 0) -> World:
    """The obstacles of ``scene`` at ``level`` (and the arena's walls) as a 2-D world.

    Boxes become their footprint rectangle (upright boxes; a tilted box uses its x-y axes);
    other types the circle circumscribing their footprint. Mocap obstacles with a motion
    oscillate as their ``mfrl:motion`` says.
    """
    boxes = []
    s_c, s_r, m_c, m_r, amp, om, ph = [], [], [], [], [], [], []
    for ob in scene.obstacles_at(level):
        centre = np.asarray(ob.pos[:2], dtype=np.float64)
        if ob.geom_type == "box":
            axes = ob.rot[:2, :2]
            boxes.append(_box_corners(centre, np.asarray(ob.size[:2]), axes))
            continue
        if ob.geom_type == "ellipsoid":
            radius = float(np.max(ob.size[:2]))
        else:
            radius = float(ob.size[0])
            if ob.geom_type in ("cylinder", "capsule"):
                tilt = float(np.hypot(*ob.rot[:2, 2]))  # half length projected on the ground
                radius += tilt * float(ob.size[1])
        motion = getattr(ob, "motion", None)
        if motion is None:
            s_c.append(centre)
            s_r.append(radius)
        else:
            m_c.append(centre)
            m_r.append(radius)
            amp.append(np.asarray(motion.amplitude, dtype=np.float64))
            om.append(2.0 * math.pi / motion.period)
            ph.append(motion.phase)
    k = len(m_r)
    m_c_arr = np.array(m_c, dtype=np.float64).reshape(-1, 2)
    return World(
        bounds=scene.bounds,
        static_centres=np.array(s_c, dtype=np.float64).reshape(-1, 2),
        static_radii=np.array(s_r, dtype=np.float64),
        boxes=np.array(boxes, dtype=np.float64).reshape(-1, 4, 2),
        moving_centres=m_c_arr.copy(),
        moving_radii=np.array(m_r, dtype=np.float64),
        velocities=np.zeros((k, 2)),
        origins=m_c_arr,
        amplitudes=np.array(amp, dtype=np.float64).reshape(-1, 2),
        omegas=np.array(om, dtype=np.float64),
        phases=np.array(ph, dtype=np.float64),
    )


# --- the rung --------------------------------------------------------------------------------
class Sim2D(SkillRung):
    """The kinematic 2-D skill rung (see the module docstring).

    Args:
        task: kinematics, sensor and rewards.
        world: a fixed world; default a :func:`random_world` of ``world_cfg`` from ``seed``.
        world_cfg: obstacle counts and sizes of the random world; substeps and clearance.
        seed: seeds the world (if random) and the spawns.
    """

    name = "2d"

    def __init__(
        self,
        task: TaskConfig,
        world: World | None = None,
        *,
        world_cfg: WorldConfig | None = None,
        seed: int | None = None,
        level: int = 0,
        cost: float = 1.0,
    ):
        self.task = task
        self.world_cfg = world_cfg or WorldConfig()
        self.level = int(level)
        self.cost = float(cost)
        seq = np.random.SeedSequence(seed)
        world_seq, spawn_seq = seq.spawn(2)
        self.world = world or random_world(self.world_cfg, np.random.default_rng(world_seq))
        self._rng = np.random.default_rng(spawn_seq)
        self._angles = beam_angles(task.sensor)
        self.position = np.zeros(2)
        self.heading = 0.0
        self.crashes = 0
        self.steps = 0
        self.reset()

    # --- sensing -------------------------------------------------------------------------
    def distances(self) -> np.ndarray:
        """Hit distance of every beam, m (``range_max`` if nothing is in range)."""
        a = self.heading + self._angles
        dirs = np.stack([np.cos(a), np.sin(a)], axis=1)
        w = self.world
        rmax = self.task.sensor.range_max
        return cast_rays(self.position, dirs, w.centres, w.radii, w.segments, rmax)

    @property
    def readings(self) -> np.ndarray:
        return self._readings.copy()

    def collides(self) -> bool:
        """Whether the robot's disc overlaps an obstacle or a wall."""
        return self.world.clearance(self.position) < self.task.robot_radius

    # --- episodes ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None) -> np.ndarray:
        if seed is not None:
            self._rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1])
        self._spawn()
        return self.readings

    def place(self, position, heading: float) -> np.ndarray:
        """Put the robot at ``position`` with ``heading`` (rad); return its readings."""
        self.position = np.array(position, dtype=np.float64).reshape(2)
        self.heading = float(heading)
        self._sense()
        return self.readings

    def _sense(self) -> np.ndarray:
        d = self.distances()
        self._last_distances = d
        self._readings = discretise(d, self.task.sensor)
        return d

    def _spawn(self) -> None:
        """A random position with ``clearance`` of free space, and a random heading."""
        xmin, ymin, xmax, ymax = self.world.bounds
        need = max(self.world_cfg.clearance, self.task.robot_radius)
        lo, hi = np.array([xmin, ymin]) + need, np.array([xmax, ymax]) - need
        best, best_c = None, -np.inf
        for _ in range(20):  # 20 batches of 64 candidates
            pts = self._rng.uniform(lo, hi, (64, 2))
            c = clearance(pts, self.world)
            i = int(np.argmax(c >= need)) if np.any(c >= need) else int(np.argmax(c))
            if c[i] >= need:
                best = pts[i]
                break
            if c[i] > best_c:
                best, best_c = pts[i], c[i]
        self.position = np.array(best, dtype=np.float64)
        self.heading = float(self._rng.uniform(-math.pi, math.pi))
        self._sense()

    def step(self, action: int) -> Transition:
        if action not in (0, 1, 2):
            raise ValueError(f"action must be 0, 1 or 2, got {action!r}")
        task = self.task
        state = self._readings
        n = self.world_cfg.substeps
        dt = task.action_dt / n
        dpsi = math.radians(task.turn_deg) * float(TURN[action]) / n
        crashed = False
        for _ in range(n):
            self.heading += dpsi
            self.position = self.position + task.speed * dt * np.array(
                [math.cos(self.heading), math.sin(self.heading)]
            )
            self.world.advance(dt)
            if self.collides():
                crashed = True
                break
        self.heading = math.atan2(math.sin(self.heading), math.cos(self.heading))
        self.steps += 1
        info = {"crashed": crashed, "position": self.position.copy(), "heading": self.heading}
        if crashed:
            self.crashes += 1
            reward = reward_of(state, True, task)
            self._spawn()
        else:
            self._sense()
        d = self._last_distances
        next_state = self._readings
        if not crashed:
            reward = reward_of(next_state, False, task)
        info["distances"] = d
        return Transition(state, int(action), next_state, reward, crashed, info)
