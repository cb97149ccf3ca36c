"""The I/O contract of an exported policy (``contract.json``): what goes in, in which frame and order, and what
the action means, so that the program runs on a drone's computer without this package."""

from __future__ import annotations

import hashlib
import platform
from datetime import date
from pathlib import Path

import numpy as np
import torch

from ..envs.config import EnvParams
from ..params import build
from ..sim.lidar import LidarParams, ray_directions

FORMAT = "uav-torchrl-exported-policy/1"


def state_layout(observed_gates: int, frame: str) -> list[str]:
    """One name per entry of the state vector (``envs/observation.py``)."""
    attitude = "body_z_axis" if frame == "heading" else "gravity_direction"
    names = [f"velocity_{a}" for a in "xyz"] + [f"{attitude}_{a}" for a in "xyz"]
    names += [f"body_rate_{a}" for a in "xyz"] + [f"last_action_{i}" for i in range(4)]
    for g in range(observed_gates):
        names += [f"gate{g}_centre_{a}" for a in "xyz"] + [f"gate{g}_direction_{a}" for a in "xyz"]
    return names


def file_sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def build_contract(checkpoint: str | Path, train_config: dict, uses_lidar: bool, files: dict, check: dict,
                   commit: str) -> dict:
    """The contract of a program exported from ``checkpoint`` (trained with ``train_config``)."""
    env = build(EnvParams, train_config.get("env", {}), "env")
    lidar = build(LidarParams, train_config.get("lidar", {}), "lidar")
    names = state_layout(env.observed_gates, env.state_frame)
    frame = ("body frame (x forward, y left, z up), origin at the drone's centre" if env.state_frame == "body"
             else "heading frame (the world frame turned by the yaw alone; z up)")
    inputs = [{"name": "state", "shape": [len(names)], "dtype": "float32", "frame": frame, "layout": names,
               "units": "m, m/s, rad/s; directions are unit vectors; last_action is the previous output"}]
    if uses_lidar:
        inputs = [
            {"name": "points", "shape": [lidar.num_rays, 3], "dtype": "float32",
             "meaning": "one scan's returns in the body frame (x forward, y left, z up), metres from the drone's "
                        "centre, in ray order; zeros where a ray returned nothing"},
            {"name": "mask", "shape": [lidar.num_rays], "dtype": "bool", "meaning": "the ray returned something"},
        ] + inputs
    return {
        "format": FORMAT,
        "created": date.today().isoformat(),
        "git_commit": commit,
        "checkpoint": {"name": Path(checkpoint).name, "sha256": file_sha256(checkpoint)},
        "torch": torch.__version__,
        "machine": platform.machine(),
        "inputs": inputs,
        "outputs": [{"name": "action", "shape": [4], "dtype": "float32", "range": [-1.0, 1.0]}],
        "action": {
            "layout": ["velocity_x", "velocity_y", "velocity_z", "yaw_rate"],
            "velocity": f"action[:3] * {env.action.max_speed} m/s in the heading frame (world frame turned by the yaw), "
                        f"its norm clipped to {env.action.max_speed} m/s: the setpoint of the velocity controller",
            "yaw_rate": f"action[3] * {env.action.max_yaw_rate} rad/s",
            "max_speed_m_s": env.action.max_speed,
            "max_yaw_rate_rad_s": env.action.max_yaw_rate,
        },
        "control_hz": env.world.control_hz,
        "lidar": {
            "channels": lidar.channels, "rays_per_channel": lidar.rays_per_channel,
            "vertical_fov_deg": list(lidar.vertical_fov_deg), "horizontal_fov_deg": lidar.horizontal_fov_deg,
            "range_m": [lidar.range_min, lidar.range_max],
            "ray_order": "channel-major: elevation from low to high, then azimuth from right (-y) to left (+y)",
            "directions": np.round(ray_directions(lidar), 7).tolist(),
        } if uses_lidar else None,
        "files": files,
        "check": check,
    }
