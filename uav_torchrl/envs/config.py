"""Parameters of the gate-race task (``conf/env/race.yaml``) and how a track is chosen."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ..sim.controller import ControllerGains
from ..sim.quadrotor import QuadrotorParams
from ..sim.track import Track, TrackError, load_track, random_track, track_from_dict
from ..sim.world_params import WorldParams
from .observation import STATE_FRAMES

SPAWNS = ("start", "random_segment", "mixed")
CONF_DIR = Path(__file__).resolve().parents[1] / "conf"


@dataclass
class ActionParams:
    """Scaling of the normalised action [-1, 1]^4: velocity (heading frame) and yaw rate."""

    max_speed: float = 15.0  # m/s for |(vx, vy, vz)| = 1; the commanded speed is clipped to this norm
    max_yaw_rate: float = 3.0  # rad/s

    def __post_init__(self) -> None:
        if self.max_speed <= 0 or self.max_yaw_rate <= 0:
            raise ValueError(f"env.action.max_speed and max_yaw_rate must be > 0, got {self.max_speed}, {self.max_yaw_rate}")


@dataclass
class JitterParams:
    """Uniform random displacement: +-position_m in x and y, +-yaw_deg."""

    position_m: float = 0.0
    yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        if self.position_m < 0 or self.yaw_deg < 0:
            raise ValueError(f"jitter must be >= 0, got position_m={self.position_m}, yaw_deg={self.yaw_deg}")


@dataclass
class EnvParams:
    """Everything about the task except the track, LiDAR, rival and reward weights (own config groups)."""

    world: WorldParams = field(default_factory=WorldParams)
    drone: QuadrotorParams = field(default_factory=QuadrotorParams)
    controller: ControllerGains = field(default_factory=ControllerGains)
    action: ActionParams = field(default_factory=ActionParams)
    laps: int = 1  # the episode terminates after this many laps
    max_distance: float = 30.0  # m: farther than this from the next gate terminates ("lost")
    time_limit_s: float = 300.0  # the seed paper's timer (truncation)
    max_steps: Optional[int] = None  # truncation; default time_limit_s * control_hz
    spawn: str = "start"  # "start" (the paper), "random_segment", or "mixed" (each with probability 1/2)
    start_jitter: JitterParams = field(default_factory=JitterParams)
    gate_jitter: JitterParams = field(default_factory=JitterParams)
    # each episode's gate openings are scaled by one of these, drawn uniformly (easier gates for learning
    # from scratch); a single value draws nothing
    gate_scales: tuple[float, ...] = (1.0,)
    observed_gates: int = 2  # next gates in the state vector
    state_frame: str = "body"  # "body" or "heading": the frame of the state vector (envs/observation.py)
    track_file: Optional[str] = None  # a track YAML that replaces the `track` group

    def __post_init__(self) -> None:
        if self.spawn not in SPAWNS:
            raise ValueError(f"env.spawn must be one of {SPAWNS}, got {self.spawn!r}")
        scales = list(self.gate_scales)
        if not scales or not all(math.isfinite(k) and 0.5 <= k <= 4.0 for k in scales):
            raise ValueError(f"env.gate_scales must be a non-empty list of numbers in [0.5, 4], got {scales}")
        self.gate_scales = tuple(float(k) for k in scales)
        if self.state_frame not in STATE_FRAMES:
            raise ValueError(f"env.state_frame must be one of {STATE_FRAMES}, got {self.state_frame!r}")
        if self.laps < 1 or self.observed_gates < 1:
            raise ValueError(f"env.laps and env.observed_gates must be >= 1, got {self.laps}, {self.observed_gates}")
        if self.max_distance <= 0 or self.time_limit_s <= 0:
            raise ValueError(f"env.max_distance and env.time_limit_s must be > 0, got {self.max_distance}, {self.time_limit_s}")
        if self.max_steps is not None and self.max_steps < 1:
            raise ValueError(f"env.max_steps must be >= 1 or null, got {self.max_steps}")

    @property
    def step_limit(self) -> int:
        by_time = int(round(self.time_limit_s * self.world.control_hz))
        return by_time if self.max_steps is None else min(self.max_steps, by_time)


class TrackSource:
    """Where episodes get their track: a fixed track, or a seeded generator (``generator:`` key).

    ``spec`` is a ``Track``, a track name under ``conf/track/``, a path to a YAML file, or a mapping
    (the schema of docs/interfaces.md, or ``{name: random, generator: {per_episode: bool, n_gates: int, ...}}``).
    """

    def __init__(self, spec: Any, track_file: str | None = None):
        self.generator: dict | None = None
        self.fixed: Track | None = None
        if track_file:
            self.fixed = load_track(track_file)
            return
        if isinstance(spec, Track):
            self.fixed = spec
            return
        if isinstance(spec, (str, Path)):
            path = Path(spec)
            if not path.suffix:
                path = CONF_DIR / "track" / f"{spec}.yaml"
                if not path.is_file():
                    names = sorted(p.stem for p in (CONF_DIR / "track").glob("*.yaml"))
                    raise TrackError(f"unknown track {str(spec)!r}; available: {names}, or a path to a .yaml file")
            import yaml

            spec = yaml.safe_load(path.read_text())
        if hasattr(spec, "items") and not isinstance(spec, dict):
            spec = {k: v for k, v in spec.items()}
        if isinstance(spec, dict) and "generator" in spec:
            gen = dict(spec["generator"] or {})
            self.generator = gen
            self._rng = np.random.default_rng(gen.get("seed"))
            self.fixed = None if gen.get("per_episode", True) else self._generate(self._rng)
            return
        self.fixed = track_from_dict(spec)

    def _generate(self, rng: np.random.Generator) -> Track:
        # the generator's ranges (radius_range, n_gates: [low, high], ...) as tuples, whatever the config gave
        gen = {k: tuple(v) if isinstance(v, Sequence) and not isinstance(v, str) else v
               for k, v in self.generator.items() if k not in ("seed", "per_episode")}
        return random_track(rng, **gen)

    def track(self, rng: np.random.Generator) -> Track:
        """The track of the next episode (a new one per episode for a per-episode generator)."""
        if self.fixed is not None:
            return self.fixed
        seed = self.generator.get("seed")
        return self._generate(rng if seed is None else self._rng)
