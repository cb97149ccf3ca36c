"""k-nearest-neighbour graphs of fixed-size masked clouds: the exact search and the azimuth-window search
for sensor-frame LiDAR scans that the denoiser's EdgeConv layers run on (``knn_graph``)."""

from __future__ import annotations

import math

import numpy as np
import torch

from . import _native
from ._inference import numpy_ok

__all__ = ["knn_graph"]


def knn_graph(points: torch.Tensor, mask: torch.Tensor, k: int, window: int = 0) -> torch.Tensor:
    """Indices (B, M, k) of the k nearest valid points of every point (itself included).

    ``points`` (B, M, D) (D >= 2; the first two are x, y in the sensor frame) must be finite everywhere;
    invalid points are never neighbours: where fewer than k valid candidates exist, the missing neighbours
    are the point itself. ``window = 0`` is the exact k-NN
    (an M x M distance matrix); ``window = W > 0`` an approximate one for sensor-frame scans: points are
    sorted by azimuth around the sensor and each one's neighbours are searched among the W points nearest
    to it in that order (3D neighbours of a scan have close azimuths; on recorded scans, M = 512, W = 64
    finds ~0.9 of the exact 3D neighbours and is 2-3x faster, as ``topk`` over M x M dominates the cost).
    """
    b, m, dim = points.shape
    k = min(k, m)
    exact = window <= 0 or window + 1 >= m
    if not exact and numpy_ok(points):
        return torch.from_numpy(_window_knn_cpu(points.numpy(), mask.numpy(), min(k, int(window) + 1), int(window)))
    ar = torch.arange(m, device=points.device).view(1, m, 1)
    if exact:
        d = torch.cdist(points, points).masked_fill(~mask.unsqueeze(1), math.inf)
        dist, idx = d.topk(k, dim=-1, largest=False, sorted=False)
        return torch.where(torch.isinf(dist), ar, idx)
    w, h = int(window), int(window) // 2
    if points.device.type == "cpu" and not torch.compiler.is_compiling():
        # the numpy search's azimuths: torch's vectorised atan2 differs from numpy's in the last bit on
        # some CPUs (AVX-512), which reorders the rays of a LiDAR column and so changes the windows
        p = points.detach().numpy()
        az = torch.from_numpy(_azimuths(p, mask.numpy()))
    else:
        az = torch.atan2(points[..., 1], points[..., 0]).masked_fill(~mask, 10.0)  # invalid ones sort last
    # stable: rays of one LiDAR column share an azimuth, and a stable order makes the window the same
    # whether or not the invalid points are in the array (see valid_subset)
    order = _stable_argsort(az) if torch.compiler.is_exporting() else az.argsort(dim=1, stable=True)
    ps = points.transpose(1, 2).gather(2, order.unsqueeze(1).expand(-1, dim, -1))  # (b, dim, m), contiguous
    ms = mask.gather(1, order)
    pad = torch.cat([ps.new_zeros(b, dim, h), ps, ps.new_zeros(b, dim, w - h)], 2)
    pm = torch.cat([ms.new_zeros(b, h), ms, ms.new_zeros(b, w - h)], 1)
    d = (pad.unfold(2, w + 1, 1)[:, :, :m] - ps.unsqueeze(-1)).square_().sum(1)  # (b, m, w + 1)
    d = d.masked_fill_(~pm.unfold(1, w + 1, 1)[:, :m], math.inf)
    dist, j = _k_smallest(d, min(k, w + 1))
    nbr = torch.where(torch.isinf(dist), ar, (j + ar - h).clamp_(0, m - 1))
    orig = order.gather(1, nbr.reshape(b, -1)).view(b, m, -1)
    return torch.empty_like(orig).scatter_(1, order.unsqueeze(-1).expand_as(orig), orig)


def _stable_argsort(x: torch.Tensor) -> torch.Tensor:
    """``x.argsort(dim=1, stable=True)`` of (B, M) ``x`` from comparisons (B x M x M): the form an exported
    program takes, as ONNX has no stable sort. The rank of entry i is the number of entries below it plus the
    equal ones before it; the ranks are distinct, so any sort of them gives the stable order (a sort, not a
    scatter by rank: AOTInductor in torch 2.13 miscompiled the scatter here)."""
    m = x.shape[1]
    before = torch.arange(m, device=x.device).view(1, 1, m) < torch.arange(m, device=x.device).view(1, m, 1)
    below = (x.unsqueeze(1) < x.unsqueeze(2)) | ((x.unsqueeze(1) == x.unsqueeze(2)) & before)
    return below.sum(dim=2).argsort(dim=1)


