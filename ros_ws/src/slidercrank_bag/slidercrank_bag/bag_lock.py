"""The live recorder's hold on its bag directory, so that recovery never touches a live bag.

A recorder takes an exclusive ``flock`` on the bag directory before the first file exists and
holds it until the process ends; the kernel drops it when the process dies, however it dies
(SIGKILL, power loss of the process), so a lock can never be stale. Beside it the recorder
writes the marker :data:`MARKER_NAME` (pid, process start, host, command) and removes it when
the bag was finished cleanly: a marker without the lock is what a recorder that died leaves,
and says which one it was. Recovery (:mod:`slidercrank_bag.recover`) takes the same lock,
so it refuses a bag that is still being written, and removes a stale marker once it is done.
"""

from __future__ import annotations

import contextlib
import datetime
import fcntl
import os
import platform
import shlex
import sys
from pathlib import Path

from slidercrank_bag.errors import BagError

MARKER_NAME = "recording.lock"


class BagLock:
    """An exclusive flock on a bag directory (see the module docstring)."""

    def __init__(self, bag_dir: Path, fd: int) -> None:
        self.bag_dir = bag_dir
        self._fd: int | None = fd

    @classmethod
    def acquire(cls, bag_dir: Path | str, *, purpose: str) -> BagLock:
        """Take the lock of ``bag_dir`` (an existing directory) without waiting.

        :param purpose: what the caller wants to do, for the message ("recover it").
        :raises BagError: when a live process holds it: naming the bag and the recorder.
        """
        d = Path(bag_dir)
        try:
            fd = os.open(d, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        except OSError as exc:
            raise BagError(f"cannot open the bag directory '{d}': {exc.strerror}") from exc
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            who = read_marker(d) or "another process"
            raise BagError(
                f"'{d}' is still being recorded ({who}): cannot {purpose}; stop the recorder "
                "first (SIGINT finishes the bag, recovery is for a recorder that died)"
            ) from None
        return cls(d, fd)

    def write_marker(self) -> None:
        """Write the marker saying which process records here (the recorder, once it holds)."""
        started = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        text = (
            f"pid {os.getpid()} on {platform.node()}, started {started}: {shlex.join(sys.argv)}\n"
        )
        (self.bag_dir / MARKER_NAME).write_text(text, encoding="utf-8")

    def remove_marker(self) -> None:
        """Remove the marker (the bag was finished, or a stale marker was dealt with)."""
        with contextlib.suppress(FileNotFoundError):
            (self.bag_dir / MARKER_NAME).unlink()

    def release(self) -> None:
        """Drop the lock (the marker stays unless removed)."""
        if self._fd is not None:
            os.close(self._fd)  # closing the last descriptor releases the flock
            self._fd = None

    def __enter__(self) -> BagLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def read_marker(bag_dir: Path | str) -> str:
    """The recorder marker's text (one line), "" when there is none."""
    try:
        return (Path(bag_dir) / MARKER_NAME).read_text(encoding="utf-8").strip()
    except OSError:
        return ""


def recording_holder(bag_dir: Path | str) -> str | None:
    """Who is recording into ``bag_dir`` now (the marker's text, or "another process"), None
    when no live process holds its lock (a finished bag, or one whose recorder died)."""
    d = Path(bag_dir)
    try:
        fd = os.open(d, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)  # shared: never blocks another reader
    except BlockingIOError:
        return read_marker(d) or "another process"
    finally:
        os.close(fd)
    return None
