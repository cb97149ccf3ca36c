"""PyBullet's batched ray test with its hits read as arrays: the same Bullet command ``pybullet.rayTestBatch``
submits, sent through the ``b3...`` C functions PyBullet's extension module exports, its results read straight
from the client's hit buffer instead of one Python tuple per ray.

Why: ``rayTestBatch`` returns per ray a tuple of five, two of them tuples of three floats, and the caller walks
them again to make arrays; on the 12,288 rays of 16 LiDARs that is ~0.6 of the ~1.5 us a ray costs (2026-12-21,
AMD EPYC 2-core machine). The rays, the thread count, the chunking and the hits are the same; only the reading
differs.

The module keeps its clients' handles in a table it does not export (``sPhysicsClients1``); its address comes
from the extension's ELF symbol table (PyBullet's Linux wheels keep it) and the load address of an exported
function. A client's handle is used only after its first cast has matched ``pybullet.rayTestBatch`` exactly.
Anything else (no ELF symbol table, another platform, a mismatch, ``UAV_TORCHRL_NATIVE=0``) leaves
:func:`cast` returning ``None`` and the caller on ``pybullet.rayTestBatch``, with the same results.
"""

from __future__ import annotations

import contextlib
import ctypes
import struct
import threading
import warnings

import numpy as np
import pybullet as pb

from transforms import NativeLibrary

__all__ = ["cast", "release", "status", "switched_off"]

_TABLE = b"sPhysicsClients1"  # pybullet.c: static b3PhysicsClientHandle sPhysicsClients1[MAX_PHYSICS_CLIENTS]
_ANCHOR = b"b3ConnectPhysicsDirect"  # any exported function: its address gives the library's load bias
_CHECK = b"b3CreateRaycastBatchCommandInit"  # another: where the file on disk is the loaded image, it agrees
_MAX_CLIENTS = 1024
# struct b3RayHitInfo (SharedMemoryPublic.h): fraction, body id, link index, hit position, hit normal
_HIT = np.dtype([("fraction", "<f8"), ("body", "<i4"), ("link", "<i4"), ("position", "<f8", 3),
                 ("normal", "<f8", 3)])


class _RaycastInformation(ctypes.Structure):
    _fields_ = [("num_hits", ctypes.c_int), ("hits", ctypes.c_void_p)]


def _elf_symbols(path: str, names: set[bytes]) -> dict[bytes, int]:
    """The values of ``names`` in the ``.symtab`` of the ELF64 little-endian file ``path`` (empty if none)."""
    with open(path, "rb") as f:
        header = f.read(64)
        if header[:4] != b"\x7fELF" or header[4] != 2 or header[5] != 1:
            return {}
        (section_offset,) = struct.unpack_from("<Q", header, 0x28)
        entry_size, count = struct.unpack_from("<HH", header, 0x3A)
        f.seek(section_offset)
        table = f.read(entry_size * count)
        sections = [struct.unpack_from("<IIQQQQIIQQ", table, i * entry_size) for i in range(count)]
        found = {}
        for _, kind, _, _, offset, size, link, *_ in sections:
            if kind != 2:  # SHT_SYMTAB
                continue
            f.seek(offset)
            symbols = f.read(size)
            f.seek(sections[link][4])
            strings = f.read(sections[link][5])
            for at in range(0, len(symbols), 24):
                name_at, _, _, _, value, _ = struct.unpack_from("<IBBHQQ", symbols, at)
                name = strings[name_at:strings.index(b"\0", name_at)]
                if name in names:
                    found[name] = value
        return found


