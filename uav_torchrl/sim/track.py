"""Race tracks as data: gates in flying order, a start pose, validation, jitter and a random generator.

A track file (YAML) follows the schema of docs/interfaces.md; extra keys are kept in ``Track.extra``::

    name: soccer_easy
    start: {x: 0.0, y: -30.0, z: 0.1, yaw_deg: 0.0}
    gates:
      - {x: 20.0, y: -30.0, z: 2.0, yaw_deg: 0.0, size: 1.6}

``yaw_deg`` of a gate is the flight direction through it (0 = +x, counter-clockwise); ``size`` is the
inner side of its square opening in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

GATE_KEYS = ("x", "y", "z", "yaw_deg", "size")
START_KEYS = ("x", "y", "z", "yaw_deg")


class TrackError(ValueError):
    """A track file or dict that does not describe a valid race track."""


@dataclass(frozen=True)
class Gate:
    """A square gate: centre (m), flight direction ``yaw_deg`` and inner opening ``size`` (m)."""

    x: float
    y: float
    z: float
    yaw_deg: float
    size: float

    @cached_property
    def centre(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z])

    @cached_property
    def normal(self) -> np.ndarray:
        """Unit flight direction through the gate."""
        yaw = math.radians(self.yaw_deg)
        return np.array([math.cos(yaw), math.sin(yaw), 0.0])

    @cached_property
    def lateral(self) -> np.ndarray:
        """Unit vector in the gate plane pointing left of the flight direction."""
        yaw = math.radians(self.yaw_deg)
        return np.array([-math.sin(yaw), math.cos(yaw), 0.0])


@dataclass(frozen=True)
class Track:
    """A named list of gates in flying order (the lap closes back to gate 0) and a start pose."""

    name: str
    start: tuple[float, float, float, float]  # x, y, z, yaw_deg
    gates: tuple[Gate, ...]
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    @property
    def centres(self) -> np.ndarray:
        return np.stack([g.centre for g in self.gates])

    def lap_length(self) -> float:
        """Length of the closed polyline through the gate centres (m)."""
        c = self.centres
        return float(np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1).sum())


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise TrackError(f"{where} must be a finite number, got {value!r}")
    return float(value)


def _fields(entry: Any, keys: tuple[str, ...], where: str, optional: Mapping[str, float] = {}) -> dict:
    if not isinstance(entry, Mapping):
        raise TrackError(f"{where} must be a mapping with keys {list(keys)}, got {entry!r}")
    missing = [k for k in keys if k not in entry and k not in optional]
    if missing:
        raise TrackError(f"{where} is missing required key(s) {missing} (required: {list(keys)})")
    return {k: _number(entry.get(k, optional.get(k)), f"{where}.{k}") for k in keys}


def track_from_dict(data: Mapping[str, Any], source: str = "track", min_gate_spacing: float = 2.0) -> Track:
    """Validate a track mapping (docs/interfaces.md schema) and build a ``Track``. Raises ``TrackError``."""
    if not isinstance(data, Mapping):
        raise TrackError(f"{source}: a track must be a mapping with keys name, start, gates; got {type(data).__name__}")
    missing = [k for k in ("name", "start", "gates") if k not in data]
    if missing:
        raise TrackError(f"{source}: missing required key(s) {missing} (required: name, start, gates)")
    gates_raw = data["gates"]
    if not isinstance(gates_raw, (list, tuple)) or len(gates_raw) < 2:
        n = len(gates_raw) if isinstance(gates_raw, (list, tuple)) else gates_raw
        raise TrackError(f"{source}: 'gates' must be a list of at least 2 gates, got {n!r}")
    start = _fields(data["start"], START_KEYS, f"{source}: start")
    gates = []
    for i, g in enumerate(gates_raw):
        vals = _fields(g, GATE_KEYS, f"{source}: gates[{i}]", optional={"size": 1.6})
        if vals["size"] <= 0:
            raise TrackError(f"{source}: gates[{i}].size must be > 0 (inner opening in m), got {vals['size']}")
        if vals["z"] - vals["size"] / 2 < 0:
            raise TrackError(f"{source}: gates[{i}] opening reaches below the ground (z={vals['z']}, size={vals['size']})")
        gates.append(Gate(**vals))
    for i in range(len(gates)):
        for j in range(i + 1, len(gates)):
            d = float(np.linalg.norm(gates[i].centre - gates[j].centre))
            reach = 0.5 * (gates[i].size + gates[j].size) + 0.3
            if d < max(min_gate_spacing, reach):
                raise TrackError(
                    f"{source}: gates[{i}] and gates[{j}] overlap or are too close "
                    f"({d:.2f} m apart, need >= {max(min_gate_spacing, reach):.2f} m)"
                )
    extra = {k: v for k, v in data.items() if k not in ("name", "start", "gates")}
    s = start
    return Track(str(data["name"]), (s["x"], s["y"], s["z"], s["yaw_deg"]), tuple(gates), extra)


def load_track(path: str | Path) -> Track:
    """Read and validate a track YAML file."""
    path = Path(path)
    if not path.is_file():
        raise TrackError(f"track file {str(path)!r} does not exist")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise TrackError(f"track file {str(path)!r} is not valid YAML: {exc}") from exc
    return track_from_dict(data, source=str(path))


def jitter_track(track: Track, rng: np.random.Generator, position_m: float, yaw_deg: float) -> Track:
    """Displace every gate uniformly by up to ``position_m`` in x and y and ``yaw_deg`` in yaw."""
    if position_m <= 0 and yaw_deg <= 0:
        return track
    gates = tuple(
        replace(
            g,
            x=g.x + float(rng.uniform(-position_m, position_m)),
            y=g.y + float(rng.uniform(-position_m, position_m)),
            yaw_deg=g.yaw_deg + float(rng.uniform(-yaw_deg, yaw_deg)),
        )
        for g in track.gates
    )
    return replace(track, gates=gates)


def scale_gates(track: Track, scale: float) -> Track:
    """Every gate's opening times ``scale`` (centres, directions and the frame bars' width unchanged)."""
    if scale == 1.0:
        return track
    return replace(track, gates=tuple(replace(g, size=g.size * scale) for g in track.gates))


def _fixed_or_drawn(rng: np.random.Generator, bounds: tuple, integer: bool = False) -> float:
    """``low`` when ``bounds = (low, high)`` is one value (drawing nothing, so seeded streams stay as they
    were), else a uniform draw in it (inclusive for ``integer``)."""
    low, high = bounds
    if low == high:
        return low
    return int(rng.integers(low, high + 1)) if integer else float(rng.uniform(low, high))


def random_track(
    rng: np.random.Generator,
    n_gates: int | tuple[int, int] = 12,
    field_size: tuple[float, float] = (105.0, 68.0),
    radius_range: tuple[float, float] = (14.0, 26.0),
    height_range: tuple[float, float] = (1.5, 4.0),
    size: float = 1.6,
    max_tries: int = 200,
    aspect_range: tuple[float, float] = (1.5, 1.5),
    scale_range: tuple[float, float] = (1.0, 1.0),
    harmonics: int = 3,
) -> Track:
    """A random closed counter-clockwise loop of ``n_gates`` gates inside the field.

    Gates sit on a star-shaped loop around the field centre (angles evenly spread with noise, radius
    smooth in angle: ``harmonics`` Fourier terms squashed into ``radius_range``; the whole loop scaled by a
    factor drawn from ``scale_range`` and stretched along the field by one from ``aspect_range``); each gate faces the chord from its predecessor
    to its successor, so the next gate is always ahead. ``n_gates`` is a count or an inclusive
    ``(low, high)`` range drawn per track. Retries until the track validates. The defaults draw what
    they drew before the ranges existed (a fixed count and stretch draw nothing), so seeded tracks are
    the same.
    """
    if isinstance(harmonics, bool) or not isinstance(harmonics, int) or harmonics < 1:
        raise TrackError(f"random_track: harmonics must be an integer >= 1, got {harmonics!r}")
    counts = (n_gates, n_gates) if isinstance(n_gates, (int, np.integer)) else tuple(n_gates)
    if len(counts) != 2 or not 3 <= counts[0] <= counts[1]:
        raise TrackError(f"random_track: n_gates must be >= 3 or a (low, high) range of such counts, got {n_gates!r}")
    for name, bounds in (("aspect_range", aspect_range), ("scale_range", scale_range)):
        if len(bounds) != 2 or not 0 < bounds[0] <= bounds[1]:
            raise TrackError(f"random_track: {name} must be (low, high) with 0 < low <= high, got {bounds!r}")
    half_x, half_y = field_size[0] / 2 - 5.0, field_size[1] / 2 - 5.0
    for _ in range(max_tries):
        n = int(_fixed_or_drawn(rng, counts, integer=True))
        aspect, scale = _fixed_or_drawn(rng, aspect_range), _fixed_or_drawn(rng, scale_range)
        base = np.linspace(0, 2 * np.pi, n, endpoint=False)
        angles = base + rng.uniform(-0.25, 0.25, n) * (2 * np.pi / n)
        terms = rng.normal(0, 1, (harmonics, 2))
        r_mid, r_amp = np.mean(radius_range), 0.5 * (radius_range[1] - radius_range[0])
        wave = sum(h[0] * np.cos((k + 1) * angles) + h[1] * np.sin((k + 1) * angles) for k, h in enumerate(terms))
        radius = scale * (r_mid + r_amp * np.tanh(wave / 2))
        xs = np.clip(aspect * radius * np.cos(angles), -half_x, half_x)
        ys = np.clip(radius * np.sin(angles), -half_y, half_y)
        zs = rng.uniform(*height_range, n)
        pts = np.stack([xs, ys], 1)
        chord = np.roll(pts, -1, 0) - np.roll(pts, 1, 0)
        yaws = np.degrees(np.arctan2(chord[:, 1], chord[:, 0]))
        gates = [dict(x=float(x), y=float(y), z=float(z), yaw_deg=float(w), size=size) for x, y, z, w in zip(xs, ys, zs, yaws)]
        back = -chord[0] / np.linalg.norm(chord[0])
        sx, sy = pts[0] + 8.0 * back
        start = dict(x=float(sx), y=float(sy), z=0.1, yaw_deg=float(yaws[0]))
        try:
            return track_from_dict({"name": "random", "start": start, "gates": gates}, source="random track", min_gate_spacing=6.0)
        except TrackError:
            continue
    raise TrackError(f"random_track: no valid track found in {max_tries} tries (radius_range={radius_range})")


def gate_crossing(p0: np.ndarray, p1: np.ndarray, gate: Gate, margin: float = 0.0) -> int:
    """Index of the first segment ``p0[k] -> p1[k]`` that crosses ``gate`` forwards inside its opening.

    ``p0``, ``p1``: (K, 3) segment end points (consecutive physics-step positions). Returns -1 if none.
    A crossing counts when the signed distance to the gate plane goes from < 0 to >= 0 and the crossing
    point lies within ``size/2 - margin`` of the centre along both in-plane axes (lsy_drone_racing's rule).
    """
    c, n, lat = gate.centre, gate.normal, gate.lateral
    d0 = p0 @ n - c @ n
    d1 = p1 @ n - c @ n
    hits = np.flatnonzero((d0 < 0.0) & (d1 >= 0.0))
    half = 0.5 * gate.size - margin
    for k in hits:
        t = d0[k] / (d0[k] - d1[k])
        q = p0[k] + t * (p1[k] - p0[k]) - c
        if abs(q @ lat) <= half and abs(q[2]) <= half:
            return int(k)
    return -1

