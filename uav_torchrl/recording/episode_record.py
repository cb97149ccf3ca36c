"""Glue between the env layers and ``EpisodeRecorder``: a Gymnasium step, a TorchRL rollout, the git commit.

``record_gym_step(rec, env, info)`` logs one ``GateRaceEnv`` step from its ``info`` (``run_episode``
adds ``obs`` and ``action``); ``record_rollout(rec, td, quats)`` logs a finished TorchRL rollout, whose
point-cloud transforms' keys (``points_ds``/``mask_ds``, ``points_dn``, ``labels``) become the extra
``/lidar/*`` topics when present. ``git_commit()`` reads ``.git`` without running git.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .mcap_writer import EpisodeRecorder


def git_commit(start: Path | None = None) -> str:
    """The checked-out commit of the repository holding ``start`` (this package by default), or ``""``."""
    here = Path(start or __file__).resolve()
    for d in [here, *here.parents]:
        git = d / ".git"
        if git.is_dir():
            try:
                head = (git / "HEAD").read_text().strip()
                if not head.startswith("ref: "):
                    return head
                ref = head[5:]
                if (git / ref).exists():
                    return (git / ref).read_text().strip()
                packed = git / "packed-refs"
                for line in packed.read_text().splitlines() if packed.exists() else []:
                    if line.endswith(" " + ref):
                        return line.split()[0]
            except OSError:
                return ""
            return ""
    return ""


def _states(env) -> tuple[Any, Any]:
    rival = env.rival_state()
    return env.agent_state().quat, None if rival is None else rival.quat


def record_gym_step(rec: EpisodeRecorder, env, info: dict, value: float | None = None) -> None:
    """Log one ``GateRaceEnv`` step: poses from ``env.agent_state()``/``rival_state()``, the scan from ``info["obs"]`` (hits only)."""
    quat, rival_quat = _states(env.unwrapped)
    clouds = {}
    obs = info.get("obs")
    if obs is not None:
        lidar = obs["lidar"]
        mask = lidar["mask"]
        clouds["raw"] = lidar["points"][mask.view(bool) if mask.dtype == np.int8 else mask.astype(bool)]
    rec.log_step(
        info["sim_time_s"], info["position"], quat, info.get("action", np.zeros(4)), info["reward_terms"],
        info["next_gate"], info["gates_passed"], rival_position=info.get("rival_position"),
        rival_orientation=rival_quat, clouds=clouds, value=value,
    )


def _get(td, key):
    return td.get(key).numpy() if key in td.keys(include_nested=True) else None


def rollout_clouds(nxt) -> list[dict]:
    """The ``/lidar/*`` clouds of each step of a TorchRL rollout's ``td["next"]`` (time first): hits only."""
    pts, mask = _get(nxt, ("lidar", "points")), _get(nxt, ("lidar", "mask"))
    ds, mask_ds = _get(nxt, ("lidar", "points_ds")), _get(nxt, ("lidar", "mask_ds"))
    dn, labels = _get(nxt, ("lidar", "points_dn")), _get(nxt, ("lidar", "labels"))
    out = []
    for i in range(nxt.shape[0]):
        clouds = {}
        if pts is not None and mask is not None:
            clouds["raw"] = pts[i][mask[i].astype(bool)]
        if mask_ds is not None:
            keep = mask_ds[i].astype(bool)
            if ds is not None:
                clouds["downsampled"] = ds[i][keep]
            if dn is not None:
                clouds["denoised"] = dn[i][keep]
            if labels is not None:
                base = dn if dn is not None else ds
                clouds["segmented"] = (base[i][keep], labels[i][keep])
        out.append(clouds)
    return out


def record_rollout(rec: EpisodeRecorder, td, quats: list, rival_quats: list | None = None) -> None:
    """Log a TorchRL rollout ``td`` (time first); ``quats[i]`` the agent's xyzw orientation after step i."""
    nxt = td["next"]
    race = {k: v.numpy() for k, v in nxt["race"].items()}
    terms = {k: v.numpy() for k, v in nxt["reward_terms"].items()} if "reward_terms" in nxt.keys() else {}
    actions = td["action"].numpy()
    values = td["state_value"].reshape(-1).numpy() if "state_value" in td.keys() else None
    clouds = rollout_clouds(nxt)
    for i in range(td.shape[0]):
        rec.log_step(
            float(race["sim_time_s"][i]), race["position"][i], quats[min(i, len(quats) - 1)], actions[i],
            {k: v[i] for k, v in terms.items()}, int(race["next_gate"][i]), int(race["gates_passed"][i]),
            rival_position=race["rival_position"][i], rival_orientation=rival_quats[i] if rival_quats else None,
            clouds=clouds[i], value=None if values is None else float(values[i]),
        )


def episode_summary(result) -> dict:
    """The ``/rl/episode`` summary of an ``EpisodeResult``."""
    keys = ("seed", "steps", "sim_time_s", "episode_return", "gates_passed", "completed", "crashed", "crash_cause",
            "lost", "truncated", "lap_time_s", "rival_lap_time_s")
    out = {k: getattr(result, k) for k in keys}
    out["return"] = out.pop("episode_return")
    return out
