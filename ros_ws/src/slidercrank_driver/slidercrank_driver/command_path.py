"""The command path's rules without ROS: the sample grid, staleness, lockstep answers, and the
second-commander check (docs/contract.md §4, §5).

The loop thread feeds it what it took from the raw command subscription
(:mod:`slidercrank_driver.loop`): one call per command with the decoded fields, no message
object. Times: ``now_wall`` is ``time.monotonic()`` [s]; plant time is what the guard runs on
(simulated time in lockstep, monotonic seconds since sample 0 in realtime).
"""

from __future__ import annotations

import time

from slidercrank_interface.hardware import ActuatorGuard

PUBLISH_RING = 4096
"""Recent samples whose publish time is kept (an answer to an older one is stale)."""


class CommandPath:
    """The sample grid and what a command answering one of its samples does.

    :param guard: the actuator guard the commands go to (clamp, hold, watchdog).
    :param period_ns: the sample period on the stamp grid [ns].
    :param lockstep: simulated time paced by the answers (only the answer to the current
        sample counts) rather than the wall clock.
    """

    def __init__(self, guard: ActuatorGuard, period_ns: int, lockstep: bool) -> None:
        self.guard = guard
        self.period_ns = period_ns
        self.lockstep = lockstep
        self.k = 0
        """Index of the last published sample."""
        self.stamp_base_ns = 0
        """Stamp of sample 0 [ns] (0 in lockstep, the wall clock's time in realtime)."""
        self.t0_wall = 0.0
        """``time.monotonic()`` at sample 0 [s]."""
        self.answer_k = -1
        """Newest sample answered by a command (lockstep)."""
        self.latencies: list[float] = []
        """Sample-to-command latencies of the status window [s] (the status takes them)."""
        self.interleaved = 0
        """Commands whose sender sequence did not rise (status window): two senders interleave."""
        self._last_sequence = -1
        self._pub_k = [-1] * PUBLISH_RING
        self._pub_wall = [0.0] * PUBLISH_RING

    def begin(self, stamp_base_ns: int, t0_wall: float) -> None:
        """Sample 0 goes out now: the grid starts at ``stamp_base_ns`` [ns], ``t0_wall`` [s]."""
        self.k = 0
        self.stamp_base_ns = stamp_base_ns
        self.t0_wall = t0_wall

    def stamp_ns(self, k: int | None = None) -> int:
        """Stamp of sample ``k`` (default: the last published) [ns]: on the grid, exact."""
        return self.stamp_base_ns + (self.k if k is None else k) * self.period_ns

    def plant_now(self) -> float:
        """Plant time [s]: simulated time of the last sample (lockstep) or wall time since
        sample 0 (realtime; the monotonic clock before it)."""
        if self.lockstep:
            return self.k * self.period_ns / 1e9
        return time.monotonic() - self.t0_wall

    def published(self, now_wall: float) -> None:
        """Sample ``k`` was handed to the middleware at ``now_wall`` [s]."""
        slot = self.k % PUBLISH_RING
        self._pub_k[slot], self._pub_wall[slot] = self.k, now_wall

    def published_at(self, k: int) -> float | None:
        """Wall time sample ``k`` was published, if it is among the recent ones."""
        slot = k % PUBLISH_RING
        return self._pub_wall[slot] if 0 <= k <= self.k and self._pub_k[slot] == k else None

    @property
    def answered(self) -> bool:
        """Lockstep: the current sample has its answer."""
        return self.answer_k >= self.k

    def on_command(self, force: float, answered_ns: int, sequence: int, now_wall: float) -> None:
        """One command, in arrival order (the latest wins), with the lock held.

        Staleness: an answer is stale only if its sample went out longer ago than the command
        timeout both in wall time and in samples since, so a stall of this process (wall time
        passes, no samples) or its catch-up (samples pass quickly) does not make a prompt answer
        stale. A sample not (or no longer) known - not published yet, off the grid, more than
        :data:`PUBLISH_RING` samples back - makes the command stale. In lockstep only the answer
        to the current sample counts.

        :param force: the commanded force [N] (the guard rejects a non-finite one).
        :param answered_ns: ``sample_stamp`` of the command [ns].
        :param sequence: the sender's sequence number (rises by 1 per command).
        :param now_wall: ``time.monotonic()`` at reception [s].
        """
        if sequence <= self._last_sequence:
            self.interleaved += 1
        self._last_sequence = sequence
        k_answered, rest = divmod(answered_ns - self.stamp_base_ns, self.period_ns)
        published = self.published_at(k_answered) if rest == 0 else None
        age = (
            float("nan")
            if published is None
            else max(0.0, min(now_wall - published, (self.k - k_answered) * self.period_ns / 1e9))
        )
        current = k_answered == self.k
        if self.lockstep and not current:
            age = float("nan")
        self.guard.command(force, self.plant_now(), age)
        if published is not None:
            self.latencies.append(now_wall - published)
        if self.lockstep and current:
            self.answer_k = self.k


def stall_excuse(gap: float, period: float, threshold: float) -> float:
    """How much of a gap between two loop passes is not charged to the commander [s].

    A gap well beyond one period (``> threshold``) means this process (or a device call) was
    not run: no controller could have answered meanwhile, so the watchdog does not count that
    time, less the one period a pass takes anyway. Shorter gaps are charged in full (0).

    :param gap: wall time since the previous pass [s].
    :param period: the sample period [s].
    :param threshold: the stall threshold [s].
    """
    return gap - period if gap > threshold else 0.0
