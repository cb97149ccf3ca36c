"""Read an episode written by ``EpisodeRecorder`` back into arrays per topic, and recover cut-short files.

``read_episode(path)`` reads the file sequentially (``mcap.stream_reader.StreamReader`` with CRC checks),
so a file without its footer (the writer was killed before ``close``: power loss, SIGKILL, OOM) is
detected: it raises ``TruncatedEpisodeError`` saying where the file breaks and how many messages before
the break are intact. ``read_episode(path, recover=True)`` returns those messages instead (``complete``
is then False). What survives a hard kill is every chunk that was written whole (the recorder ends a
chunk at least every ``flush_every_s`` of sim time), plus the metadata records written before the break.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from mcap.records import Footer, Message, Metadata, Schema, Channel
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory


class TruncatedEpisodeError(ValueError):
    """An MCAP episode file that ends before its footer (or has a corrupt record); ``partial`` holds what was
    recovered (the dict ``read_episode(..., recover=True)`` returns)."""

    def __init__(self, message: str, partial: dict):
        super().__init__(message)
        self.partial = partial


def _scan(path: Path) -> tuple[list, dict, bool, str, int]:
    """All (schema, channel, message) tuples, metadata by name, whether the footer was reached, the error."""
    messages, metadata = [], {}
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    complete, error, offset = False, "", 0
    with open(path, "rb") as f:
        reader = StreamReader(f, validate_crcs=True, record_size_limit=1 << 30)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None:
                        raise ValueError(f"message on unknown channel {record.channel_id}")
                    messages.append((schemas.get(channel.schema_id), channel, record))
                elif isinstance(record, Metadata):
                    metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Footer):
                    complete = True
            offset = f.tell()
        except Exception as exc:  # EndOfFile, struct.error, zstd errors, CRCValidationError, ...
            error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            offset = f.tell()
    return messages, metadata, complete, error, offset


def _decode(messages: list) -> dict[str, list[tuple[int, Any]]]:
    proto = DecoderFactory()
    decoders: dict[int, Any] = {}
    out: dict[str, list] = defaultdict(list)
    for schema, channel, msg in messages:
        dec = decoders.get(channel.id)
        if dec is None:
            if channel.message_encoding == "json":
                dec = lambda data: json.loads(data)  # noqa: E731
            else:
                dec = proto.decoder_for(channel.message_encoding, schema)
                if dec is None:
                    continue
            decoders[channel.id] = dec
        out[channel.topic].append((msg.log_time, dec(msg.data)))
    return out


def _cloud(msgs) -> dict:
    t, points, labels = [], [], []
    for ns, m in msgs:
        t.append(ns)
        if m.point_stride == 16:
            rec = np.frombuffer(m.data, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("label", "<i4")])
            points.append(np.stack([rec["x"], rec["y"], rec["z"]], axis=1))
            labels.append(rec["label"].astype(np.int64))
        else:
            points.append(np.frombuffer(m.data, dtype="<f4").reshape(-1, 3).copy())
    out = {"t": np.array(t, dtype=np.int64) / 1e9, "points": points}
    if labels:
        out["labels"] = labels
    return out


def _poses(msgs) -> dict:
    pos = [(m.pose.position.x, m.pose.position.y, m.pose.position.z) for _, m in msgs]
    quat = [(m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w) for _, m in msgs]
    return {"t": np.array([ns for ns, _ in msgs], dtype=np.int64) / 1e9,
            "position": np.array(pos, dtype=np.float64).reshape(-1, 3), "orientation": np.array(quat).reshape(-1, 4)}


def _tf(msgs) -> dict:
    by_child = defaultdict(list)
    for ns, m in msgs:
        by_child[m.child_frame_id].append((ns, m))
    out = {}
    for child, items in by_child.items():
        out[child] = {
            "t": np.array([ns for ns, _ in items], dtype=np.int64) / 1e9,
            "parent": items[0][1].parent_frame_id,
            "translation": np.array([(m.translation.x, m.translation.y, m.translation.z) for _, m in items]),
            "rotation": np.array([(m.rotation.x, m.rotation.y, m.rotation.z, m.rotation.w) for _, m in items]),
        }
    return out


def _steps(msgs) -> dict:
    rows = [m for _, m in msgs]
    terms = sorted({k for r in rows for k in r.get("reward_terms", {})})
    return {
        "t": np.array([r["t"] for r in rows], dtype=np.float64),
        "step": np.array([r["step"] for r in rows], dtype=np.int64),
        "action": np.array([r["action"] for r in rows], dtype=np.float32).reshape(len(rows), -1),
        "reward": np.array([r["reward"] for r in rows], dtype=np.float64),
        "reward_terms": {k: np.array([r["reward_terms"].get(k, np.nan) for r in rows]) for k in terms},
        "value": np.array([np.nan if r.get("value") is None else r["value"] for r in rows], dtype=np.float64),
        "next_gate": np.array([r["next_gate"] for r in rows], dtype=np.int64),
        "gates_passed": np.array([r.get("gates_passed", 0) for r in rows], dtype=np.int64),
    }


def _gates(msgs) -> dict:
    """The gate entities' states over time: ``t`` (K,), ``next`` (K,) highlighted gate, ``gates`` (t0 list)."""
    gates, t, nxt = {}, [], []
    for ns, m in msgs:
        for e in m.entities:
            meta = {kv.key: kv.value for kv in e.metadata}
            i = int(meta["index"])
            gates.setdefault(i, {k: float(meta[k]) for k in ("x", "y", "z", "yaw_deg", "size")})
            if meta.get("next") == "1":
                t.append(ns / 1e9)
                nxt.append(i)
    return {"gates": [gates[i] for i in sorted(gates)], "t": np.array(t), "next": np.array(nxt, dtype=np.int64)}