def _azimuths(p: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Azimuth of each point around the sensor (B, M), 10 at invalid points (they sort last)."""
    return np.where(valid, np.arctan2(p[..., 1], p[..., 0]), np.float32(10.0))


_FAR = 1e15  # where the numpy search parks invalid points: squared distances ~1e30, finite in float32


def _window_knn_cpu(p: np.ndarray, valid: np.ndarray, k: int, w: int) -> np.ndarray:
    """:func:`knn_graph`'s azimuth-window search on CPU arrays (their per-op cost is a fraction of torch's
    tensors'): (B, M, D) points, (B, M) bool -> (B, M, k) int64 indices. After the azimuth sort, a float32
    cloud takes the compiled loop where it loads (``transforms._native``: the same arithmetic, so the same
    indices), anything else the numpy search."""
    order = np.argsort(_azimuths(p, valid), axis=1, kind="stable")  # stable: see knn_graph
    lib = _native.library_for(p)
    if lib is not None:
        return _native.window_knn(lib, p, order, valid, k, w, bool(valid.all()))
    return _window_knn_numpy(p, valid, order, k, w)


def _window_knn_numpy(p: np.ndarray, valid: np.ndarray, order: np.ndarray, k: int, w: int) -> np.ndarray:
    """The window search in numpy, given the points' stable azimuth ``order`` (B, M). The same search as
    the torch one; invalid points and the window's padding sit at ``_FAR``, so they lose every comparison
    with a valid candidate, and where picked for want of one, become the point itself, as in the torch
    search."""
    b, m, dim = p.shape
    h = w // 2
    pad = np.full((b, dim, m + w), _FAR, dtype=p.dtype)  # coordinate-major: ~5x faster arithmetic below
    ps = pad[:, :, h : h + m]
    ps[...] = np.take_along_axis(p, order[..., None], axis=1).transpose(0, 2, 1)
    all_valid = bool(valid.all())
    if not all_valid:
        vs = np.zeros((b, m + w), dtype=bool)  # validity in the padded sorted order
        vs[:, h : h + m] = np.take_along_axis(valid, order, axis=1)
        ps[np.broadcast_to(~vs[:, None, h : h + m], ps.shape)] = _FAR
    st = pad.strides
    win = np.lib.stride_tricks.as_strided(pad, (b, dim, m, w + 1), (st[0], st[1], st[2], st[2]), writeable=False)
    d = np.square(win - ps[..., None]).sum(axis=1)  # (b, m, w + 1)
    j = _k_smallest_positions(d, k) if d.dtype == np.float32 else _k_smallest(torch.from_numpy(d), k)[1].numpy()
    pos = np.arange(m).reshape(1, m, 1)
    nbr = np.clip(j + pos - h, 0, m - 1)
    # all valid: the cloud is larger than the window, so every row has > k real candidates; otherwise an
    # invalid pick (padding or an invalid point) means too few valid candidates: the point itself
    if not all_valid:
        missing = ~np.take_along_axis(vs, (j + pos).reshape(b, -1), axis=1).reshape(j.shape)
        nbr = np.where(missing, pos, nbr)
    orig = np.take_along_axis(order, nbr.reshape(b, -1), axis=1).reshape(b, m, -1)
    out = np.empty_like(orig)
    if b == 1:
        out[0, order[0]] = orig[0]
    else:
        np.put_along_axis(out, np.broadcast_to(order[..., None], orig.shape), orig, axis=1)
    return out


def _k_smallest_positions(d: np.ndarray, k: int) -> np.ndarray:
    """Positions (..., k), ascending, of the k smallest entries of each row of ``d`` (..., W) float32, finite
    and >= 0, ties broken towards the lower position. A non-negative float's bits order like the float,
    so each entry becomes one int64 key (bits << b | position) and a single ``np.partition`` selects
    (a sixth less time than partitioning the floats and then locating the selected entries)."""
    shift = max(1, (d.shape[-1] - 1).bit_length())
    key = d.view(np.int32).astype(np.int64)
    key <<= shift
    key |= np.arange(d.shape[-1], dtype=np.int64)
    j = np.partition(key, k - 1, axis=-1)[..., :k] & ((1 << shift) - 1)
    j.sort(axis=-1)
    return j


def _k_smallest(d: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``(values, indices)`` of the k smallest entries of each row of ``d`` (..., W), indices ascending (the
    torch search, and the numpy one for float64; float32 scans take :func:`_k_smallest_positions`)."""
    dist, j = d.topk(k, dim=-1, largest=False, sorted=False)
    j, order = j.sort(dim=-1)
    return dist.gather(-1, order), j
