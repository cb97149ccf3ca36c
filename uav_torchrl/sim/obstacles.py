"""Obstacles on the course that only the LiDAR sees: layouts drawn per episode, and their motion.

``obstacles.kind`` (``conf/obstacles/``): ``none`` (the default of every task before obstacles existed: it
draws nothing, so the random streams stay as they were), ``static``, ``dynamic`` or ``mixed`` (each
obstacle of a layout moves with probability ``moving_fraction``, else stands, so an episode holds both). A layout is drawn from
the env's generator at every reset (reproducible from the env's seed) by ``draw_layout``:

- **static**: ``count`` bodies standing on the ground, each placed on a different leg of the lap (the
  straight line from one gate to the next) so that it blocks that line: a pillar (a cylinder), a panel (a
  thin wall turned across the leg) or a box, tall enough that the line passes through it, never nearer a
  gate's centre than ``gate_clearance_m`` plus its own size (so never in a gate's opening, and the drone has
  room to come back onto the gate's axis);
- **dynamic**: ``count`` spheres that float across a leg at the leg's height, back and forth along a line
  turned ``cross_angle_deg`` from the leg, either sinusoidally (``periodic``) or at a constant speed with a
  turn at each end (``straight``), at most ``max_speed`` m/s; each starts at a random phase.

Each obstacle's ``footprint`` is the 2-D capsule (a segment and a radius, on the ground plane) it can ever
occupy: the whole sweep for a moving one. The obstacle-aware planner (``sim/rival.py``) flies around the
footprints, so a layout always leaves a flyable line; the tests fly the planner through layouts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .track import Track

KINDS = ("none", "static", "dynamic", "mixed")
SHAPES = ("pillar", "panel", "box")
MOTIONS = ("periodic", "straight")


@dataclass
class ObstacleParams:
    """How many obstacles, of what sizes, how they move (``conf/obstacles/*.yaml``; the module docstring)."""

    kind: str = "none"  # none | static | dynamic | mixed
    count: int = 4  # per episode, each on a different leg of the lap (fewer if the track has fewer long legs)
    shapes: tuple[str, ...] = SHAPES  # static: drawn uniformly
    radius_m: tuple[float, float] = (0.3, 0.8)  # pillar and sphere radius, half a box's side
    panel_width_m: tuple[float, float] = (1.5, 3.0)
    height_above_line_m: tuple[float, float] = (1.0, 3.0)  # how far a static body reaches above the leg's line
    lateral_offset_m: float = 0.3  # the body's centre is at most this far off the leg's line
    gate_clearance_m: float = 3.0  # from any gate centre to the body's footprint (horizontal)
    motions: tuple[str, ...] = MOTIONS  # dynamic: drawn uniformly
    max_speed: float = 4.0  # m/s, dynamic
    amplitude_m: tuple[float, float] = (1.5, 3.0)  # dynamic: half the sweep
    cross_angle_deg: float = 30.0  # dynamic: the sweep is turned 90 +- this from the leg
    moving_fraction: float = 0.5  # mixed: the chance that an obstacle is a moving sphere

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"obstacles.kind must be one of {KINDS}, got {self.kind!r}")
        if isinstance(self.count, bool) or not isinstance(self.count, int) or not 0 <= self.count <= 32:
            raise ValueError(f"obstacles.count must be an integer in [0, 32], got {self.count!r}")
        bad = [s for s in self.shapes if s not in SHAPES]
        if not self.shapes or bad:
            raise ValueError(f"obstacles.shapes must be a non-empty list of {SHAPES}, got {list(self.shapes)}")
        bad = [m for m in self.motions if m not in MOTIONS]
        if not self.motions or bad:
            raise ValueError(f"obstacles.motions must be a non-empty list of {MOTIONS}, got {list(self.motions)}")
        for name in ("radius_m", "panel_width_m", "height_above_line_m", "amplitude_m"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
                raise ValueError(f"obstacles.{name} must be [low, high] with 0 < low <= high, got {list(getattr(self, name))}")
        for name in ("lateral_offset_m", "gate_clearance_m"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"obstacles.{name} must be a finite number >= 0, got {getattr(self, name)}")
        if not (math.isfinite(self.max_speed) and self.max_speed > 0):
            raise ValueError(f"obstacles.max_speed must be > 0 (m/s), got {self.max_speed}")
        if not 0 <= self.moving_fraction <= 1:
            raise ValueError(f"obstacles.moving_fraction must be in [0, 1], got {self.moving_fraction}")
        if not 0 <= self.cross_angle_deg < 90:
            raise ValueError(f"obstacles.cross_angle_deg must be in [0, 90), got {self.cross_angle_deg}")
        self.shapes, self.motions = tuple(self.shapes), tuple(self.motions)
        for name in ("radius_m", "panel_width_m", "height_above_line_m", "amplitude_m"):
            setattr(self, name, tuple(float(v) for v in getattr(self, name)))

    @property
    def enabled(self) -> bool:
        return self.kind != "none" and self.count > 0


def sweep_fraction(u: np.ndarray, periodic) -> np.ndarray:
    """Where along its sweep (-1..1) a moving obstacle is at phase ``u`` in [0, 1): sinusoidally where
    ``periodic``, else at a constant speed turning at the ends (a triangle wave). ``periodic`` may be an array."""
    return np.where(periodic, np.sin(2 * np.pi * u), np.where(u < 0.5, 4 * u - 1, 3 - 4 * u))


class Obstacle(NamedTuple):
    """One obstacle of a layout, in the race's frame.

    ``shape``: pillar | panel | box | sphere; ``centre`` (3,) m (for a moving one, the middle of its sweep);
    ``half_extents`` (3,) m of its box in its own frame (a pillar's radius twice, then half its height; a
    sphere's radius three times); ``yaw`` rad; ``sweep`` (3,) unit direction of motion and ``amplitude`` m
    (0 for a static one), ``period`` s of one back-and-forth, ``phase`` in [0, 1), ``motion`` periodic |
    straight | none.
    """

    shape: str
    centre: np.ndarray
    half_extents: np.ndarray
    yaw: float
    sweep: np.ndarray
    amplitude: float = 0.0
    period: float = 1.0
    phase: float = 0.0
    motion: str = "none"

    @property
    def moves(self) -> bool:
        return self.amplitude > 0

    @property
    def radius(self) -> float:
        """The radius of its footprint's capsule: its largest horizontal reach from its axis."""
        hx, hy, _ = self.half_extents
        if self.shape == "panel":  # the capsule runs along the panel's width
            return float(hx)
        return float(math.hypot(hx, hy)) if self.shape == "box" else float(hx)

    def position(self, t: float) -> np.ndarray:
        """Its centre at episode time ``t`` (s)."""
        return self.positions(np.array([t]))[0]

    def positions(self, times: np.ndarray) -> np.ndarray:
        """(T, 3) its centre at the episode times ``times`` (T,) (s)."""
        times = np.asarray(times, float)
        if not self.moves:
            return np.broadcast_to(self.centre, (len(times), 3))
        s = sweep_fraction((times / self.period + self.phase) % 1.0, self.motion == "periodic")
        return self.centre + (self.amplitude * s)[:, None] * self.sweep

    def footprint(self) -> tuple[np.ndarray, np.ndarray, float]:
        """The 2-D capsule ``(p0, p1, radius)`` it can ever occupy (ground plane, the race's frame)."""
        c = self.centre[:2]
        if self.moves:
            d = self.amplitude * self.sweep[:2]
            return c - d, c + d, self.half_extents[0]
        if self.shape == "panel":
            along = self.half_extents[1] * np.array([-math.sin(self.yaw), math.cos(self.yaw)])
            return c - along, c + along, self.half_extents[0]
        return c.copy(), c.copy(), self.radius

    def bounding_radius(self) -> float:
        """A sphere about ``centre`` that holds it wherever it moves."""
        return float(np.linalg.norm(self.half_extents)) + self.amplitude


def _legs(track: Track, params: ObstacleParams) -> list[int]:
    """The legs (gate k -> k + 1) long enough for an obstacle clear of both gates."""
    c = track.centres
    lengths = np.linalg.norm(np.roll(c, -1, axis=0)[:, :2] - c[:, :2], axis=1)
    return [k for k, length in enumerate(lengths) if length > 2 * (params.gate_clearance_m + params.radius_m[0])]


def _clear_of(points, obstacle: Obstacle, clearance: float) -> bool:
    """Whether ``obstacle``'s footprint stays ``clearance`` from every one of ``points`` (none: True)."""
    return len(points) == 0 or np.min(footprint_distance(points, obstacle)) >= clearance


def _draw_one(track: Track, leg: int, params: ObstacleParams, rng: np.random.Generator) -> Obstacle:
    a, b = track.gates[leg].centre, track.gates[(leg + 1) % len(track.gates)].centre
    heading = b - a
    heading[2] = 0.0
    length = float(np.linalg.norm(heading))
    heading /= length
    left = np.array([-heading[1], heading[0], 0.0])
    frac = rng.uniform(0.35, 0.65)
    on_line = a + frac * (b - a)
    offset = rng.uniform(-params.lateral_offset_m, params.lateral_offset_m)
    leg_yaw = math.atan2(heading[1], heading[0])
    r = rng.uniform(*params.radius_m)
    moving = params.kind == "dynamic" or (params.kind == "mixed" and rng.random() < params.moving_fraction)
    if moving:
        motion = params.motions[int(rng.integers(len(params.motions)))]
        amplitude = rng.uniform(*params.amplitude_m)
        turn = math.radians(90.0 + rng.uniform(-params.cross_angle_deg, params.cross_angle_deg))
        sweep = np.array([math.cos(leg_yaw + turn), math.sin(leg_yaw + turn), 0.0])
        # the peak speed is max_speed at the fastest: 2 pi A / T (periodic) or 4 A / T (straight)
        speed = rng.uniform(0.5, 1.0) * params.max_speed
        period = (2 * math.pi if motion == "periodic" else 4.0) * amplitude / speed
        centre = on_line + offset * left
        return Obstacle("sphere", centre, np.full(3, r), 0.0, sweep, amplitude, period, float(rng.random()), motion)
    shape = params.shapes[int(rng.integers(len(params.shapes)))]
    top = on_line[2] + rng.uniform(*params.height_above_line_m)
    centre = on_line + offset * left
    centre[2] = top / 2
    if shape == "pillar":
        half = np.array([r, r, top / 2])
        yaw = 0.0
    elif shape == "panel":  # a thin wall across the leg (its width along the body's y axis)
        width = rng.uniform(*params.panel_width_m)
        half = np.array([0.1, width / 2, top / 2])
        yaw = leg_yaw + math.radians(rng.uniform(-30.0, 30.0))
    else:
        half = np.array([r, rng.uniform(params.radius_m[0], params.radius_m[1]), top / 2])
        yaw = leg_yaw + rng.uniform(-math.pi, math.pi)
    return Obstacle(shape, centre, half, yaw, np.zeros(3))


def _on_grid(obstacle: Obstacle) -> Obstacle:
    """Its sizes on a 5 cm grid (the world makes one collision shape per size)."""
    return obstacle._replace(half_extents=np.maximum(np.round(obstacle.half_extents / 0.05) * 0.05, 0.05))


def draw_layout(track: Track, params: ObstacleParams, rng: np.random.Generator,
                keep_clear: tuple = (), keep_clear_m: float = 3.0) -> tuple[Obstacle, ...]:
    """One episode's obstacles on ``track`` (none if ``params.kind`` is ``none``: then nothing is drawn).

    Up to ``params.count`` legs are chosen without repetition among those long enough; on each, up to 20
    draws are tried for a body clear of every gate and ``keep_clear_m`` clear of the points ``keep_clear``
    (the spawns), else the leg is left empty.
    """
    if not params.enabled:
        return ()
    legs = _legs(track, params)
    if not legs:
        return ()
    chosen = rng.choice(legs, size=min(params.count, len(legs)), replace=False)
    layout = []
    for leg in sorted(int(k) for k in chosen):
        for _ in range(20):
            obstacle = _on_grid(_draw_one(track, leg, params, rng))
            if _clear_of(track.centres, obstacle, params.gate_clearance_m) and _clear_of(keep_clear, obstacle, keep_clear_m):
                layout.append(obstacle)
                break
    return tuple(layout)


def footprint_distance(point: np.ndarray, obstacle: Obstacle) -> float | np.ndarray:
    """Horizontal distance from ``point`` (>= 2 coordinates, or points (..., >= 2)) to ``obstacle``'s footprint
    (negative inside): a float for one point, an array (...) for several."""
    p0, p1, r = obstacle.footprint()
    q = np.asarray(point, float)[..., :2]
    d = p1 - p0
    t = np.zeros(q.shape[:-1]) if not d.any() else np.clip((q - p0) @ d / np.dot(d, d), 0.0, 1.0)
    dist = np.linalg.norm(q - (p0 + t[..., None] * d), axis=-1) - r
    return float(dist) if dist.ndim == 0 else dist


def obstacle_to_dict(obstacle: Obstacle) -> dict:
    """An obstacle as plain JSON-able values (recordings keep layouts this way; ``obstacle_from_dict`` reads it)."""
    out = obstacle._asdict()
    for key in ("centre", "half_extents", "sweep"):
        out[key] = [float(v) for v in out[key]]
    for key in ("yaw", "amplitude", "period", "phase"):
        out[key] = float(out[key])
    return out


def obstacle_from_dict(data: dict) -> Obstacle:
    values = dict(data)
    for key in ("centre", "half_extents", "sweep"):
        values[key] = np.asarray(values[key], float)
    return Obstacle(**values)
