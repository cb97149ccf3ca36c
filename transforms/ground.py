"""Ground-plane removal by a batched RANSAC plane fit (all hypotheses of all clouds at once)."""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite

from ._base import CloudTransform, cloud_batch_shape, mask_spec, unbounded_spec
from ._checks import check_cloud, check_int_at_least, check_keys, check_positive, check_vector3

__all__ = ["GroundRemoval", "ransac_ground_mask"]

_CHUNK = 1 << 17  # floats in the (B, H, chunk) scoring buffer


def _plane_distances(pts: torch.Tensor, planes: torch.Tensor) -> torch.Tensor:
    """|n . p + d| of (B, N, 3) points to (B, H, 4) planes, as (B, N, H)."""
    return torch.baddbmm(planes[:, None, :, 3], pts, planes[:, :, :3].transpose(1, 2)).abs_()


def _count_inliers(pts: torch.Tensor, weight: torch.Tensor, planes: torch.Tensor, thr: float) -> torch.Tensor:
    """Sum of ``weight`` (B, S) over the points (B, S, 3) within ``thr`` of each plane (B, H, 4).

    Evaluated in point chunks of a cache-sized (B, H, chunk) float buffer, with float ops only
    (``sign(min(|dist| - thr, 0))`` is -1 for an inlier): bool reductions are far slower on CPU.
    """
    b, s, _ = pts.shape
    h = planes.shape[1]
    pts_t, w = pts.transpose(1, 2), weight.unsqueeze(1)
    step = max(256, _CHUNK // max(1, b * h))
    score = torch.zeros(b, h, dtype=torch.float64, device=pts.device)
    for i in range(0, s, step):  # a loop over point chunks (one pass for small clouds), not clouds
        o = torch.baddbmm(planes[:, :, 3:], planes[:, :, :3], pts_t[:, :, i : i + step])
        o.abs_().sub_(thr).clamp_(max=0).sign_().mul_(w[:, :, i : i + step])
        score -= o.sum(-1, dtype=torch.float64)
    return score


def _refine(pts: torch.Tensor, inliers: torch.Tensor, planes: torch.Tensor) -> torch.Tensor:
    """Least-squares planes (B, 4) through each cloud's inliers (B, N); the input plane where < 3."""
    w = inliers.to(pts.dtype)
    cnt = w.sum(1, keepdim=True)
    centroid = (w.unsqueeze(-1) * pts).sum(1) / cnt.clamp_min(1)
    q = (pts - centroid.unsqueeze(1)) * w.unsqueeze(-1)
    cov = q.transpose(1, 2) @ q
    normal = torch.linalg.eigh(cov.double()).eigenvectors[..., 0].to(pts.dtype)  # smallest eigenvalue
    normal = normal * torch.where((normal * planes[:, :3]).sum(-1, keepdim=True) < 0, -1.0, 1.0)
    refined = torch.cat([normal, -(normal * centroid).sum(-1, keepdim=True)], dim=-1)
    return torch.where(cnt >= 3, refined, planes)


def _rank(u: torch.Tensor, nv: torch.Tensor) -> torch.Tensor:
    """1-based ranks (B, K) of valid points from uniform draws u (K,) and valid counts nv (B,)."""
    j = (u.unsqueeze(0) * nv.unsqueeze(1)).long()
    return j.clamp_max((nv - 1).clamp_min(0).unsqueeze(1)) + 1


def ransac_ground_mask(
    points: torch.Tensor,
    mask: torch.Tensor | None = None,
    distance_threshold: float = 0.1,
    iterations: int = 64,
    seed: int = 0,
    up: tuple[float, float, float] | None = None,
    max_angle_deg: float = 30.0,
    refine: bool = True,
    score_points: int | None = 4096,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Fit the dominant plane of each cloud by RANSAC and mask out its inliers.

    Every cloud draws ``iterations`` triples of its valid points (the same uniform draws, from
    ``seed``, mapped onto each cloud's own valid points, so a cloud's result does not depend on
    what else is in the batch); all triples of all clouds are scored at once as tensors, counting
    the valid points closer than ``distance_threshold``. The best plane (ties: first hypothesis) is
    then refit by least squares to its inliers when ``refine`` (Open3D's ``segment_plane`` does the
    same) and the inliers are recomputed from it.

    Args:
        points: (..., N, 3) float; any leading batch dims.
        mask: (..., N) bool validity, or ``None`` for all valid.
        distance_threshold: inlier distance (> 0), in the units of ``points``.
        iterations: hypotheses per cloud (>= 1).
        seed: seed of the draws (the function is deterministic for a fixed seed).
        up: optional expected ground normal (any length); when given, only planes whose normal is
            within ``max_angle_deg`` of it (either sign) are candidates, so that a wall or a gate
            face is not taken for the ground when the ground is out of view.
        max_angle_deg: see ``up``; in (0, 90].
        refine: least-squares refit of the best plane.
        score_points: hypotheses are scored on this many valid points per cloud, drawn uniformly
            (with replacement) from ``seed`` (an inlier-fraction estimate within about 1%); the
            final inliers always use every point. ``None``, or clouds of at most this many points,
            score on every valid point.

    Returns:
        ``(mask_ng, plane)``: (..., N) bool, True for valid points that are NOT on the plane
        (distance >= threshold), and (..., 4) planes ``(a, b, c, d)`` with ``a x + b y + c z + d = 0``,
        unit normal oriented towards the sensor origin (``d >= 0``). A cloud with fewer than 3
        valid points, or no acceptable hypothesis, keeps all its points and gets a zero plane.
    """
    thr = check_positive("distance_threshold", distance_threshold)
    h = check_int_at_least("iterations", iterations, 1)
    seed = check_int_at_least("seed", seed, 0)
    up = check_vector3("up", up, allow_none=True)
    max_angle_deg = check_positive("max_angle_deg", max_angle_deg)
    if max_angle_deg > 90:
        raise ValueError(f"max_angle_deg must be in (0, 90], got {max_angle_deg}")
    if up is not None and math.hypot(*up) == 0:
        raise ValueError(f"up must be a non-zero vector, got {up}")
    if score_points is not None:
        score_points = check_int_at_least("score_points", score_points, 3)
    mask = check_cloud(points, mask)

    batch, n = points.shape[:-2], points.shape[-2]
    b = math.prod(batch)
    dt, dev = points.dtype, points.device
    if b == 0 or n == 0:
        return mask.clone(), torch.zeros(*batch, 4, dtype=dt, device=dev)
    pts = points.reshape(b, n, 3)
    valid = mask.reshape(b, n)
    pts = torch.where(valid.unsqueeze(-1), pts, torch.zeros((), dtype=dt, device=dev))

    # Hypotheses: the j-th valid point of each cloud, j = floor(u * n_valid), via searchsorted.
    gen = torch.Generator().manual_seed(seed)
    u = torch.rand(h * 3, generator=gen, dtype=torch.float64).to(dev)
    csum = valid.cumsum(dim=1)
    nv = csum[:, -1]
    idx = torch.searchsorted(csum, _rank(u, nv)).clamp_max(n - 1)  # (B, 3H)
    tri = pts.gather(1, idx.unsqueeze(-1).expand(-1, -1, 3)).reshape(b, h, 3, 3)
    normal = torch.linalg.cross(tri[:, :, 1] - tri[:, :, 0], tri[:, :, 2] - tri[:, :, 0])
    norm = normal.norm(dim=-1, keepdim=True)
    ok = (norm.squeeze(-1) > 1e-12) & (nv >= 3).unsqueeze(1)
    normal = normal / norm.clamp_min(1e-30)
    if up is not None:
        up_t = torch.tensor(up, dtype=dt, device=dev)
        cos = (normal @ up_t).abs() / up_t.norm()
        ok &= cos >= math.cos(math.radians(max_angle_deg))
    planes = torch.cat([normal, -(normal * tri[:, :, 0]).sum(-1, keepdim=True)], dim=-1)  # (B, H, 4)

    if score_points is None or n <= score_points:  # score on every valid point
        score = _count_inliers(pts, valid.to(dt), planes, thr)
    else:  # score on score_points valid points drawn (with replacement) like the triples
        v = torch.rand(score_points, generator=gen, dtype=torch.float64).to(dev)
        k = torch.searchsorted(csum, _rank(v, nv)).clamp_max(n - 1)
        sub = pts.gather(1, k.unsqueeze(-1).expand(-1, -1, 3))
        score = _count_inliers(sub, valid.gather(1, k).to(dt), planes, thr)
    score = torch.where(ok, score, -1)
    best = score.argmax(dim=1)
    found = score.gather(1, best.unsqueeze(1)).squeeze(1) >= 0
    plane = planes[torch.arange(b, device=dev), best]  # (B, 4)

    dist = _plane_distances(pts, plane.unsqueeze(1)).squeeze(-1)
    if refine:
        plane = _refine(pts, (dist < thr) & valid, plane)
        dist = _plane_distances(pts, plane.unsqueeze(1)).squeeze(-1)
    plane = plane * torch.where(plane[:, 3:] < 0, -1.0, 1.0)  # normal towards the sensor
    plane = torch.where(found.unsqueeze(1), plane, torch.zeros((), dtype=dt, device=dev))
    keep = valid & ((dist >= thr) | ~found.unsqueeze(1))
    return keep.reshape(*batch, n), plane.reshape(*batch, 4)


class GroundRemoval(CloudTransform):
    """Mask out the ground plane of each cloud (batched torch RANSAC) as a TorchRL transform.

    In: ``in_keys = [points, mask]``, default ``[("lidar", "points"), ("lidar", "mask")]``, of shapes
    (..., N, 3) float and (..., N) bool. Out: ``out_keys = [mask_ng]`` or ``[mask_ng, plane]``,
    default ``[("lidar", "mask_ng")]``: a (..., N) bool mask of the valid points farther than
    ``distance_threshold`` from the fitted plane (the points themselves are untouched) and, if a
    second key is given, the (..., 4) plane ``(a, b, c, d)``. See :func:`ransac_ground_mask`.
    The new keys get a bool ``Binary`` and an ``Unbounded`` spec with the parent's batch dims.
    """

    def __init__(
        self,
        distance_threshold: float = 0.1,
        iterations: int = 64,
        in_keys=None,
        out_keys=None,
        seed: int = 0,
        up: tuple[float, float, float] | None = None,
        max_angle_deg: float = 30.0,
        refine: bool = True,
        score_points: int | None = 4096,
    ):
        self.distance_threshold = check_positive("distance_threshold", distance_threshold)
        self.iterations = check_int_at_least("iterations", iterations, 1)
        self.seed = check_int_at_least("seed", seed, 0)
        self.up = check_vector3("up", up, allow_none=True)
        self.max_angle_deg = check_positive("max_angle_deg", max_angle_deg)
        if self.max_angle_deg > 90:
            raise ValueError(f"max_angle_deg must be in (0, 90], got {max_angle_deg}")
        self.refine = bool(refine)
        self.score_points = None if score_points is None else check_int_at_least("score_points", score_points, 3)
        if in_keys is None:
            in_keys = [("lidar", "points"), ("lidar", "mask")]
        if out_keys is None:
            out_keys = [("lidar", "mask_ng")]
        in_keys = check_keys("in_keys", in_keys, 2)
        out_keys = check_keys("out_keys", out_keys, (1, 2))
        super().__init__(in_keys=in_keys, out_keys=out_keys)

    def _call(self, tensordict: TensorDictBase) -> TensorDictBase:
        points = self._get(tensordict, self.in_keys[0])
        if points is None:
            return tensordict
        mask = self._get(tensordict, self.in_keys[1])
        keep, plane = ransac_ground_mask(
            points, mask, self.distance_threshold, self.iterations, self.seed, self.up,
            self.max_angle_deg, self.refine, self.score_points,
        )
        tensordict.set(self.out_keys[0], keep)
        if len(self.out_keys) > 1:
            tensordict.set(self.out_keys[1], plane)
        return tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        spec = self._in_spec(observation_spec, self.in_keys[0])
        batch = cloud_batch_shape(spec, self.in_keys[0], type(self).__name__)
        observation_spec[self.out_keys[0]] = mask_spec(spec.shape[:-1], spec.device)
        if len(self.out_keys) > 1:
            observation_spec[self.out_keys[1]] = unbounded_spec((*batch, 4), spec.dtype, spec.device)
        return observation_spec

    def extra_repr(self) -> str:
        return (
            f"distance_threshold={self.distance_threshold}, iterations={self.iterations}, "
            f"seed={self.seed}, up={self.up}"
        )
