"""Fast DDS shared-memory files in /dev/shm: which exist, and removing the stale ones of a run."""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
from typing import List, Optional

SHM_DIR = Path("/dev/shm")


def fastdds_files() -> set:
    """Fast DDS shared-memory files (segments, port files, their semaphores and locks)."""
    try:
        return {f.name for f in SHM_DIR.iterdir() if "fastrtps" in f.name}
    except OSError:
        return set()


def mapped_by(pids) -> set:
    """Names of the Fast DDS /dev/shm files the live processes ``pids`` map now (gone ones: none)."""
    names = set()
    for pid in pids:
        try:
            text = Path(f"/proc/{pid}/maps").read_text(errors="replace")
        except OSError:
            continue
        for line in text.splitlines():
            if "/dev/shm/" in line and "fastrtps" in line:
                names.add(line.rsplit("/dev/shm/", 1)[1].split(" ")[0])
    return names


def _lock_held(path: Path) -> bool:
    """Fast DDS holds an exclusive flock on a segment's or port's ``_el`` file while its owner lives."""
    try:
        with open(path, "ab") as fh:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            fcntl.flock(fh, fcntl.LOCK_UN)
        return False
    except BlockingIOError:
        return True
    except OSError:
        return False


def stale_files(before: set, owned: Optional[set] = None) -> List[str]:
    """The Fast DDS files that appeared since ``before`` and that nobody uses any more (no other live
    process maps it and, for a file with an ``_el`` lock, that lock is free): what ``remove_stale``
    removes. Files of other live runs (another test worker's, a user's node) are never among them.

    ``owned``: only files the run's own processes were seen to map (``mapped_by``), and their
    ``_el`` locks. Without it, another run's file that exists but is not yet mapped (one being
    created, seen on a machine running other DDS jobs beside) would pass for stale.
    """
    me = str(os.getpid())
    # every other live process's Fast DDS files: the candidates are all Fast DDS files
    mapped = mapped_by(maps.parent.name for maps in Path("/proc").glob("[0-9]*/maps") if maps.parent.name != me)
    stale = []
    candidates = fastdds_files() - before
    if owned is not None:
        candidates &= set(owned) | {f"{name}_el" for name in owned}
    for name in sorted(candidates):
        if name in mapped:
            continue
        lock = SHM_DIR / (name if name.endswith(("_el", "_sl")) else f"{name}_el")
        if lock.exists() and _lock_held(lock):
            continue
        stale.append(name)
    return stale


def remove_stale(before: set, owned: Optional[set] = None) -> List[str]:
    """Remove the Fast DDS files that appeared since ``before`` and that nobody uses any more.

    Call it once every process of the run and this process's own DDS participant are gone. A
    candidate is stale when no other live process maps it and, for a file with an ``_el`` lock,
    when that lock is free (its owner is dead). This process may still map a dead node's segment
    (Fast DDS caches it): unlinking is safe, the mapping stays valid until exit. Returns the
    names removed.
    """
    stale = stale_files(before, owned)
    for name in stale:
        try:
            (SHM_DIR / name).unlink()
        except OSError:
            pass
    return stale
