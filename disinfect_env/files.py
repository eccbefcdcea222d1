"""Writing files without following symbolic links: every file the project creates or
replaces goes through :func:`write_bytes_atomic` (or :func:`open_nofollow` for a file that
must stay in place, such as a lock).

* :func:`write_bytes_atomic` / :func:`write_text_atomic`: the content goes to a new temp
  file in the same directory (``.<name>.<pid>.<random>.tmp``, created with ``O_EXCL``, so
  never through a link), is flushed and fsynced, then renamed over the destination; readers
  see the old or the new content, never a part. A destination that is a symbolic link is a
  :class:`SymlinkError` naming it (the rename would replace the link, and a link in a
  results folder someone else supplied is not ours to replace).
* :func:`open_nofollow`: ``os.open`` with ``O_NOFOLLOW`` (and ``O_CREAT`` when asked); a
  symbolic link at the path is a :class:`SymlinkError` naming it, its target untouched.

SQLite and PostgreSQL open their files the same way: never through a link they did not
make. The lowest layer holds this module so that the env (renders, ROS maps), the agents
(saved policies) and the experiments (rows, tables, figures) share one implementation.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from pathlib import Path

__all__ = ["SymlinkError", "fsync_dir", "open_nofollow", "write_bytes_atomic",
           "write_text_atomic"]


class SymlinkError(OSError):
    """A file the project would create or replace is a symbolic link; it is not followed."""

    def __init__(self, path: str | os.PathLike) -> None:
        super().__init__(errno.ELOOP, "refusing to write through a symbolic link",
                         os.fspath(path))

    def __str__(self) -> str:
        return (f"{self.filename} is a symbolic link; refusing to follow it (remove the link "
                "to let the file be written)")


def _check_not_link(path: Path) -> None:
    if path.is_symlink():
        raise SymlinkError(path)


def fsync_dir(path: str | os.PathLike) -> None:
    """fsync a directory (its entries), ignoring file systems that refuse it."""
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def open_nofollow(path: str | os.PathLike, flags: int, mode: int = 0o644) -> int:
    """``os.open(path, flags | O_NOFOLLOW | O_CLOEXEC, mode)``; a link is a SymlinkError."""
    try:
        return os.open(path, flags | os.O_NOFOLLOW | os.O_CLOEXEC, mode)
    except OSError as e:
        if e.errno == errno.ELOOP or (e.errno == errno.EMLINK and Path(path).is_symlink()):
            raise SymlinkError(path) from None
        raise


def write_bytes_atomic(path: str | os.PathLike, data: bytes, mode: int = 0o644) -> None:
    """Write ``data`` to ``path`` atomically, never through a symbolic link (module doc)."""
    path = Path(path)
    _check_not_link(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp",
                               dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        _check_not_link(path)  # a link planted while we wrote
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    fsync_dir(path.parent)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """:func:`write_bytes_atomic` of UTF-8 text (newlines as given)."""
    write_bytes_atomic(path, text.encode("utf-8"))
