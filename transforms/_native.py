"""Compiled kernels for the per-step path (``_kernels.c``), built on first use with the system's C compiler.

On one env scan the denoiser's k-NN search and EdgeConv aggregations are a few hundred thousand float
operations spread over ~50 numpy and torch ops, and each op costs a fixed ~5-10 us here: three plain C
loops do the same work in a fraction of that. They are optional: where no compiler is found, the build
fails, or ``UAV_TORCHRL_NATIVE=0`` is set, :func:`library` returns ``None`` (after one warning when a
build was tried) and every caller takes its numpy/torch path, which computes the same values (tested).

The library is compiled once per source version into ``$UAV_TORCHRL_CACHE``, else
``$XDG_CACHE_HOME/uav_torchrl`` or ``~/.cache/uav_torchrl`` (the system temp dir when that is not
writable), through a temporary file renamed into place, so that processes starting together (collector
workers) never load a half-written library. ``CC`` picks the compiler (default ``cc``).
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import platform
import shlex
import subprocess
import tempfile
import threading
import warnings
from pathlib import Path

import numpy as np
import torch

__all__ = ["NativeLibrary", "library", "library_for", "status", "switched_off", "window_knn", "gather_max_add_relu", "neighbour_mean_offset"]

SOURCE = Path(__file__).with_name("_kernels.c")
# exact float32 arithmetic in the source's order: no fast-math, no fused multiply-adds
FLAGS = ["-O3", "-std=c99", "-fPIC", "-shared", "-fno-fast-math", "-ffp-contract=off"]
ENV_SWITCH = "UAV_TORCHRL_NATIVE"

def _cache_dirs() -> list[Path]:
    if os.environ.get("UAV_TORCHRL_CACHE"):
        return [Path(os.environ["UAV_TORCHRL_CACHE"])]
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    user = os.getuid() if hasattr(os, "getuid") else "user"
    return [base / "uav_torchrl", Path(tempfile.gettempdir()) / f"uav_torchrl-{user}"]


class NativeLibrary:
    """A C source compiled on first use into the cache (see the module docstring) and loaded with ctypes.

    In: the source path, a ``declare(lib)`` that sets the functions' ctypes signatures, and a name for the
    warning. ``get()`` gives the loaded library, or ``None`` when ``UAV_TORCHRL_NATIVE=0`` is set or the
    build failed (one ``RuntimeWarning`` then); ``status()`` says which; ``switched_off()`` makes ``get()``
    return ``None`` inside a block. Also used by ``uav_torchrl.sim.native`` for the flight stack.
    """

    @staticmethod
    def off_by_environment() -> str | None:
        """Why the compiled paths are off where ``UAV_TORCHRL_NATIVE=0`` is set, else ``None`` (the one switch of
        every compiled or C-API path: these kernels, the flight stack, PyBullet's ray reading)."""
        return f"switched off by {ENV_SWITCH}=0" if os.environ.get(ENV_SWITCH, "1") == "0" else None

    def __init__(self, source: Path, declare, what: str):
        self.source, self._declare, self.what = Path(source), declare, what
        self._lock = threading.Lock()
        self._state: dict = {"tried": False, "lib": None, "reason": "not built yet"}

    def _build(self) -> Path:
        """The compiled library's path, compiling it when no cache dir holds this source's build."""
        compiler = shlex.split(os.environ.get("CC") or "cc")
        source = self.source.read_bytes()
        # keyed by what decides the code's behaviour (the source, the flags, the CPU family), not by the compiler
        tag = hashlib.sha256(source + " ".join(FLAGS).encode() + platform.machine().encode()).hexdigest()[:16]
        name = f"{self.source.stem.lstrip('_')}-{tag}.so"
        errors = []
        for cache in _cache_dirs():
            target = cache / name
            if target.is_file():
                return target
            try:
                cache.mkdir(parents=True, exist_ok=True)
                fd, tmp = tempfile.mkstemp(suffix=".so", dir=cache)
                os.close(fd)
            except OSError as exc:
                errors.append(f"{cache}: {exc}")
                continue
            try:
                done = subprocess.run([*compiler, *FLAGS, str(self.source), "-o", tmp, "-lm"], capture_output=True,
                                      text=True, timeout=120)
                if done.returncode != 0:
                    raise OSError(f"{' '.join(compiler)} failed: {done.stderr.strip()[-500:]}")
                os.replace(tmp, target)
                return target
            finally:
                if os.path.exists(tmp):
                    os.unlink(tmp)
        raise OSError("no writable cache dir: " + "; ".join(errors))

    def get(self) -> ctypes.CDLL | None:
        state = self._state
        if state["tried"]:
            return state["lib"]
        with self._lock:
            if not state["tried"]:
                off = self.off_by_environment()
                if off:
                    state["reason"] = off
                else:
                    try:
                        lib = ctypes.CDLL(str(self._build()))
                        self._declare(lib)
                        state["lib"], state["reason"] = lib, "loaded"
                    except Exception as exc:  # noqa: BLE001 - optional: any failure means the numpy/torch path
                        state["reason"] = f"build failed: {exc}"
                        warnings.warn(f"{self.what}: compiled kernels unavailable ({exc}); the numpy/torch path "
                                      f"runs instead (the same results, more slowly)", RuntimeWarning, stacklevel=3)
                state["tried"] = True
        return state["lib"]

    def status(self) -> str:
        self.get()
        return self._state["reason"]

    @contextlib.contextmanager
    def switched_off(self):
        """Within the block ``get()`` returns ``None`` (for comparisons and benchmarks; not thread-safe)."""
        self.get()
        saved = self._state["lib"]
        self._state["lib"] = None
        try:
            yield
        finally:
            self._state["lib"] = saved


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
