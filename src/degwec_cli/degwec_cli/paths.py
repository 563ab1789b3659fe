"""Output paths of the command line: checked before the work starts, written whole or not at all.

Every ``degwec`` command that writes a file or a directory checks the path an option names
before it runs anything (:func:`check_file`, :func:`check_dir`).  The check leaves nothing
behind (it makes and removes one probe file in the nearest existing directory, the only test
of write permission that also holds for root).  A path that cannot be created (a regular file
where a directory is needed, no permission, a read-only file system ...) is refused with one
line naming the option, the path and the reason (:class:`OutputError`, exit status 2).  Single
files are then written through a temporary file next to them and renamed into place
(:func:`replacing`), so that a failed write leaves neither a truncated file nor the
directories made for it (exit status 1).

``degwec`` (:mod:`degwec_cli.main`) turns an :class:`OutputError` that reaches it into that
one line, so a command may simply let it propagate.

The files of an output directory are written in place, an OSError becoming the same one line
(:func:`writing_into`, exit status 1).

Public API: :class:`OutputError`, :func:`check_file`, :func:`check_dir`, :func:`replacing`,
:func:`writing_into`, :func:`reason`.
"""

from __future__ import annotations

import contextlib
import errno
import os
from pathlib import Path
from typing import Iterator

__all__ = ["OutputError", "check_file", "check_dir", "replacing", "writing_into", "reason",
           "USAGE_STATUS", "FAILURE_STATUS"]

#: Exit status of a path refused before the work (a usage error, like argparse's).
USAGE_STATUS = 2
#: Exit status of a write that failed after the work.
FAILURE_STATUS = 1

_REASONS = {
    errno.EACCES: "permission denied",
    errno.EPERM: "permission denied",
    errno.EROFS: "read-only file system",
    errno.ENOSPC: "no space left on device",
    errno.EDQUOT: "disk quota exceeded",
    errno.ENOTDIR: "a path component is not a directory",
    errno.EISDIR: "is a directory",
    errno.ENAMETOOLONG: "file name too long",
    # Inside a directory that exists, ENOENT means the file system takes no new entries
    # (e.g. /proc).
    errno.ENOENT: "the file system there does not allow new files",
}


class OutputError(Exception):
    """An output path that cannot be created or written; ``str()`` is the one-line message.

    ``status`` is the exit status the command should end with: 2 when the path was refused
    before any work, 1 when a write failed afterwards.
    """

    def __init__(self, message: str, status: int = USAGE_STATUS) -> None:
        super().__init__(message)
        self.status = status


def reason(exc: OSError) -> str:
    """Short lower-case reason of an OSError (``permission denied``, ...)."""
    if exc.errno in _REASONS:
        return _REASONS[exc.errno]
    return (exc.strerror or str(exc)).lower()


def _label(option: str, path: Path) -> str:
    return f"{option} {path}" if option else str(path)


def _nearest_existing(path: Path) -> Path:
    """``path`` or its closest ancestor that exists (``.`` for a relative path)."""
    current = path
    while not (current.exists() or current.is_symlink()):
        parent = current.parent
        if parent == current:
            break
        current = parent
    return current


def _probe_writable(directory: Path, option: str, path: Path) -> None:
    """Create and remove a file in ``directory``: the one test that also holds for root."""
    probe = directory / f".degwec-probe-{os.getpid()}"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        return  # a leftover of a killed process of the same pid: the directory is writable
    except OSError as exc:
        where = "" if directory == path else f" in {directory}"
        raise OutputError(f"{_label(option, path)}: cannot be created: "
                          f"{reason(exc)}{where}") from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)


