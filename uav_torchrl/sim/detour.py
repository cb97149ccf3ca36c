"""Waypoints around obstacles: the obstacle-aware part of the baseline planner (``sim/rival.py``).

The planner reads the obstacles (it is the lap-time reference, not a perceiving agent). Each obstacle is
its ``footprint``: the 2-D capsule it can ever occupy (``sim/obstacles.py``; a moving one's whole sweep),
as tall as the flight (a static body reaches above the line it blocks, a moving one flies at the line's
height), so the planner goes around it sideways. ``detour`` walks the waypoints leg by leg; where a leg's
straight line passes within ``margin`` of a static footprint, it inserts one waypoint beside the first such
footprint on the side that needs the smaller turn, and checks the two new legs the same way (a few levels
deep). ``clearance`` is what the planner checks the spline against. A moving obstacle's sweep is crossed,
not flown around: where the timed path's schedule meets the obstacle (``crossings``, ``conflicts``), the
path is moved to the nearest point of the sweep line that the obstacle keeps clear of while the path is
there (``crossing_point``, ``insert_waypoint``).
"""

from __future__ import annotations

import math

import numpy as np

from .obstacles import Obstacle

SCHEDULE_SLACK_S = 0.1  # how far off its schedule a pilot may be when it crosses a moving obstacle's sweep
SAMPLES_PER_LEG = 40  # catmull_rom's samples between two waypoints
MAX_CROSSINGS = 6  # changed crossings per moving obstacle (a rival's two laps cross each sweep twice or more)


def _point_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    dx, dy = bx - ax, by - ay
    dd = dx * dx + dy * dy
    t = 0.0 if dd == 0.0 else min(1.0, max(0.0, ((px - ax) * dx + (py - ay) * dy) / dd))
    return math.hypot(px - ax - t * dx, py - ay - t * dy)


