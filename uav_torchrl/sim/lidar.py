"""Ray-cast LiDAR: the scan pattern, its rate, its noise parameters and the truth labels.

``RaceWorld.cast`` traces the pattern of every env's agent with PyBullet's ``rayTestBatch``. A scan is a
fixed pattern of ``channels x rays_per_channel`` unit directions in the body frame, cast ``rate_hz`` times a second (by
default at every control step; a slower LiDAR holds its last scan in between, as a real one does). Rays start at
``range_min`` (outside the drone's own body, so no self-hits) and end at ``range_max``. Out:

- ``points`` (R, 3) float32 body-frame points with noise, zeros where there is no return;
- ``mask`` (R,) bool, the ray returned something;
- ``truth_points`` (R, 3) the noise-free hit points (zeros for misses) and ``truth_labels`` (R,) int64
  from the body each ray hit: 0 background, 1 gate, 2 drone, 3 obstacle (``sim/obstacles.py``), -1 no hit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

LABEL_NONE, LABEL_BACKGROUND, LABEL_GATE, LABEL_DRONE, LABEL_OBSTACLE = -1, 0, 1, 2, 3


@dataclass
class LidarNoiseParams:
    """Range noise (Gaussian, m), dropout (a return lost) and spurious returns (a range in front of the hit, or a
    return on a ray that missed), the law of ``transforms.lidar_range_noise`` (applied in ``envs/lidar_scan.py``)."""

    enabled: bool = True
    range_sigma: float = 0.03
    dropout: float = 0.01
    spurious: float = 0.002

    def __post_init__(self) -> None:
        if not self.range_sigma >= 0 or self.range_sigma == float("inf"):
            raise ValueError(f"lidar.noise.range_sigma must be a finite number >= 0, got {self.range_sigma}")
        for name in ("dropout", "spurious"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"lidar.noise.{name} must be a probability in [0, 1], got {getattr(self, name)}")


@dataclass
class LidarParams:
    """Scan pattern (a forward-facing VLP-16-like pattern by default: 16 x 48 = 768 rays over 90 deg)."""

    channels: int = 16
    rays_per_channel: int = 48
    vertical_fov_deg: tuple[float, float] = (-15.0, 15.0)
    horizontal_fov_deg: float = 90.0  # centred on body +x
    range_min: float = 0.3
    range_max: float = 40.0
    rate_hz: Optional[float] = None  # scans per second; None: one per control step (env.world.control_hz)
    noise: LidarNoiseParams = field(default_factory=LidarNoiseParams)

    def __post_init__(self) -> None:
        if self.channels < 1 or self.rays_per_channel < 1:
            raise ValueError(f"lidar needs >= 1 channel and ray per channel, got {self.channels} x {self.rays_per_channel}")
        if not 0 < self.range_min < self.range_max:
            raise ValueError(f"lidar ranges need 0 < range_min < range_max, got {self.range_min}, {self.range_max}")
        if not 0 < self.horizontal_fov_deg <= 360:
            raise ValueError(f"lidar.horizontal_fov_deg must be in (0, 360], got {self.horizontal_fov_deg}")
        lo, hi = self.vertical_fov_deg
        if not -90 <= lo <= hi <= 90:
            raise ValueError(f"lidar.vertical_fov_deg must satisfy -90 <= low <= high <= 90, got {self.vertical_fov_deg}")
        if self.rate_hz is not None and (isinstance(self.rate_hz, bool) or not 0 < self.rate_hz < float("inf")):
            raise ValueError(f"lidar.rate_hz must be null (one scan per control step) or a positive number, got {self.rate_hz!r}")

    def steps_per_scan(self, control_hz: int) -> int:
        """Control steps per scan at ``control_hz``: ``rate_hz`` must divide the control rate."""
        if self.rate_hz is None:
            return 1
        steps = control_hz / self.rate_hz
        if steps < 1 or abs(steps - round(steps)) > 1e-9:
            valid = [control_hz // k for k in range(1, control_hz + 1) if control_hz % k == 0]
            raise ValueError(f"lidar.rate_hz={self.rate_hz} must divide env.world.control_hz={control_hz}: "
                             f"valid rates {valid} (or null: one scan per control step)")
        return int(round(steps))

    @property
    def num_rays(self) -> int:
        return self.channels * self.rays_per_channel


def ray_directions(params: LidarParams) -> np.ndarray:
    """(R, 3) unit ray directions in the body frame, channel-major (elevation, then azimuth)."""
    lo, hi = np.radians(params.vertical_fov_deg)
    elev = np.linspace(lo, hi, params.channels) if params.channels > 1 else np.array([0.5 * (lo + hi)])
    fov = np.radians(params.horizontal_fov_deg)
    if params.horizontal_fov_deg >= 360:
        az = np.linspace(-np.pi, np.pi, params.rays_per_channel, endpoint=False)
    else:
        az = np.linspace(-fov / 2, fov / 2, params.rays_per_channel) if params.rays_per_channel > 1 else np.zeros(1)
    e, a = np.meshgrid(elev, az, indexing="ij")
    return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
