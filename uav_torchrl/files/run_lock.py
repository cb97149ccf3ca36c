"""One run per run folder: an exclusive lock that the kernel drops when its process dies.

``RunLock(folder)`` creates ``folder`` if needed and takes ``fcntl.flock`` on ``folder/.lock``; a second
process asking for the same folder gets ``RunFolderInUse`` (naming the holder's pid) at once, before it
writes anything there. The lock lives as long as the open file: ``release()``, the process's exit, or a
``kill -9`` frees it, so a lock left by a killed run never blocks the next one. The ``.lock`` file itself
stays (it is only a handle); it holds the pid of the last holder, for the message.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path


class RunFolderInUse(RuntimeError):
    """Another live process holds the run folder's lock."""


class RunLock:
    """Exclusive lock on a run folder; in: the folder; ``release()`` (or the process's end) frees it."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._file = open(self.folder / ".lock", "a+")
        try:
            fcntl.flock(self._file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._file.seek(0)
            holder = self._file.read().strip() or "unknown"
            self._file.close()
            raise RunFolderInUse(f"run folder {self.folder} is in use by another run (pid {holder}); "
                                 f"choose another hydra.run.dir= or wait for that run to end") from None
        self._file.seek(0)
        self._file.truncate()
        self._file.write(str(os.getpid()))
        self._file.flush()

    def release(self) -> None:
        if not self._file.closed:
            fcntl.flock(self._file, fcntl.LOCK_UN)
            self._file.close()
