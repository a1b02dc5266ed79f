"""Helpers for tests that start OS processes and wait on the ROS graph (never on sleeps)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent

MATCH_TIMEOUT_S = 10.0
# Discovery takes 0.05-0.2 s here, but about one run in ten waits for the next announcement (~3 s).
# How long a wait for a state gives up after (it then fails saying what it waited for). Not a
# bound on anything proven: a loaded machine is only slower (at a load average of 20 on the two
# cores, 500 lockstep samples of an in-process plant took 40 s here).
GIVE_UP_S = 120.0
# How long a whole process run of several phases (a conformance suite, a recording, a replay)
# gives up after: each of its phases gives up on its own, this only ends a hung test.
RUN_GIVE_UP_S = 3 * GIVE_UP_S


@dataclass(frozen=True)
class LockstepRecording:
    """One recorded lockstep run of the graph file's plant, controller and recorder.

    :ivar specs: the node specs as ``record_run`` left them (read-only for the tests).
    :ivar run_dir: holds ``bag/`` and ``logs/``.
    :ivar pulses: the controller parameters changed from its YAML.
    :ivar duration: mechanism time recorded [s].
    """

    specs: dict[str, Any]
    run_dir: Path
    pulses: dict[str, float]
    duration: float


# Larger first pulses than the default 0.5 N (+1.1 / -1.2 N, just above the minimal ones that
# rotate from rest): rotation after about 2.6 s instead of 7.2 s, so a short run holds the
# start-up, the hand-over to the law and many law updates after it.
LOCKSTEP_PULSES = {"pulse_positive": 1.1, "pulse_negative": -1.2}
LOCKSTEP_DURATION_S = 6.0


def wait_until(
    predicate: Callable[[], bool],
    timeout: float,
    step: Callable[[], None] | None = None,
    what: str = "condition",
) -> None:
    """Poll ``predicate`` (calling ``step`` between polls, e.g. a spin) until true or time out.

    :raises AssertionError: naming ``what`` when ``timeout`` seconds pass.
    """
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:.1f} s waiting for {what}")
        if step is not None:
            step()
        else:
            time.sleep(0.01)


def run_to_end(
    argv: Sequence[str],
    *,
    what: str,
    give_up: float = GIVE_UP_S,
    **kwargs: object,
) -> subprocess.CompletedProcess:
    """``subprocess.run(argv, **kwargs)`` for a child that has work to finish and nothing about
    time to prove: it gives up after ``give_up`` s (a loaded machine is only slower).

    :raises AssertionError: on give-up, naming ``what`` and quoting what the child printed.
    """
    try:
        return subprocess.run(list(argv), timeout=give_up, **kwargs)  # type: ignore[call-overload]
    except subprocess.TimeoutExpired as exc:
        out = [
            x.decode(errors="replace") if isinstance(x, bytes) else (x or "")
            for x in (exc.stdout, exc.stderr)
        ]
        raise AssertionError(
            f"gave up after {give_up:.0f} s waiting for {what}; it printed:\n{out[0][-2000:]}"
            f"\n--- stderr\n{out[1][-2000:]}"
        ) from None


class Process:
    """A child process of a test, killed (whole process group) when the test ends."""

    def __init__(
        self,
        argv: Sequence[str],
        env: dict[str, str] | None = None,
        cwd: Path | None = None,
        *,
        log: Path,
    ) -> None:
        # Output goes to a file, never a pipe: an unread pipe fills and blocks a 1 kHz node.
        self.argv = list(argv)
        self.log = log
        with open(log, "wb") as out:
            self.popen = subprocess.Popen(
                self.argv,
                env=env if env is not None else dict(os.environ),
                cwd=cwd,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )

    @property
    def pid(self) -> int:
        return self.popen.pid

    def send_signal(self, sig: int) -> None:
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, sig)

    def wait(self, timeout: float) -> int:
        return self.popen.wait(timeout=timeout)

    def wait_exit(self, what: str, give_up: float = RUN_GIVE_UP_S) -> int:
        """Wait for the process to end by itself (it has work to finish; no time is proven);
        return its exit code.

        :raises AssertionError: after ``give_up`` s, naming ``what`` and quoting its output.
        """
        try:
            return self.popen.wait(timeout=give_up)
        except subprocess.TimeoutExpired:
            raise AssertionError(
                f"gave up after {give_up:.0f} s waiting for {what} ({Path(self.argv[0]).name} "
                f"still running); it printed:\n"
                f"{self.output()[-4000:]}"
            ) from None

    def stop(self, sig: int = signal.SIGINT, timeout: float = 15.0) -> int:
        """Send ``sig``, wait up to ``timeout``, then SIGKILL; return the exit code."""
        if self.popen.poll() is None:
            self.send_signal(sig)
            try:
                self.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.send_signal(signal.SIGKILL)
                self.popen.wait(timeout=10)
        return self.popen.returncode

    def output(self) -> str:
        """Everything the process printed so far (stdout and stderr)."""
        return self.log.read_text(errors="replace")


def console_script(name: str) -> str:
    """Path of a console script installed in the project's venv."""
    return str(VENV_BIN / name)
