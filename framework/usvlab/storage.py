"""Atomic file output: write to a temporary file beside the target, then rename it into place.

A reader never sees a half-written file: it finds either the previous version or the new one.
Files get the permissions the user's umask gives a new file (as ``open`` would), not the
private mode of a temporary file.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """Yield a temporary path in ``target``'s folder; on success it replaces ``target``.

    The folder is created if needed.  If the body raises, the temporary file is removed and
    ``target`` is left as it was.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        os.chmod(tmp_path, 0o666 & ~_umask())
        yield tmp_path
        _fsync(tmp_path)
        os.replace(tmp_path, target)
        _fsync(target.parent)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def _fsync(path: Path) -> None:
    """Flush a file's or a folder's contents to disk (folders: their entries, after a rename)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def replaced_folder(target: str | Path) -> Iterator[Path]:
    """Yield a fresh temporary folder beside ``target``; on success it replaces ``target`` whole.

    A reused output folder never keeps files of an earlier run next to a new one, and a folder
    holding a run's files always holds one complete run.  If the body raises, the temporary
    folder is removed and ``target`` is left as it was.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    old = None
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        _fsync(tmp)
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent))
            os.replace(target, old / "previous")
        os.replace(tmp, target)
        _fsync(target.parent)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


@contextmanager
def folder_lock(folder: str | Path) -> Iterator[None]:
    """Hold the lock of an output folder for the body (a lock file ``.usvlab.lock`` inside it).

    The lock is on the open file (``flock``): it is released when the process ends, however it
    ends.  A run's folder replaced whole when the run is saved leaves the lock file behind with
    the previous folder, so a finished run's folder holds no lock file.

    Raises
    ------
    UsvlabError
        If another process holds it: two runs never write into the same folder at once.
    """
    import fcntl

    from .errors import UsvlabError

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    lock = folder / ".usvlab.lock"
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
    _HELD_LOCKS.add(fd)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise UsvlabError(
                f"the output folder {folder} is in use by another usvlab run (lock {lock}); wait for it or choose another --out"
            ) from None
        yield
    finally:
        _HELD_LOCKS.discard(fd)
        os.close(fd)


#: Descriptors of the folder locks this process holds (a forked worker closes its copies).
_HELD_LOCKS: set[int] = set()


def close_inherited_locks() -> None:
    """In a forked worker process: close the copies of the parent's lock descriptors.

    A ``flock`` lock lasts while any descriptor of it is open, so a worker that outlived its
    parent (killed with SIGKILL) would otherwise keep the parent's output folder locked.
    """
    for fd in list(_HELD_LOCKS):
        with suppress(OSError):
            os.close(fd)
    _HELD_LOCKS.clear()


def atomic_write_text(target: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``target`` atomically; returns ``target``."""
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(target)


def atomic_write_json(target: str | Path, data: Any) -> Path:
    """Write ``data`` as indented JSON (no NaN) to ``target`` atomically; returns ``target``."""
    return atomic_write_text(target, json.dumps(data, indent=2, allow_nan=False) + "\n")
