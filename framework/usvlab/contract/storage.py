"""Safe file output: atomic writes, whole-folder swaps, folder locks, checked names.

A reader never sees a half-written file: it finds either the previous version or the new one.
Files get the permissions the user's umask gives a new file (as ``open`` would), not the
private mode of a temporary file.

Nothing is written or deleted outside the folder the user chose (the *output root*):

* a name that becomes a path goes through :func:`child_path` (one plain component, no ``..``,
  no separator, bounded);
* a symbolic link *below* the output root is never followed: a write or a folder swap whose
  path crosses one is refused (:func:`check_no_links`).  Links in the path the user typed
  (the root itself, its parents) are the user's and are followed;
* an atomic write replaces only a regular file: a device, a FIFO, a socket or a folder at the
  target is refused, and a symbolic link target is written through (the link stays a link);
* the output root is given as ``root``; without one, the outermost folder this process holds
  the lock of (:func:`folder_lock`) that contains the target is the root, and outside any
  locked folder a folder swap checks the target and its parent.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

from .errors import UsvlabError

#: Longest name (UTF-8 bytes) usvlab gives one file or folder: file systems allow 255, and a
#: temporary file beside it adds a prefix and a suffix to the name.
MAX_NAME_BYTES = 200
#: The name of the lock file :func:`folder_lock` keeps in a folder while it is in use.
LOCK_NAME = ".usvlab.lock"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _name_problem(name: object) -> str | None:
    """Why ``name`` cannot be one file or folder name (``None`` if it can)."""
    if not isinstance(name, str):
        return f"it is a {type(name).__name__}, not a string"
    if not name:
        return "it is empty"
    if "\0" in name:
        return "it holds a NUL character"
    if any(sep in name for sep in {"/", "\\", os.sep, os.altsep or "/"}):
        return "it holds a path separator"
    if name.startswith("."):
        return "it starts with '.' ('.', '..' and hidden names are refused)"
    if not name.isprintable():
        return "it holds a control or other non-printable character"
    try:
        size = len(os.fsencode(name))
    except UnicodeError:
        return "it cannot be encoded as a file name"
    if size > MAX_NAME_BYTES:
        return f"it is {size} bytes long (at most {MAX_NAME_BYTES})"
    return None


def check_name(name: str, what: str = "name") -> str:
    """``name`` if it can be one file or folder name as it is, else :class:`UsvlabError`.

    A name is refused if it is empty, holds a path separator or a NUL or a non-printable
    character, starts with ``.`` (so ``.`` and ``..`` too), or is longer than
    :data:`MAX_NAME_BYTES` bytes.

    Parameters
    ----------
    name
        The name to check.
    what
        What the name is, for the message (e.g. ``"scenario name from generator 'colreg'"``).

    Returns
    -------
    str
        ``name`` unchanged.

    Raises
    ------
    UsvlabError
        If ``name`` cannot be a file or folder name.
    """
    problem = _name_problem(name)
    if problem is not None:
        raise UsvlabError(f"{what} {str(name)[:60]!r} cannot be a file or folder name: {problem}")
    return name


def _is_link(path: Path) -> bool:
    try:
        return stat.S_ISLNK(os.lstat(path).st_mode)
    except (FileNotFoundError, NotADirectoryError):
        return False


def _link_error(path: Path, root: str | Path | None) -> UsvlabError:
    where = f"inside the output folder {root}" if root is not None else "in an output path"
    return UsvlabError(
        f"{path} is a symbolic link {where}: usvlab does not follow links there (it could write or "
        "delete files outside the folder); remove the link or choose another folder"
    )


def check_no_links(target: str | Path, root: str | Path | None = None) -> None:
    """Refuse a path that crosses a symbolic link below the output root.

    Parameters
    ----------
    target
        A path usvlab is about to write, create or replace.
    root
        The folder the user chose.  Every component of ``target`` below it (``target``
        included) must not be a link; ``root`` itself and its parents may be (they are the
        user's).  Without a root, ``target`` and its parent are checked.

    Raises
    ------
    UsvlabError
        If a checked component is a symbolic link, ``target`` is not inside ``root``, or a
        component below ``root`` is ``..``.
    """
    target = Path(target)
    if root is None:
        for p in (target, target.parent):
            if _is_link(p):
                raise _link_error(p, None)
        return
    root_abs, target_abs = Path(root).absolute(), target.absolute()
    n = len(root_abs.parts)
    if target_abs.parts[:n] != root_abs.parts:
        raise UsvlabError(f"{target} is not inside the output folder {root}")
    below = target_abs.parts[n:]
    if ".." in below:
        raise UsvlabError(f"{target}: '..' in a path inside the output folder {root}")
    p = root_abs
    for part in below:
        p = p / part
        if _is_link(p):
            raise _link_error(p, root)


def child_path(root: str | Path, *names: str) -> Path:
    """``root/names[0]/names[1]/...``, after checking every name and where the result lands.

    Use it for every name that becomes a path, whoever produced it (a scenario's name, a
    plugin's output, a variant label): each name must pass :func:`check_name`, no existing
    component below ``root`` may be a symbolic link, and the resolved result must lie inside
    the resolved ``root``.

    Parameters
    ----------
    root
        The output folder the path must stay in (it need not exist yet).
    names
        One file or folder name each.

    Returns
    -------
    Path
        ``root`` joined with ``names`` (not resolved).

    Raises
    ------
    UsvlabError
        If a name is not one plain file or folder name, or the path leaves ``root``.
    """
    root = Path(root)
    for name in names:
        check_name(name, f"the name under {root}")
    path = root.joinpath(*names)
    check_no_links(path, root)
    real_root, real = os.path.realpath(root), os.path.realpath(path)
    if real != real_root and not real.startswith(real_root.rstrip(os.sep) + os.sep):
        raise UsvlabError(f"{path} resolves to {real}, outside the output folder {root}")
    return path


def _kind(mode: int) -> str:
    for test, kind in (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISFIFO, "a named pipe (FIFO)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return kind
    return "not a regular file"


def file_target(target: str | Path) -> tuple[Path, bool]:
    """Where a write to ``target`` lands, and whether a regular file is there already.

    A symbolic link is written through: the result is the file it points to (the link stays a
    link).  Anything else than a regular file at that place is refused.

    Parameters
    ----------
    target
        The path to be written.

    Returns
    -------
    tuple[Path, bool]
        The path to replace (``target``, or what the link resolves to) and whether it exists.

    Raises
    ------
    UsvlabError
        If the target (or the link's target) is a folder, a device, a FIFO or a socket.
    """
    target = Path(target)
    final = Path(os.path.realpath(target)) if _is_link(target) else target
    try:
        mode = os.lstat(final).st_mode
    except (FileNotFoundError, NotADirectoryError):
        return final, False
    if not stat.S_ISREG(mode):
        via = f" (the link {target} points to {final})" if final != target else ""
        raise UsvlabError(
            f"{final} is {_kind(mode)}, not a regular file{via}: usvlab writes its outputs only to regular "
            "files (it would replace it); choose a file path"
        )
    return final, True


#: The folders this process holds the lock of (absolute); a forked worker keeps them (its
#: writes go into its parent's folders).
_LOCKED_FOLDERS: list[Path] = []


def _root_for(target: Path, root: str | Path | None) -> Path | None:
    """``root``, or the outermost locked folder that contains ``target`` (``None`` if none does)."""
    if root is not None:
        return Path(root)
    parts = target.absolute().parts
    inside = [f for f in _LOCKED_FOLDERS if parts[: len(f.parts)] == f.parts]
    return min(inside, key=lambda f: len(f.parts)) if inside else None


@contextmanager
def atomic_path(target: str | Path, *, root: str | Path | None = None) -> Iterator[Path]:
    """Yield a temporary path in ``target``'s folder; on success it replaces ``target``.

    The folder is created if needed.  If the body raises, the temporary file is removed and
    ``target`` is left as it was.

    Parameters
    ----------
    target
        The file to write.  If it exists it must be a regular file; a symbolic link outside
        the output root is written through (the file it points to is replaced in its own
        folder, the link stays).
    root
        The output folder the user chose (default: the outermost locked folder holding
        ``target``, see :func:`folder_lock`).  No component of ``target`` below it may be a
        symbolic link, ``target`` included.

    Raises
    ------
    UsvlabError
        If ``target`` is not a regular file (a folder, device, FIFO, socket), or crosses a
        symbolic link below the output root.
    """
    target = Path(target)
    base = _root_for(target, root)
    if base is not None:
        check_no_links(target, base)
    final, _ = file_target(target)
    if final == target:
        target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".tmp", dir=final.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        os.chmod(tmp_path, 0o666 & ~_umask())
        yield tmp_path
        _fsync(tmp_path)
        file_target(final)  # nothing else than a regular file appeared there meanwhile
        os.replace(tmp_path, final)
        _fsync(final.parent)
    finally:
        if _is_link(tmp_path) or tmp_path.exists():
            tmp_path.unlink()


def _fsync(path: Path) -> None:
    """Flush a file's or a folder's contents to disk (folders: their entries, after a rename)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def replaced_folder(target: str | Path, *, root: str | Path | None = None) -> Iterator[Path]:
    """Yield a fresh temporary folder beside ``target``; on success it replaces ``target`` whole.

    A reused output folder never keeps files of an earlier run next to a new one, and a folder
    holding a run's files always holds one complete run.  If the body raises, the temporary
    folder is removed and ``target`` is left as it was.

    Parameters
    ----------
    target
        The folder to replace; if it exists it must be a folder.  If it is the output root and
        a symbolic link, the folder it points to is replaced.
    root
        The output folder the user chose (default: the outermost locked folder holding
        ``target``, see :func:`folder_lock`; without one, ``target`` and its parent are
        checked).  No component of ``target`` below it may be a symbolic link.

    Raises
    ------
    UsvlabError
        If ``target`` crosses a symbolic link below the output root or is not a folder.
    """
    target = Path(target)
    check_no_links(target, _root_for(target, root))
    final = Path(os.path.realpath(target)) if _is_link(target) else target
    if os.path.lexists(final) and not stat.S_ISDIR(os.lstat(final).st_mode):
        raise UsvlabError(f"{final} is {_kind(os.lstat(final).st_mode)}, not a folder: usvlab replaces only folders there")
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".tmp", dir=final.parent))
    old = None
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        _fsync(tmp)
        if os.path.lexists(final):
            old = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".old", dir=final.parent))
            os.replace(final, old / "previous")
        os.replace(tmp, final)
        _fsync(final.parent)
    finally:
        if not _is_link(tmp) and tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
        if old is not None and not _is_link(old):
            shutil.rmtree(old, ignore_errors=True)