def _check(path: str | os.PathLike, option: str, directory: bool) -> Path:
    out = Path(path)
    if not str(path):
        raise OutputError(f"{_label(option, out)}: empty path: expected a "
                          f"{'directory' if directory else 'file'} name")
    existing = _nearest_existing(out)
    if existing == out:
        if directory and not out.is_dir():
            raise OutputError(f"{_label(option, out)}: exists as a file: expected a "
                              "directory (new or existing)")
        if not directory and out.is_dir():
            raise OutputError(f"{_label(option, out)}: is a directory: expected a file name")
        _probe_writable(out if directory else out.parent, option, out)
        return out
    if not existing.is_dir():
        raise OutputError(f"{_label(option, out)}: cannot be created: {existing} is a file, "
                          "not a directory")
    _probe_writable(existing, option, out)
    return out


def check_file(path: str | os.PathLike, option: str = "") -> Path:
    """Refuse an output file that cannot be created; leaves nothing behind.

    Raises :class:`OutputError` (status 2) naming ``option``, the path and the reason when
    the path is a directory, lies under a regular file or in a directory that takes no new
    file.  An existing file is accepted (it will be replaced).
    """
    return _check(path, option, directory=False)


def check_dir(path: str | os.PathLike, option: str = "") -> Path:
    """Refuse an output directory that cannot be created or written; leaves nothing behind.

    Raises :class:`OutputError` (status 2) when the path exists as a file, lies under a
    regular file, or where no new entry can be made.
    """
    return _check(path, option, directory=True)


def _inside(path: Path, directory: Path) -> bool:
    """Whether ``path`` is ``directory``, lies in it, or is one of the directories above it
    that a write into it creates."""
    p, d = Path(os.path.abspath(path)), Path(os.path.abspath(directory))
    return p == d or d in p.parents or p in d.parents


def _make_parents(directory: Path) -> list[Path]:
    """``mkdir -p directory``; returns the directories it made, outermost first."""
    missing: list[Path] = []
    current = directory
    while not current.exists() and current.parent != current:
        missing.append(current)
        current = current.parent
    made: list[Path] = []
    try:
        for d in reversed(missing):
            d.mkdir()
            made.append(d)
    except FileExistsError:
        pass
    except BaseException:
        _remove_dirs(made)
        raise
    return made


def _remove_dirs(made: list[Path]) -> None:
    for d in reversed(made):
        with contextlib.suppress(OSError):
            d.rmdir()


@contextlib.contextmanager
def replacing(path: str | os.PathLike, option: str = "") -> Iterator[Path]:
    """Write a file in one piece: yields a temporary path next to ``path`` to write to.

    When the block ends normally the temporary file replaces ``path``; when it raises, the
    temporary file and the directories made for it are removed, and an OSError becomes an
    :class:`OutputError` (status 1) naming ``option``, the path and the reason.  The file gets
    the usual permissions (umask), like one written directly.
    """
    out = Path(path)
    parent = out.parent
    tmp = parent / f".{out.name}.{os.getpid()}.tmp"
    made: list[Path] = []
    try:
        made = _make_parents(parent)
        # Created here with mode 0o666 so that the umask applies as for a direct write.
        os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666))
        yield tmp
        os.replace(tmp, out)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        _remove_dirs(made)
        if isinstance(exc, OSError):
            raise OutputError(f"{_label(option, out)}: cannot be written: {reason(exc)}",
                              status=FAILURE_STATUS) from None
        raise


@contextlib.contextmanager
def writing_into(directory: str | os.PathLike, option: str = "") -> Iterator[Path]:
    """Write the files of an output directory (already checked with :func:`check_dir`):
    an OSError in the block becomes an :class:`OutputError` (status 1) naming ``option``, the
    directory, the file and the reason."""
    out = Path(directory)
    try:
        yield out
    except OSError as exc:
        if exc.filename and not _inside(Path(os.fsdecode(exc.filename)), out):
            raise  # not a write into the directory (e.g. reading an input): not ours
        name = f" {exc.filename}" if exc.filename else ""
        raise OutputError(f"{_label(option, out)}: cannot write{name}: {reason(exc)}",
                          status=FAILURE_STATUS) from None
