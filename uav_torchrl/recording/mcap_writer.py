"""Record one episode into one MCAP file with Foxglove's schemas (the Foxglove app shows it without set-up).

Topics (log time = sim time in nanoseconds):

======================  ==========================  ====================================================
topic                   schema                      content
======================  ==========================  ====================================================
``/tf``                 foxglove.FrameTransform     world -> drone, world -> rival (two messages a step)
``/drone/pose``         foxglove.PoseInFrame        agent pose in ``world``
``/rival/pose``         foxglove.PoseInFrame        rival pose in ``world`` (when there is a rival)
``/lidar/raw``          foxglove.PointCloud         hit points, body frame ``drone``, x y z float32
``/lidar/downsampled``  foxglove.PointCloud         when given (transform pipeline present)
``/lidar/denoised``     foxglove.PointCloud         when given
``/lidar/segmented``    foxglove.PointCloud         x y z float32 + ``label`` int32 (0 bg, 1 gate, 2 drone)
``/gates``              foxglove.SceneUpdate        4 cube bars per gate at t0; the next gate re-coloured
``/obstacles``          foxglove.SceneUpdate        the episode's obstacles at t0 (a cube, cylinder or sphere
                                                    each); a moving one again at every step
``/rl/step``            JSON                        step, action, reward terms, value, next gate
``/rl/episode``         JSON                        summary at close (return, gates, lap time, crash cause)
======================  ==========================  ====================================================

MCAP metadata records: ``episode`` (seed, checkpoint, git commit, config JSON, ...), ``track`` (the track
as JSON, so a replay can rebuild it), ``obstacles`` (the layout as JSON, when the episode has obstacles) and,
at close, ``summary``.

Files are written to ``<path>.part`` and renamed to ``<path>`` by ``close``; an existing ``<path>`` is
never overwritten (``FileExistsError``). While a recorder is open, SIGINT and SIGTERM close every open
recorder validly (its summary gets ``"interrupted": "SIGINT"``), then the signal goes on to the handler
that was there before (KeyboardInterrupt for SIGINT, termination for SIGTERM). A hard kill leaves the
``.part`` file, which ``read_episode`` detects and recovers up to the last complete chunk.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Mapping

import foxglove
import numpy as np
from foxglove import Channel, Context
from foxglove import messages as fm
from foxglove.channels import FrameTransformChannel, PointCloudChannel, PoseInFrameChannel, SceneUpdateChannel
from foxglove.mcap import MCAPCompression, MCAPWriteOptions

from ..signals import close_on_signals, release_signals
from ..sim.obstacles import obstacle_to_dict

CLOUD_TOPICS = ("raw", "downsampled", "denoised", "segmented")
GATE_COLOUR = (0.83, 0.33, 0.0, 0.9)
NEXT_GATE_COLOUR = (0.1, 0.85, 0.2, 1.0)
_F32, _I32 = fm.PackedElementFieldNumericType.Float32, fm.PackedElementFieldNumericType.Int32
XYZ_FIELDS = [fm.PackedElementField(name=n, offset=4 * i, type=_F32) for i, n in enumerate("xyz")]
XYZL_FIELDS = XYZ_FIELDS + [fm.PackedElementField(name="label", offset=12, type=_I32)]
_XYZL = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("label", "<i4")])
IDENTITY = fm.Pose(position=fm.Vector3(x=0.0, y=0.0, z=0.0), orientation=fm.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))

STEP_SCHEMA = {
    "title": "uav_torchrl.RlStep",
    "type": "object",
    "properties": {
        "step": {"type": "integer"}, "t": {"type": "number"}, "action": {"type": "array", "items": {"type": "number"}},
        "reward": {"type": "number"}, "reward_terms": {"type": "object"}, "value": {"type": ["number", "null"]},
        "next_gate": {"type": "integer"}, "gates_passed": {"type": "integer"},
    },
}
EPISODE_SCHEMA = {"title": "uav_torchrl.RlEpisode", "type": "object"}
_ENCODE = json.JSONEncoder(separators=(",", ":"), check_circular=False, allow_nan=True).encode


def _ns(t_s: float) -> int:
    return int(round(float(t_s) * 1e9))


def _stamp(ns: int) -> fm.Timestamp:
    return fm.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _floats(v) -> list:
    return v.tolist() if isinstance(v, np.ndarray) else [float(a) for a in v]


def _quat(q) -> fm.Quaternion:
    x, y, z, w = _floats(q)
    return fm.Quaternion(x=x, y=y, z=z, w=w)


def _vec(p) -> fm.Vector3:
    x, y, z = _floats(p)
    return fm.Vector3(x=x, y=y, z=z)


def _jsonable(obj: Any) -> Any:
    """Numbers, arrays and NaN turned into plain JSON (NaN -> null)."""
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.generic,)):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    return str(obj)


def _yaw_quat(yaw_deg: float) -> fm.Quaternion:
    h = math.radians(yaw_deg) / 2
    return fm.Quaternion(x=0.0, y=0.0, z=math.sin(h), w=math.cos(h))


def gate_entity(index: int, gate, bar_width: float, highlighted: bool, t_ns: int = 0) -> fm.SceneEntity:
    """A SceneEntity ``gate_<index>`` in ``world``: the 4 bars of the frame as cubes (gate-local x = flight
    direction); the gate's own numbers are in the entity metadata so a reader can rebuild the track."""
    s, w = float(gate.size), float(bar_width)
    off = (s + w) / 2
    r, g, b, a = NEXT_GATE_COLOUR if highlighted else GATE_COLOUR
    colour = fm.Color(r=r, g=g, b=b, a=a)
    bars = [((0, 0, off), (w, s + 2 * w, w)), ((0, 0, -off), (w, s + 2 * w, w)), ((0, off, 0), (w, w, s)), ((0, -off, 0), (w, w, s))]
    rot, q = _rot(gate.yaw_deg), _yaw_quat(gate.yaw_deg)
    cubes = [fm.CubePrimitive(pose=fm.Pose(position=_vec(gate.centre + rot @ np.array(p, dtype=float)), orientation=q),
                              size=_vec(sz), color=colour) for p, sz in bars]
    meta = {"x": gate.x, "y": gate.y, "z": gate.z, "yaw_deg": gate.yaw_deg, "size": gate.size}
    kv = [fm.KeyValuePair(key="index", value=str(index)), fm.KeyValuePair(key="next", value=str(int(highlighted)))]
    kv += [fm.KeyValuePair(key=k, value=repr(float(v))) for k, v in meta.items()]
    return fm.SceneEntity(timestamp=_stamp(t_ns), frame_id="world", id=f"gate_{index}", metadata=kv, cubes=cubes)