def _same_file(fd: int, path: Path) -> bool:
    """``path`` (not followed) is the file open as ``fd``."""
    try:
        now = os.lstat(path)
    except OSError:
        return False
    st = os.fstat(fd)
    return (now.st_ino, now.st_dev) == (st.st_ino, st.st_dev)


def _open_lock(lock: Path) -> int:
    """Open (or create) the lock file, refusing a link or anything but a regular file."""
    flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(lock, flags, 0o666)
    except OSError as exc:
        if _is_link(lock) or exc.errno in (errno.ELOOP, errno.EMLINK):
            raise UsvlabError(f"the lock file {lock} is a symbolic link: usvlab does not follow it; remove it") from None
        if exc.errno == errno.EISDIR:
            raise UsvlabError(f"the lock file {lock} is a folder, not a regular file; remove it") from None
        raise
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        raise UsvlabError(f"the lock file {lock} is {_kind(mode)}, not a regular file; remove it")
    return fd


@contextmanager
def folder_lock(folder: str | Path) -> Iterator[None]:
    """Hold the lock of an output folder for the body (a lock file ``.usvlab.lock`` inside it).

    The lock is on the open file (``flock``): it is released when the process ends, however it
    ends.  On release the lock file is removed (if it is still the file locked), so a folder
    holds no lock file once its command ends; a run's folder replaced whole when the run is
    saved leaves it with the previous folder.  While the lock is held, the folder is the output
    root of :func:`atomic_path` and :func:`replaced_folder` for the paths inside it.

    Raises
    ------
    UsvlabError
        If another process holds it (two runs never write into the same folder at once), or
        the lock file is a symbolic link or not a regular file.
    """
    import fcntl

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    lock = folder / LOCK_NAME
    for _ in range(100):
        fd = _open_lock(lock)
        _HELD_LOCKS.add(fd)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BaseException as exc:
            _HELD_LOCKS.discard(fd)
            os.close(fd)
            if isinstance(exc, BlockingIOError):
                raise UsvlabError(
                    f"the output folder {folder} is in use by another usvlab run (lock {lock}); "
                    "wait for it or choose another --out"
                ) from None
            raise
        if _same_file(fd, lock):
            break
        # the previous holder removed the file between our open and our lock: lock the new one
        _HELD_LOCKS.discard(fd)
        os.close(fd)
    else:  # pragma: no cover - only if the lock file is removed a hundred times in a row
        raise UsvlabError(f"could not lock the output folder {folder}: its lock file {lock} keeps disappearing")
    root = folder.absolute()
    _LOCKED_FOLDERS.append(root)
    try:
        yield
    finally:
        _LOCKED_FOLDERS.remove(root)
        _HELD_LOCKS.discard(fd)
        try:
            if _same_file(fd, lock):
                with suppress(OSError):
                    os.unlink(lock)  # while still locked: a waiting process then locks a new file
        finally:
            os.close(fd)


