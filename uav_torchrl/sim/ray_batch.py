"""One chunked ``rayTestBatch`` for many LiDAR poses: the ray segments of a pattern and their hits.

Used by ``RaceWorld.cast`` (every env's LiDAR in one batch) and by the bench's raw PyBullet floor, which
times the same calls. The hits are read through PyBullet's C API where it is available (``pybullet_rays``:
the same command and results without a Python tuple per ray), else from ``pybullet.rayTestBatch``.
"""

from __future__ import annotations

import gc
from operator import itemgetter

import numpy as np
import pybullet as pb

from . import pybullet_rays

_first, _third = itemgetter(0), itemgetter(2)  # a ray hit's body id and hit fraction
RAY_BATCH = pb.MAX_RAY_INTERSECTION_BATCH_SIZE - 1  # one fewer: a full batch was reported to drop a ray


def ray_segments(near: np.ndarray, far: np.ndarray, rot: np.ndarray, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World start and end points (E * R, 3) of the body-frame pattern ``near``/``far`` (R, 3) from E poses:
    row-major rotations ``rot`` (E, 9) and positions ``pos`` (E, 3)."""
    rot_t = rot.reshape(-1, 3, 3).transpose(0, 2, 1)
    return ((np.matmul(near, rot_t) + pos[:, None]).reshape(-1, 3), (np.matmul(far, rot_t) + pos[:, None]).reshape(-1, 3))


def cast_segments(client: int, start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hit body ids (-1 for misses) and hit fractions of the segments, in ``RAY_BATCH`` chunks (from
    ``pybullet.rayTestBatch``'s tuples inside ``pybullet_rays.switched_off()``, for comparisons)."""
    threads = 1 if len(start) <= 1024 else 0  # 0: PyBullet's pool (hardware threads - 1); pays on big batches
    hits = pybullet_rays.cast(client, start, end, threads, RAY_BATCH,
                              reference=lambda s, e: _ray_test_batch(client, s, e, threads))
    return hits if hits is not None else _ray_test_batch(client, start, end, threads)


def _ray_test_batch(client: int, start: np.ndarray, end: np.ndarray, threads: int) -> tuple[np.ndarray, np.ndarray]:
    hits = []
    collecting = gc.isenabled()
    gc.disable()  # the hits are ~3 tuples a ray: letting the collector scan them costs ~15% of the cast
    try:
        for i in range(0, len(start), RAY_BATCH):
            hits += pb.rayTestBatch(start[i:i + RAY_BATCH], end[i:i + RAY_BATCH], numThreads=threads,
                                    physicsClientId=client)
        body = np.fromiter(map(_first, hits), dtype=np.int64, count=len(hits))
        frac = np.fromiter(map(_third, hits), dtype=np.float64, count=len(hits))
    finally:
        del hits
        if collecting:
            gc.enable()
    return body, frac