OBSTACLE_COLOUR = (0.45, 0.45, 0.5, 0.9)


def obstacle_entity(index: int, obstacle, t_s: float = 0.0) -> fm.SceneEntity:
    """A SceneEntity ``obstacle_<index>`` in ``world`` where ``obstacle`` is at sim time ``t_s``."""
    r, g, b, a = OBSTACLE_COLOUR
    colour = fm.Color(r=r, g=g, b=b, a=a)
    pose = fm.Pose(position=_vec(obstacle.position(t_s)), orientation=_yaw_quat(math.degrees(obstacle.yaw)))
    size = _vec(2 * np.asarray(obstacle.half_extents, float))
    shapes: dict[str, list] = {"cubes": [], "cylinders": [], "spheres": []}
    kind = {"pillar": "cylinders", "sphere": "spheres"}.get(obstacle.shape, "cubes")
    primitive = {"cubes": fm.CubePrimitive, "cylinders": fm.CylinderPrimitive, "spheres": fm.SpherePrimitive}[kind]
    if kind == "cylinders":
        shapes[kind].append(primitive(pose=pose, size=size, bottom_scale=1.0, top_scale=1.0, color=colour))
    else:
        shapes[kind].append(primitive(pose=pose, size=size, color=colour))
    return fm.SceneEntity(timestamp=_stamp(_ns(t_s)), frame_id="world", id=f"obstacle_{index}", **shapes)


