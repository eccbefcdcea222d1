"""File writing for run directories: atomic writes, stale temp files, a directory lock.

* :func:`write_text_atomic` / :func:`write_json_atomic`: readers see the old or the new
  content, never a part (temp file in the same directory, flush, fsync, rename, fsync of
  the directory). Temp files are named ``.<name>.<pid>.<random>.tmp``.
* :func:`remove_stale_temp_files`: removes only temp files whose writer process is gone
  (a live writer's temp file is left alone, whoever asks).
* :class:`DirLock`: an exclusive ``flock`` on ``DIR/.lock`` that names its holder's PID;
  the kernel drops it when the holder exits, however it exits, so it never goes stale.

No file is opened through a symbolic link (:mod:`disinfect_env.files`): a symlinked
``.lock``, row or table is a :class:`SymlinkError` (an ``OSError``) naming the path, and
the file the link points to is left untouched.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import re
import sys
import time
from pathlib import Path
from typing import Any

from disinfect_env.files import SymlinkError, fsync_dir, open_nofollow
from disinfect_env.files import write_text_atomic as _write_text_atomic

__all__ = [
    "DirLock",
    "LockedError",
    "SymlinkError",
    "fsync_dir",
    "remove_stale_temp_files",
    "write_json_atomic",
    "write_text_atomic",
]

_TMP_RE = re.compile(r"^\..+\.(\d+)\.[^.]+\.tmp$")


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write a file so that readers see the old or the new content, never a part; a
    destination that is a symbolic link is a :class:`SymlinkError` naming it."""
    _write_text_atomic(path, text)


def write_json_atomic(path: str | os.PathLike, obj: Any) -> None:
    """:func:`write_text_atomic` of compact JSON (NaN and inf kept, as Python writes them)."""
    write_text_atomic(path, json.dumps(obj, separators=(",", ":")) + "\n")


def _alive(pid: int) -> bool:
    """True if process ``pid`` runs (a zombie, exited but not yet reaped, does not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat.rsplit(")", 1)[-1].split()[:1] != ["Z"]


def remove_stale_temp_files(directory: str | os.PathLike) -> list[Path]:
    """Remove the ``.*.tmp`` files of ``directory`` whose writer is no longer running (the
    PID in the name; a temp file without one, from the first version, counts as stale when
    older than a minute). Returns the removed paths."""
    removed = []
    now = time.time()
    for p in Path(directory).glob(".*.tmp"):
        m = _TMP_RE.match(p.name)
        try:
            if m is not None:
                pid = int(m.group(1))
                if pid == os.getpid() or _alive(pid):
                    continue
            elif now - p.stat().st_mtime < 60:
                continue
            p.unlink()
            removed.append(p)
        except OSError:
            continue
    return removed


class LockedError(RuntimeError):
    """Another process holds the directory lock."""

    def __init__(self, path: Path, pid: int | None) -> None:
        who = f"process {pid}" if pid else "another process"
        super().__init__(
            f"{path.parent} is in use by {who} (another `disinfect run`); wait for it to "
            "finish, or pass --wait to wait for it"
        )
        self.pid = pid


class DirLock:
    """Exclusive lock on a run directory (``DIR/.lock``, ``flock``), used as a context
    manager. ``wait=False`` raises :class:`LockedError` naming the holder's PID at once;
    ``wait=True`` blocks until the holder is done, saying once on stderr whom it waits for."""

    def __init__(self, directory: str | os.PathLike, wait: bool = False) -> None:
        self.path = Path(directory) / ".lock"
        self.wait = wait
        self._fd: int | None = None

    def holder(self) -> int | None:
        try:
            fd = open_nofollow(self.path, os.O_RDONLY)
            with os.fdopen(fd) as f:
                text = f.read().strip()
        except OSError:
            return None
        return int(text) if text.isdigit() else None

    def acquire(self) -> None:
        fd = open_nofollow(self.path, os.O_RDWR | os.O_CREAT)  # never through a link
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as e:
                if e.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise
                if not self.wait:
                    raise LockedError(self.path, self.holder()) from None
                pid = self.holder()
                who = f"process {pid}" if pid is not None else "another process"
                print(f"disinfect: {self.path.parent} is in use by {who}; waiting for it",
                      file=sys.stderr, flush=True)
                fcntl.flock(fd, fcntl.LOCK_EX)
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, 0)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> DirLock:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
