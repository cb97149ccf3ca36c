"""Build-on-first-use of a C source into a shared library, loaded with ctypes (imports no torch or numpy).

A library is compiled once per source version into ``$UAV_TORCHRL_CACHE``, else
``$XDG_CACHE_HOME/uav_torchrl`` or ``~/.cache/uav_torchrl`` (the system temp dir when that is not
writable), through a temporary file renamed into place, so that processes starting together (collector
workers) never load a half-written library. ``CC`` picks the compiler (default ``cc``); ``UAV_TORCHRL_NATIVE=0``
switches every compiled path off. Used by ``_native`` (the transforms' kernels) and by ``uav_torchrl.sim``
(the flight stack, PyBullet's ray reading), which must not import torch for it.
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

__all__ = ["NativeLibrary", "ENV_SWITCH", "FLAGS"]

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
    return ``None`` inside a block. Also used by ``uav_torchrl.sim`` for the flight stack and the ray reading.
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