class _Library:
    """PyBullet's extension loaded by ctypes (the same image Python imported: ``dlopen`` of a loaded path) with
    the raycast functions declared, and the address of its client table; ``reason`` says why not where it
    is unavailable."""

    def __init__(self):
        self.lib, self.table, self.reason = None, 0, "not tried"
        off = NativeLibrary.off_by_environment()
        if off:
            self.reason = off
            return
        try:
            symbols = _elf_symbols(pb.__file__, {_TABLE, _ANCHOR, _CHECK})
            if len(symbols) < 3:
                self.reason = f"{pb.__file__} has no ELF symbol table naming {_TABLE.decode()}"
                return
            lib = ctypes.PyDLL(pb.__file__)  # PyDLL keeps the GIL, as pybullet's own calls do
            address = lambda name: ctypes.cast(getattr(lib, name.decode()), ctypes.c_void_p).value  # noqa: E731
            bias = address(_ANCHOR) - symbols[_ANCHOR]
            if address(_CHECK) - symbols[_CHECK] != bias:  # the file was replaced since Python loaded it
                self.reason = f"{pb.__file__} is not the PyBullet image this process loaded"
                return
            self.table = bias + symbols[_TABLE]
            ptr, i32 = ctypes.c_void_p, ctypes.c_int
            for name, args, result in [
                ("b3CanSubmitCommand", [ptr], i32),
                ("b3CreateRaycastBatchCommandInit", [ptr], ptr),
                ("b3RaycastBatchSetNumThreads", [ptr, i32], None),
                ("b3RaycastBatchAddRays", [ptr, ptr, ptr, ptr, i32], None),
                ("b3SubmitClientCommandAndWaitStatus", [ptr, ptr], ptr),
                ("b3GetStatusType", [ptr], i32),
                ("b3GetRaycastInformation", [ptr, ctypes.POINTER(_RaycastInformation)], None),
            ]:
                fn = getattr(lib, name)
                fn.argtypes, fn.restype = args, result
            self.lib, self.reason = lib, "loaded"
        except (OSError, AttributeError, ValueError) as exc:
            self.reason = f"unavailable: {exc}"

    def handle(self, client: int) -> int | None:
        if not 0 <= client < _MAX_CLIENTS:
            return None
        handle = ctypes.c_void_p.from_address(self.table + 8 * client).value
        return handle if handle and self.lib.b3CanSubmitCommand(handle) else None

    def cast(self, handle: int, start: np.ndarray, end: np.ndarray, threads: int) -> tuple[int, np.ndarray]:
        """Status type and the (R,) hit records of one raycast batch of at most PyBullet's batch size."""
        lib = self.lib
        command = lib.b3CreateRaycastBatchCommandInit(handle)
        lib.b3RaycastBatchSetNumThreads(command, threads)
        lib.b3RaycastBatchAddRays(handle, command, start.ctypes.data, end.ctypes.data, len(start))
        status_type = lib.b3GetStatusType(lib.b3SubmitClientCommandAndWaitStatus(handle, command))
        info = _RaycastInformation()
        lib.b3GetRaycastInformation(handle, ctypes.byref(info))
        if info.num_hits != len(start) or not info.hits:
            return status_type, np.empty(0, dtype=_HIT)
        buffer = (ctypes.c_char * (_HIT.itemsize * info.num_hits)).from_address(info.hits)
        return status_type, np.frombuffer(buffer, dtype=_HIT)


_lock = threading.Lock()
_library: _Library | None = None
_off = False
_checked: dict[int, int | None] = {}  # client handle -> the status type of a completed cast, None: refused


def _get() -> _Library:
    global _library
    if _library is None:
        with _lock:
            if _library is None:
                _library = _Library()
    return _library


def _read(library: _Library, handle: int, start, end, threads: int, batch: int, completed: int | None):
    bodies, fractions = [], []
    for i in range(0, len(start), batch):
        status_type, hits = library.cast(handle, start[i:i + batch], end[i:i + batch], threads)
        if len(hits) != len(start[i:i + batch]) or (completed is not None and status_type != completed):
            return None, status_type
        bodies.append(hits["body"].astype(np.int64))
        fractions.append(hits["fraction"].copy())
    return (np.concatenate(bodies), np.concatenate(fractions)), status_type


def cast(client: int, start: np.ndarray, end: np.ndarray, threads: int, batch: int,
         reference=None) -> tuple[np.ndarray, np.ndarray] | None:
    """Hit body ids (int64, -1 for misses) and hit fractions (float64) of the segments ``start``/``end``
    (R, 3) in chunks of ``batch`` rays, as ``pybullet.rayTestBatch`` would give them; ``None`` where this path is
    unavailable for ``client``. ``reference(start, end)`` gives ``rayTestBatch``'s arrays: a client's first
    cast is compared with it, and the client is left to ``rayTestBatch`` unless they are equal (a client not
    checked yet gets ``None`` without a ``reference``)."""
    library = _get()
    if library.lib is None or _off:
        return None
    handle = library.handle(client)
    if handle is None:
        return None
    start = np.ascontiguousarray(start, dtype=np.float64)
    end = np.ascontiguousarray(end, dtype=np.float64)
    if handle in _checked:
        completed = _checked[handle]
        if completed is None:
            return None
        hits, _ = _read(library, handle, start, end, threads, batch, completed)
        return hits
    if reference is None:
        return None
    hits, status_type = _read(library, handle, start, end, threads, batch, None)
    expected = reference(start, end)
    if hits is None or not all(np.array_equal(a, b) for a, b in zip(hits, expected)):
        _checked[handle] = None
        warnings.warn("PyBullet's ray hits read through its C API differ from pybullet.rayTestBatch's; this "
                      "client casts through rayTestBatch (the same results, more slowly)", RuntimeWarning,
                      stacklevel=3)
        return expected
    _checked[handle] = status_type
    return hits


def release(client: int) -> None:
    """Forget ``client``'s check (call it before disconnecting the client: a later client may get the same
    handle address, and is then checked again)."""
    library = _get()
    if library.lib is not None:
        _checked.pop(library.handle(client), None)


def status() -> str:
    """Whether the C path is loaded, or why not."""
    return _get().reason


@contextlib.contextmanager
def switched_off():
    """Within the block :func:`cast` returns ``None``, so every cast reads ``pybullet.rayTestBatch``'s tuples
    (for side-by-side timings; not thread-safe)."""
    global _off
    saved, _off = _off, True
    try:
        yield
    finally:
        _off = saved