#: Descriptors of the folder locks this process holds (a forked worker closes its copies).
_HELD_LOCKS: set[int] = set()


def close_inherited_locks() -> None:
    """In a forked worker process: close the copies of the parent's lock descriptors.

    A ``flock`` lock lasts while any descriptor of it is open, so a worker that outlived its
    parent (killed with SIGKILL) would otherwise keep the parent's output folder locked.  The
    worker keeps its parent's output roots (:func:`atomic_path` checks its writes against them).
    """
    for fd in list(_HELD_LOCKS):
        with suppress(OSError):
            os.close(fd)
    _HELD_LOCKS.clear()


def write_new_file(path: str | Path, text: str) -> Path:
    """Create ``path`` (it must not exist, and is not followed if a link) holding ``text`` (UTF-8), flushed.

    For files in a fresh folder that :func:`replaced_folder` swaps into place whole: no
    temporary file and rename per file are needed there.

    Raises
    ------
    FileExistsError
        If something is at ``path`` already.
    """
    path = Path(path)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0), 0o666)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    return path


def atomic_write_text(target: str | Path, text: str, *, root: str | Path | None = None) -> Path:
    """Write ``text`` (UTF-8) to ``target`` atomically (see :func:`atomic_path`); returns ``target``."""
    with atomic_path(target, root=root) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(target)


def atomic_write_json(target: str | Path, data: Any, *, root: str | Path | None = None) -> Path:
    """Write ``data`` as indented JSON (no NaN) to ``target`` atomically; returns ``target``."""
    return atomic_write_text(target, json.dumps(data, indent=2, allow_nan=False) + "\n", root=root)