def read_episode(path: str | Path, recover: bool = False) -> dict:
    """An episode file as arrays per topic.

    Out: ``{"metadata": {name: {key: str}}, "config": dict|None, "track": dict|None, "obstacles": [dict]
    (``obstacle_to_dict``; empty without obstacles), "topics": {topic: count},
    "/tf": {child: {t, parent, translation (T,3), rotation (T,4) xyzw}}, "/drone/pose" and "/rival/pose":
    {t (T,), position (T,3), orientation (T,4)}, "/lidar/<name>": {t, points: [ (N_i,3) ], labels: [...]
    (segmented)}, "/gates": {gates: [dict], t, next}, "/rl/step": {t, step, action (T,4), reward,
    reward_terms: {name: (T,)}, value, next_gate, gates_passed}, "/rl/episode": dict, "complete": bool,
    "messages": int, "error": str}``; times in seconds of sim time.
    A file cut short raises ``TruncatedEpisodeError`` unless ``recover=True``.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no episode file {path}")
    raw, metadata, complete, error, offset = _scan(path)
    decoded = _decode(raw)
    out: dict[str, Any] = {"path": str(path), "metadata": metadata, "topics": {k: len(v) for k, v in decoded.items()},
                           "complete": complete and not error, "messages": len(raw), "error": error}
    episode = metadata.get("episode", {})
    out["config"] = json.loads(episode["config"]) if "config" in episode else None
    out["track"] = json.loads(metadata["track"]["json"]) if "track" in metadata else None
    out["obstacles"] = json.loads(metadata["obstacles"]["json"]) if "obstacles" in metadata else []
    for topic, msgs in decoded.items():
        if topic == "/tf":
            out[topic] = _tf(msgs)
        elif topic.endswith("/pose"):
            out[topic] = _poses(msgs)
        elif topic.startswith("/lidar/"):
            out[topic] = _cloud(msgs)
        elif topic == "/gates":
            out[topic] = _gates(msgs)
        elif topic == "/rl/step":
            out[topic] = _steps(msgs)
        elif topic == "/rl/episode":
            out[topic] = msgs[-1][1]
    if out["track"] is None and "/gates" in out:
        gates = out["/gates"]["gates"]
        g0 = gates[0] if gates else {"x": 0.0, "y": 0.0, "z": 0.0}
        out["track"] = {"name": path.stem, "start": {"x": g0["x"], "y": g0["y"], "z": g0["z"], "yaw_deg": 0.0}, "gates": gates}
    if not out["complete"] and not recover:
        size = path.stat().st_size
        why = error or "no footer"
        raise TruncatedEpisodeError(
            f"{path}: MCAP episode file is cut short or damaged near byte {offset} of {size} ({why}); the writer "
            f"did not close it (hard kill?). {len(raw)} messages before the break are intact "
            f"({', '.join(f'{k}: {v}' for k, v in out['topics'].items()) or 'none'}); "
            f"read_episode(path, recover=True) returns them.",
            out,
        )
    return out
