"""The shared-memory files a killed Fast DDS participant leaves in /dev/shm, and their removal.

Fast DDS's shared-memory transport keeps each participant's segment in ``/dev/shm`` as
``fastrtps_<id>`` beside a lock file ``fastrtps_<id>_el`` that its owner holds with ``flock``
for as long as it lives (a port ``fastrtps_port<N>`` likewise, with ``sem.fastrtps_port<N>
_mutex``).  A process that exits cleanly removes them; a killed one cannot, so a machine that
runs many tests or runs with killed nodes collects them.  A lock that can be taken is a lock
nobody holds: its files belong to a dead process and can go, which is what Fast DDS's own
``fastdds shm clean`` decides the same way.  Files whose lock is held are never touched.

Public API
----------
clean_dead_segments(directory="/dev/shm") -> list of the names removed
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

__all__ = ["clean_dead_segments", "SHM_DIR"]

#: Where Fast DDS keeps its shared-memory files on Linux.
SHM_DIR = Path("/dev/shm")
_PREFIX = "fastrtps_"
_LOCK_SUFFIX = "_el"


def _held(lock: Path) -> bool:
    """True when a live process holds ``lock`` (or it cannot be checked: then it is kept)."""
    try:
        fd = os.open(lock, os.O_RDONLY)
    except OSError:
        return True
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return True
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    finally:
        os.close(fd)


def clean_dead_segments(directory: str | os.PathLike = SHM_DIR) -> list[str]:
    """Remove the Fast DDS segments of dead processes from ``directory``; returns the names
    of the files removed (none when the directory does not exist)."""
    folder = Path(directory)
    if not folder.is_dir():
        return []
    removed = []
    for lock in sorted(folder.glob(f"{_PREFIX}*{_LOCK_SUFFIX}")):
        segment = lock.name[:-len(_LOCK_SUFFIX)]
        if _held(lock):
            continue
        for name in (segment, f"sem.{segment}_mutex", lock.name):
            try:
                (folder / name).unlink()
                removed.append(name)
            except FileNotFoundError:
                pass
            except OSError:
                break  # not ours to remove (another user's): leave the rest as it is
    return removed