def _segment_distance(a: np.ndarray, b: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> float:
    """Distance between the 2-D segments a-b and p0-p1 (0 where they cross), in plain floats: the planner
    asks it for every leg and obstacle at every reset."""
    ax, ay, bx, by = float(a[0]), float(a[1]), float(b[0]), float(b[1])
    cx, cy, dx, dy = float(p0[0]), float(p0[1]), float(p1[0]), float(p1[1])

    def side(px, py, qx, qy, rx, ry):
        return (qx - px) * (ry - py) - (qy - py) * (rx - px)

    d1, d2 = side(ax, ay, bx, by, cx, cy), side(ax, ay, bx, by, dx, dy)
    d3, d4 = side(cx, cy, dx, dy, ax, ay), side(cx, cy, dx, dy, bx, by)
    if d1 * d2 < 0 and d3 * d4 < 0:
        return 0.0
    return min(_point_segment(ax, ay, cx, cy, dx, dy), _point_segment(bx, by, cx, cy, dx, dy),
               _point_segment(cx, cy, ax, ay, bx, by), _point_segment(dx, dy, ax, ay, bx, by))


def _beside(a: np.ndarray, b: np.ndarray, footprint: tuple, margin: float) -> np.ndarray:
    """The waypoint beside an obstacle's ``footprint`` (p0, p1, radius) for the leg a -> b (3-D points)."""
    d2 = (b - a)[:2]
    length = float(np.linalg.norm(d2))
    d2 = d2 / max(length, 1e-9)
    n2 = np.array([-d2[1], d2[0]])
    p0, p1, r = footprint
    across = [float(n2 @ (p - a[:2])) for p in (p0, p1)]
    along = float(np.clip(np.mean([d2 @ (p - a[:2]) for p in (p0, p1)]), 0.0, length))
    left, right = max(across) + r + margin, min(across) - r - margin
    offset = left if abs(left) <= abs(right) else right
    frac = along / max(length, 1e-9)
    point = a + frac * (b - a)
    point[:2] += offset * n2
    return point


def _around(a: np.ndarray, b: np.ndarray, footprints: list[tuple], margin: float, depth: int) -> list[np.ndarray]:
    if depth > 3:
        return []
    blocking = []
    for p0, p1, r in footprints:
        if _segment_distance(a, b, p0, p1) < r + margin:
            centre = 0.5 * (p0 + p1)
            blocking.append((float(np.dot(centre - a[:2], (b - a)[:2])), (p0, p1, r)))
    if not blocking:
        return []
    footprint = min(blocking, key=lambda item: item[0])[1]
    w = _beside(a, b, footprint, margin)
    return _around(a, w, footprints, margin, depth + 1) + [w] + _around(w, b, footprints, margin, depth + 1)


def detour(waypoints: np.ndarray, obstacles: tuple[Obstacle, ...], margin: float) -> np.ndarray:
    """``waypoints`` (N, 3) with waypoints inserted so that every leg clears every footprint by ``margin``."""
    if not obstacles:
        return waypoints
    footprints = [ob.footprint() for ob in obstacles]
    out = [waypoints[0]]
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        out.extend(_around(a, b, footprints, margin, 0))
        out.append(b)
    return np.stack(out)


def clearance(points: np.ndarray, obstacles: tuple[Obstacle, ...]) -> float:
    """The smallest horizontal distance from ``points`` (M, 3) to any footprint (inf without obstacles)."""
    if not obstacles:
        return float("inf")
    q = np.asarray(points, float)[:, :2]
    best = np.inf
    for ob in obstacles:
        p0, p1, r = ob.footprint()
        d = p1 - p0
        t = np.zeros(len(q)) if not d.any() else np.clip(((q - p0) @ d) / (d @ d), 0.0, 1.0)
        best = min(best, float((np.linalg.norm(q - (p0 + t[:, None] * d), axis=1) - r).min()))
    return best


def crossings(positions: np.ndarray, obstacle: Obstacle, reach: float) -> list[tuple[int, int]]:
    """The runs ``(first, last)`` of path samples within ``reach`` of a moving obstacle's footprint."""
    p0, p1, r = obstacle.footprint()
    q = positions[:, :2]
    d = p1 - p0
    t = np.clip(((q - p0) @ d) / (d @ d), 0.0, 1.0)
    inside = np.linalg.norm(q - (p0 + t[:, None] * d), axis=1) < r + reach
    edges = np.flatnonzero(np.diff(np.concatenate([[0], inside.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), (edges[1::2] - 1).tolist()))


def _run_gap(path, obstacle: Obstacle, first: int, last: int) -> float:
    """The smallest distance between the path's schedule over samples ``first..last`` and ``obstacle``'s
    surface, the schedule shifted by up to ``SCHEDULE_SLACK_S`` either way."""
    times = np.arange(path.times[first], path.times[last] + 1e-9, 0.02)
    points = path.positions_at(times)
    shifts = np.linspace(-SCHEDULE_SLACK_S, SCHEDULE_SLACK_S, 5)
    centres = obstacle.positions((times[None] + shifts[:, None]).ravel()).reshape(len(shifts), len(times), 3)
    return float(np.linalg.norm(points[None] - centres, axis=2).min()) - obstacle.half_extents[0]


def conflicts(path, moving: tuple[Obstacle, ...], margin: float) -> list[tuple[float, Obstacle, int]]:
    """``(time, obstacle, middle sample)`` of every crossing of a moving obstacle's sweep where the path's
    schedule passes nearer than half the margin (``_run_gap``), earliest first."""
    out = []
    for ob in moving:
        for first, last in crossings(path.positions, ob, margin):
            if _run_gap(path, ob, first, last) < 0.5 * margin:
                out.append((float(path.times[first]), ob, (first + last) // 2))
    return sorted(out, key=lambda c: c[0])


def _crossing_candidates(waypoints: np.ndarray, path, obstacle: Obstacle, index: int, margin: float, caps):
    """Other ways through the crossing at path sample ``index``, the least change first: ``(waypoints, speed
    cap per sample)`` pairs that cross the sweep line at another point (nearest first, out to beyond the end
    of the sweep, ``margin`` past the obstacle's reach), then that reach the crossing later (the stretch
    before it flown slower, down to half the speed)."""
    centre, sweep = obstacle.centre, obstacle.sweep
    here = path.positions[index]
    rel = here[:2] - centre[:2]
    own = float(np.dot(rel, sweep[:2]))
    perpendicular = rel - own * sweep[:2]
    need = obstacle.half_extents[0] + margin
    limit = obstacle.amplitude + need
    t = float(path.times[index])
    window = np.arange(t - 0.3, t + 0.3 + 1e-9, 0.02)
    along = (obstacle.positions(window)[:, :2] - centre[:2]) @ sweep[:2]  # where it is on its line meanwhile
    free = [o for o in np.arange(-limit, limit + 1e-9, 0.25) if np.abs(along - o).min() >= need]
    offsets = sorted(free, key=lambda o: abs(o - own))[:1] + sorted(np.arange(-limit, limit + 1e-9, 0.5).tolist(),
                                                                   key=lambda o: abs(o - own))[:6]
    if caps is None:  # (a new waypoint would shift the samples that earlier slower stretches were set on)
        for o in offsets:
            point = here.copy()
            point[:2] = centre[:2] + o * sweep[:2] + perpendicular
            yield insert_waypoint(waypoints, path.positions, index, point), None
    base = np.full(len(path.speeds), np.inf) if caps is None else caps
    stretch = slice(max(0, index - 3 * SAMPLES_PER_LEG), max(1, index - SAMPLES_PER_LEG // 4))
    slow_time = float(path.times[stretch.stop] - path.times[stretch.start])
    # the first delay after which the crossing point is clear for the whole crossing, as a slower stretch
    delays = np.arange(0.05, obstacle.period + 1e-9, 0.05)
    clear = [d for d in delays if np.abs(((obstacle.positions(window + d)[:, :2] - centre[:2]) @ sweep[:2]) - own).min() >= need]
    factors = ([slow_time / (slow_time + clear[0])] if clear and slow_time > 0 else []) + [0.8, 0.65, 0.5]
    for factor in factors:
        cap = base.copy()
        cap[stretch] = np.minimum(cap[stretch], max(factor, 0.5) * path.speeds[stretch])
        yield waypoints, cap


def time_crossings(waypoints: np.ndarray, path, moving: tuple[Obstacle, ...], margin: float,
                   retime) -> tuple[object, tuple[Obstacle, ...]]:
    """The timed ``path`` through ``waypoints``, changed where its schedule meets a moving obstacle, the
    earliest crossing first: it takes the first of ``_crossing_candidates`` after which no crossing up to
    this one conflicts (``retime(waypoints, cap)`` builds the timed path). Returns the path and the obstacle
    of a crossing no candidate could time, if any (the planner then flies around its whole sweep)."""
    caps = None  # the speed cap per path sample (the slower stretches chosen so far)
    for _ in range(MAX_CROSSINGS * len(moving)):
        found = conflicts(path, moving, margin)
        if not found:
            return path, ()
        t, ob, index = found[0]
        for candidate_waypoints, cap in _crossing_candidates(waypoints, path, ob, index, margin, caps):
            candidate = retime(candidate_waypoints, cap)
            left = conflicts(candidate, moving, margin)
            if not left or left[0][0] > t + 0.5:
                waypoints, path, caps = candidate_waypoints, candidate, cap
                break
        else:
            return path, (ob,)
    found = conflicts(path, moving, margin)
    return path, (found[0][1],) if found else ()


def insert_waypoint(waypoints: np.ndarray, positions: np.ndarray, index: int, point: np.ndarray) -> np.ndarray:
    """``waypoints`` with ``point`` inserted in the leg that the path sample ``positions[index]`` lies on (a
    spline through the waypoints passes each of them: the leg from the last one it reached before ``index``)."""
    reached, i = 0, 0
    for k, w in enumerate(waypoints):  # each waypoint within the next two spline segments (not a lap later)
        j = i + int(np.argmin(np.linalg.norm(positions[i:i + 2 * SAMPLES_PER_LEG] - w, axis=1)))
        if j > index:
            break
        reached, i = k, j
    return np.insert(waypoints, reached + 1, point, axis=0)