def _rot(yaw_deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def track_to_dict(track) -> dict:
    """A ``Track`` as the track mapping of docs/interfaces.md (``track_from_dict`` reads it back)."""
    x, y, z, yaw = track.start
    gates = [{"x": g.x, "y": g.y, "z": g.z, "yaw_deg": g.yaw_deg, "size": g.size} for g in track.gates]
    return {"name": track.name, "start": {"x": x, "y": y, "z": z, "yaw_deg": yaw}, "gates": gates}


class EpisodeRecorder:
    """Writes one episode to ``path`` (an ``.mcap`` that must not exist yet; written as ``<path>.part``).

    In: ``metadata`` (any JSON-able mapping: seed, checkpoint, config, git commit...), optionally the
    ``track`` (a ``Track``; its gates go to ``/gates`` at t0 and to the ``track`` metadata record) and the
    gate ``bar_width``. Then ``log_step(...)`` once per env step and ``close(summary)``, or use it as a
    context manager (``close`` is called on exit; the summary then is ``self.summary``).
    Out: the finished file at ``path`` (``close`` returns it).
    ``flush_every_s``: sim seconds between forced chunk ends, bounding what a hard kill can lose.
    """

    def __init__(self, path: str | Path, metadata: Mapping[str, Any] | None = None, track=None,
                 bar_width: float = 0.15, flush_every_s: float = 5.0, chunk_size: int = 1 << 20,
                 compression: str | None = "lz4", compression_level: int = 1, compression_threads: int | None = 0):
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"{self.path} exists; recorded episodes are never overwritten")
        self.part = self.path.with_name(self.path.name + ".part")
        if self.part.exists():
            raise FileExistsError(f"{self.part} exists: a recording cut short by a hard kill (read_episode(path, "
                                  "recover=True) reads what is intact); move or delete it first")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.summary: dict = {}
        self.steps = 0
        self.closed = False
        self._track, self._bar_width, self._next_gate = None, float(bar_width), None
        self._flush_ns, self._last_flush, self._last_ns = _ns(flush_every_s), 0, 0
        self._ctx = Context()
        codec = {"zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4, None: None}[compression]
        options = MCAPWriteOptions(chunk_size=chunk_size, compression=codec, compression_level=compression_level,
                                   compression_threads=compression_threads)
        self._writer = foxglove.open_mcap(self.part, allow_overwrite=False, context=self._ctx, writer_options=options)
        ctx = self._ctx
        self._tf = FrameTransformChannel("/tf", context=ctx)
        self._pose = {"drone": PoseInFrameChannel("/drone/pose", context=ctx)}
        self._clouds: dict[str, PointCloudChannel] = {}
        self._gates = SceneUpdateChannel("/gates", context=ctx)
        self._obstacle_channel = SceneUpdateChannel("/obstacles", context=ctx)
        self.obstacles: tuple | None = None
        self._moving: list[tuple[int, object]] = []
        self._step = Channel("/rl/step", schema=STEP_SCHEMA, context=ctx)
        self._episode = Channel("/rl/episode", schema=EPISODE_SCHEMA, context=ctx)
        meta = {k: (v if isinstance(v, str) else json.dumps(_jsonable(v))) for k, v in (metadata or {}).items()}
        self._writer.write_metadata("episode", meta)
        self.track = None
        if track is not None:
            self.set_track(track, bar_width)
        close_on_signals(self)

    def set_track(self, track, bar_width: float | None = None) -> None:
        """Log the static gates (once, at t0) and the ``track`` metadata; for tracks known only after reset."""
        if self.track is not None:
            return
        self.track, self._track = track, track
        self._bar_width = self._bar_width if bar_width is None else float(bar_width)
        self._writer.write_metadata("track", {"json": json.dumps(track_to_dict(track)), "bar_width": repr(self._bar_width)})
        ents = [gate_entity(i, g, self._bar_width, False) for i, g in enumerate(track.gates)]
        self._gates.log(fm.SceneUpdate(entities=ents), log_time=0)

    def set_obstacles(self, layout) -> None:
        """Log the episode's obstacles (``sim/obstacles.py``; once, at t0) and the ``obstacles`` metadata."""
        if self.obstacles is not None or not layout:
            return
        self.obstacles = tuple(layout)
        self._writer.write_metadata("obstacles", {"json": json.dumps([obstacle_to_dict(ob) for ob in layout])})
        self._obstacle_channel.log(fm.SceneUpdate(entities=[obstacle_entity(i, ob) for i, ob in enumerate(layout)]),
                                   log_time=0)
        self._moving = [(i, ob) for i, ob in enumerate(layout) if ob.moves]

    # ---- per step ----------------------------------------------------------------------------------
    def _cloud(self, name: str, points: np.ndarray, labels: np.ndarray | None, ns: int, stamp) -> None:
        channel = self._clouds.get(name)
        if channel is None:
            channel = self._clouds[name] = PointCloudChannel(f"/lidar/{name}", context=self._ctx)
        pts = np.ascontiguousarray(points, dtype="<f4").reshape(-1, 3)
        if labels is None:
            data, stride, fields = pts.tobytes(), 12, XYZ_FIELDS
        else:
            rec = np.empty(len(pts), dtype=_XYZL)
            rec["x"], rec["y"], rec["z"], rec["label"] = pts[:, 0], pts[:, 1], pts[:, 2], labels
            data, stride, fields = rec.tobytes(), 16, XYZL_FIELDS
        channel.log(fm.PointCloud(timestamp=stamp, frame_id="drone", pose=IDENTITY, point_stride=stride,
                                  fields=fields, data=data), log_time=ns)

    def _body(self, name: str, position, orientation, ns: int, stamp) -> None:
        t, q = _vec(position), _quat(orientation)
        self._tf.log(fm.FrameTransform(timestamp=stamp, parent_frame_id="world", child_frame_id=name, translation=t, rotation=q), log_time=ns)
        channel = self._pose.get(name)
        if channel is None:
            channel = self._pose[name] = PoseInFrameChannel(f"/{name}/pose", context=self._ctx)
        channel.log(fm.PoseInFrame(timestamp=stamp, frame_id="world", pose=fm.Pose(position=t, orientation=q)), log_time=ns)

    def log_step(self, t_s: float, position, orientation, action, reward_terms: Mapping[str, float], next_gate: int,
                 gates_passed: int = 0, rival_position=None, rival_orientation=None,
                 clouds: Mapping[str, Any] | None = None, value: float | None = None, step: int | None = None) -> None:
        """One env step at sim time ``t_s`` (s). ``position`` (3,) world m, ``orientation`` (4,) xyzw quaternion;
        ``clouds``: name (one of ``CLOUD_TOPICS``) -> (N, 3) body-frame points of the hits, or a pair
        ``(points, labels)`` for ``segmented``; ``value``: the critic's estimate, if any."""
        if self.closed:
            raise RuntimeError(f"EpisodeRecorder for {self.path} is closed")
        ns = _ns(t_s)
        stamp = _stamp(ns)
        self._body("drone", position, orientation, ns, stamp)
        if rival_position is not None and all(map(math.isfinite, _floats(rival_position))):
            self._body("rival", rival_position, rival_orientation if rival_orientation is not None else (0, 0, 0, 1), ns, stamp)
        for name, cloud in (clouds or {}).items():
            if name not in CLOUD_TOPICS:
                raise ValueError(f"unknown cloud {name!r}; expected one of {CLOUD_TOPICS}")
            points, labels = cloud if isinstance(cloud, tuple) else (cloud, None)
            self._cloud(name, points, labels, ns, stamp)
        if self._moving:
            self._obstacle_channel.log(fm.SceneUpdate(entities=[obstacle_entity(i, ob, t_s) for i, ob in self._moving]),
                                       log_time=ns)
        if self._track is not None and next_gate != self._next_gate:
            changed = {next_gate} | ({self._next_gate} if self._next_gate is not None else set())
            gates = self._track.gates
            ents = [gate_entity(i, gates[i], self._bar_width, i == next_gate, ns) for i in sorted(changed) if 0 <= i < len(gates)]
            self._gates.log(fm.SceneUpdate(entities=ents), log_time=ns)
            self._next_gate = next_gate
        terms = {k: float(v) for k, v in reward_terms.items()}
        msg = {"step": self.steps if step is None else int(step), "t": float(t_s),
               "action": _floats(np.asarray(action, dtype=np.float64).ravel()), "reward": sum(terms.values()),
               "reward_terms": terms, "value": None if value is None else float(value),
               "next_gate": int(next_gate), "gates_passed": int(gates_passed)}
        self._step.base.log(_ENCODE(msg).encode(), ns)  # Channel.log without its type checks
        self._last_ns = ns
        self.steps += 1
        if ns - self._last_flush >= self._flush_ns:
            self._writer.flush()
            self._last_flush = ns

    # ---- end ---------------------------------------------------------------------------------------
    def close(self, summary: Mapping[str, Any] | None = None) -> Path:
        """Log ``summary`` on ``/rl/episode`` (and as the ``summary`` metadata), finish the file, rename it."""
        if self.closed:
            return self.path
        self.closed = True
        if summary is not None:
            self.summary = {**self.summary, **summary}
        summary = _jsonable({"steps": self.steps, **self.summary})
        try:
            self._episode.log(summary, log_time=self._last_ns)
            self._writer.write_metadata("summary", {"json": json.dumps(summary)})
        finally:
            self._writer.close()
            release_signals(self)
        if self.path.exists():  # appeared meanwhile: keep both, never overwrite
            raise FileExistsError(f"{self.path} appeared while recording; the episode is in {self.part}")
        os.replace(self.part, self.path)
        return self.path

    def __enter__(self) -> "EpisodeRecorder":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None and not self.closed:
            self.summary.setdefault("interrupted", exc_type.__name__)
        self.close()
