"""Compiled kernels for the per-step path (``_kernels.c``), built on first use with the system's C compiler.

On one env scan the denoiser's k-NN search and EdgeConv aggregations are a few hundred thousand float
operations spread over ~50 numpy and torch ops, and each op costs a fixed ~5-10 us here: three plain C
loops do the same work in a fraction of that. They are optional: where no compiler is found, the build
fails, or ``UAV_TORCHRL_NATIVE=0`` is set, :func:`library` returns ``None`` (after one warning when a
build was tried) and every caller takes its numpy/torch path, which computes the same values (tested).
How and where the library is built and cached: ``_build.NativeLibrary``.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
import torch

from ._build import ENV_SWITCH, NativeLibrary

__all__ = ["ENV_SWITCH", "library", "library_for", "status", "switched_off", "window_knn",
           "gather_max_add_relu", "neighbour_mean_offset", "local_moments"]

SOURCE = Path(__file__).with_name("_kernels.c")


def _declare(lib: ctypes.CDLL) -> None:
    i64, ptr = ctypes.c_int64, ctypes.c_void_p
    lib.window_knn.argtypes = [ptr, ptr, ptr, i64, i64, i64, i64, i64, ctypes.c_int, ptr]
    lib.window_knn.restype = ctypes.c_int
    lib.gather_max_add_relu.argtypes = [ptr, i64, ptr, i64, i64, i64, ptr]
    lib.gather_max_add_relu.restype = None
    lib.neighbour_mean_offset.argtypes = [ptr, ptr, i64, i64, ptr]
    lib.neighbour_mean_offset.restype = None
    lib.local_moments.argtypes = [ptr, ptr, i64, i64, ptr, i64, ptr, i64, ctypes.c_double, ctypes.c_double, ptr]
    lib.local_moments.restype = ctypes.c_int


KERNELS = NativeLibrary(SOURCE, _declare, "transforms")


def library() -> ctypes.CDLL | None:
    """The loaded kernels, or ``None`` when they are switched off or cannot be built (see :func:`status`)."""
    return KERNELS.get()


def library_for(x: torch.Tensor | np.ndarray) -> ctypes.CDLL | None:
    """:func:`library` where the kernels take ``x``: float32 in CPU memory (a tensor: not tracked by
    autograd, since the kernels compute no gradients); ``None`` otherwise."""
    if isinstance(x, torch.Tensor):
        if x.dtype != torch.float32 or x.device.type != "cpu" or x.requires_grad:
            return None
    elif x.dtype != np.float32:
        return None
    return library()


def status() -> str:
    """Why :func:`library` returns what it does: ``'loaded'``, switched off, or the build error."""
    return KERNELS.status()


def switched_off():
    """Within the block every caller takes its numpy/torch path (for comparisons and benchmarks; not
    thread-safe: it switches the kernels off for the whole process)."""
    return KERNELS.switched_off()


def window_knn(lib: ctypes.CDLL, p: np.ndarray, order: np.ndarray, valid: np.ndarray, k: int, w: int,
               all_valid: bool) -> np.ndarray:
    """``_kernels.c``'s window_knn: p (B, M, D) float32, order (B, M) int64 (the stable azimuth sort),
    valid (B, M) bool -> (B, M, k) int64 neighbour indices (knn.py's ``_window_knn_numpy``)."""
    b, m, dim = p.shape
    p, order, valid = np.ascontiguousarray(p), np.ascontiguousarray(order), np.ascontiguousarray(valid)
    out = np.empty((b, m, k), dtype=np.int64)
    rc = lib.window_knn(p.ctypes.data, order.ctypes.data, valid.ctypes.data, b, m, dim, k, w, int(all_valid),
                        out.ctypes.data)
    if rc == -2:
        raise ValueError(f"window_knn: k = {k}, window = {w}, {m} points of dim {dim}: needs 1 <= k <= window + 1 "
                         f"and at least one point")
    if rc != 0:
        raise MemoryError("window_knn: out of memory")
    return out


def gather_max_add_relu(lib: ctypes.CDLL, y: torch.Tensor, flat_idx: torch.Tensor, k: int, w: int) -> torch.Tensor:
    """``relu(y[idx, :w].max over the k neighbours + y[:, w:2w])`` of y (N, C >= 2w) float32 (rows contiguous)
    and flat_idx (N * k,) int64 rows of y -> (N, w)."""
    n = y.shape[0]
    out = torch.empty((n, w), dtype=y.dtype)
    lib.gather_max_add_relu(y.data_ptr(), y.stride(0), flat_idx.data_ptr(), n, k, w, out.data_ptr())
    return out


def neighbour_mean_offset(lib: ctypes.CDLL, p: torch.Tensor, flat_idx: torch.Tensor, k: int) -> torch.Tensor:
    """The mean of each point's k neighbours minus the point: p (N, 3) float32 contiguous, flat_idx
    (N * k,) int64 -> (N, 3)."""
    out = torch.empty_like(p)
    lib.neighbour_mean_offset(p.data_ptr(), flat_idx.data_ptr(), p.shape[0], k, out.data_ptr())
    return out


def local_moments(lib: ctypes.CDLL, p: np.ndarray, valid: np.ndarray | None, q: np.ndarray, scales, base: float,
                  per_m: float) -> np.ndarray:
    """``_kernels.c``'s local_moments: p (B, N, 3) float32, valid (B, N) bool or None, q (B, K, 3) float32
    -> (B, K, 10 * len(scales)) float32 (segnet.py's ``local_moments``, summed in double)."""
    b, n, _ = p.shape
    k = q.shape[1]
    p, q = np.ascontiguousarray(p, dtype=np.float32), np.ascontiguousarray(q, dtype=np.float32)
    v = None if valid is None else np.ascontiguousarray(valid, dtype=np.uint8)
    sc = np.ascontiguousarray(scales, dtype=np.float64)
    out = np.empty((b, k, 10 * len(sc)), dtype=np.float32)
    if lib.local_moments(p.ctypes.data, None if v is None else v.ctypes.data, b, n, q.ctypes.data, k, sc.ctypes.data,
                         len(sc), float(base), float(per_m), out.ctypes.data):
        raise MemoryError("local_moments: out of memory")
    return out
