"""What the bag holds against what the publishers counted, and the plant loop's timing.

:func:`topic_counts` is the loss count of the report and of ``scripts/soak.py``;
:func:`timing_figures` summarises the plant's per-window statistics (``plant_status``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slidercrank_analysis.analysis.data import (
    EMPTY,
    FloatArray,
    IntArray,
    RunData,
    StatusArrays,
    max_or_nan,
    mean_or_nan,
)
from slidercrank_interface.hardware import Fault
from slidercrank_interface.names import (
    TOPIC_ACTUATOR_COMMAND,
    TOPIC_CLOCK,
    TOPIC_JOINT_STATES,
    TOPIC_PLANT_STATUS,
    TOPIC_ROD_LOAD,
    TOPIC_TURNING_POINT,
)

#: ``slidercrank_msgs/PlantStatus.FAULT_*`` by value.
#: The latched faults by value, from the one definition (``PlantStatus.FAULT_*`` = ``Fault``).
FAULT_NAMES = {int(f): f.name for f in Fault if f is not Fault.NONE}

EMPTY_STAMPS = np.zeros(0, np.int64)


@dataclass(frozen=True)
class TopicCount:
    """Messages of one topic: what the bag holds against what its publisher says it sent."""

    recorded: int
    """Messages in the bag."""
    published: int | None
    """The publisher's own count at its last status message (None: no counter for the topic)."""
    counted_until_s: float
    """Stamp of the status message that gave ``published`` [s] (NaN: none)."""
    recorded_until: int | None
    """Messages in the bag that ``published`` counts (stamped no later than that status, or
    numbered below the count)."""
    lost: int | None
    """``published − not_recorded_at_start − recorded_until``: holes after the bag's first
    message of the topic (None when unknown, or when the bag holds more than the publisher
    counted: then the counter does not describe the recorded stream)."""
    gaps: int | None
    """Messages missing inside the recorded sequence (stamps at the sample period, or sequence
    numbers); None when the topic has no regular sequence."""
    not_recorded_at_start: int | None = None
    """Messages sent before the bag's first message of the topic (the recorder started after
    the publisher): not recorded, and no loss; None when unknown."""
    counter: str = ""
    """Where ``published`` comes from ('' when the topic has no counter)."""


def topic_counts(run: RunData) -> dict[str, TopicCount]:
    """Per-topic recorded counts against the publishers' counters: the report's and the soak's.

    The plant counts every sample it published (``plant_status.samples_published``; its status
    is published right after the sample with the same stamp, so the samples stamped up to the
    status stamp are exactly those counted), and publishes one ``/clock`` tick per sample in
    lockstep and one status every few samples. The controller counts its commands
    (``controller_status.commands_sent``, numbered by ``sequence``) and turning points
    (``turning_points``, numbered by ``index``). A loss is a hole after the bag's first message
    of a topic; what was sent before it is counted apart (``not_recorded_at_start``), from the
    plant's sample grid (:attr:`RunData.plant_first_stamp_ns`) or the sender's numbering.
    Topics without such a counter get ``published = None``.
    """
    ns = run.namespace.rstrip("/")
    cns = (run.controller_namespace or run.namespace).rstrip("/")
    js, rl = f"{ns}/{TOPIC_JOINT_STATES}", f"{ns}/{TOPIC_ROD_LOAD}"
    pst = f"{ns}/{TOPIC_PLANT_STATUS}"
    cmd, tp = f"{cns}/{TOPIC_ACTUATOR_COMMAND}", f"{cns}/{TOPIC_TURNING_POINT}"
    grid = _SampleGrid.of(run, pst)
    before_samples = {t: grid.index(run.topic_stamps.get(t, EMPTY_STAMPS)[:1]) for t in (js, rl)}
    counters: dict[str, tuple[StatusArrays | None, str]] = {
        js: (run.plant_status, "samples_published"),
        rl: (run.plant_status, "samples_published"),
        TOPIC_CLOCK: (run.plant_status, "samples_published"),
        cmd: (run.controller_status, "commands_sent"),
        tp: (run.controller_status, "turning_points"),
    }
    out: dict[str, TopicCount] = {}
    for topic, n in sorted(run.recorded.items()):
        status, key = counters.get(topic, (None, ""))
        stamps = run.topic_stamps.get(topic)
        numbers = run.topic_sequences.get(topic)
        published: int | None = None
        until = math.nan
        rec_until: int | None = None
        before: int | None = None
        source = ""
        if topic == pst and grid.every and status is None:
            published, rec_until, before, until = grid.statuses(run, pst)
            source = f"one status per {grid.every} samples (the plant's sample grid)"
        elif status is not None and len(status) and key in status.fields:
            published = int(status.fields[key][-1])
            until = float(status.t[-1])
            source = f"{'plant' if status is run.plant_status else 'controller'}_status.{key}"
            if topic == TOPIC_CLOCK:
                # One tick per sample, announced before it: the bag's ticks are the samples'.
                before = before_samples.get(js)
                rec_until = min(n, published - (before or 0))
                source = f"one tick per sample ({source})"
            elif numbers is not None and numbers.size:
                rec_until = int(np.count_nonzero(numbers < published))
                before = int(numbers.min())
            elif stamps is not None:
                limit = run.time_origin_ns + round(until * 1e9)
                if pst in run.topic_stamps and status is run.plant_status:
                    limit = int(run.topic_stamps[pst][-1])
                rec_until = int(np.count_nonzero(stamps <= limit))
                before = before_samples.get(topic)
            else:
                rec_until = n
        lost: int | None = None
        if published is not None and rec_until is not None:
            # More recorded than counted cannot be a loss: a second publisher of the topic
            # (two plants) or a restarted one; the difference is no figure of anything.
            rest = published - (before or 0) - rec_until
            lost = rest if rest >= 0 else None
        gaps: int | None = None
        if topic == cmd and run.commands is not None and len(run.commands):
            seq = np.sort(run.commands.sequence)
            gaps = int(seq[-1] - seq[0] + 1 - np.unique(seq).size)
        elif topic in (js, rl) and stamps is not None and stamps.size > 1:
            gaps = _stamp_gaps(stamps)
        out[topic] = TopicCount(n, published, until, rec_until, lost, gaps, before, source)
    return out


@dataclass(frozen=True)
class _SampleGrid:
    """The plant's sample grid: first stamp, period and status spacing [ns] (0: unknown)."""

    first_ns: int | None
    dt_ns: int
    every: int

    @staticmethod
    def of(run: RunData, status_topic: str) -> _SampleGrid:
        ps = run.plant_status
        rate = ps.last("nominal_rate") if ps is not None else math.nan
        if run.plant_first_stamp_ns is None or not (math.isfinite(rate) and rate > 0.0):
            return _SampleGrid(None, 0, 0)
        dt_ns = round(1e9 / rate)
        st = run.topic_stamps.get(status_topic)
        every = 0
        if st is not None and st.size > 1:
            every = max(1, round(float(np.median(np.diff(st))) / dt_ns))
        return _SampleGrid(run.plant_first_stamp_ns, dt_ns, every)

    def index(self, stamps_ns: IntArray) -> int | None:
        """Sample index of the first stamp given (None: unknown or none given)."""
        if self.first_ns is None or not stamps_ns.size:
            return None
        return max(0, round((int(stamps_ns[0]) - self.first_ns) / self.dt_ns))

    def statuses(self, run: RunData, topic: str) -> tuple[int, int, int, float]:
        """Statuses published up to the last recorded sample, those recorded, those before the
        first recorded one, and the last one's time [s]: one after every ``every``-th sample."""
        st = run.topic_stamps[topic]
        ns = run.namespace.rstrip("/")
        sensor = (run.topic_stamps.get(f"{ns}/{t}") for t in (TOPIC_JOINT_STATES, TOPIC_ROD_LOAD))
        last = max([int(st[-1]), *(int(a[-1]) for a in sensor if a is not None and a.size)])
        k_last = self.index(np.asarray([last]))
        k_first = self.index(st[:1])
        assert k_last is not None and k_first is not None
        published = k_last // self.every + 1
        before = -(-k_first // self.every)
        return published, int(st.size), before, (int(st[-1]) - run.time_origin_ns) / 1e9


def _stamp_gaps(stamps: IntArray) -> int:
    """Missing messages of a regularly stamped stream (stamps at a fixed period)."""
    s = np.unique(stamps)
    if s.size < 2:
        return 0
    step = int(np.median(np.diff(s)))
    if step <= 0:
        return 0
    return int(np.sum(np.maximum(np.rint(np.diff(s) / step).astype(np.int64) - 1, 0)))


@dataclass(frozen=True)
class TimingFigures:
    """The plant loop's timing over the run, from ``plant_status`` (all times in s)."""

    clock_mode: str
    """'realtime' or 'lockstep' ('' when unknown)."""
    windows: int
    """Status windows summarised."""
    nominal_rate: float
    """Nominal sample rate [Hz]."""
    achieved_rate_mean: float
    """Mean achieved sample rate over the windows [Hz] (wall clock; lockstep runs slower)."""
    achieved_rate_min: float
    """Slowest window [Hz]."""
    jitter_p50: float
    """Median of the windows' period-jitter medians [s]."""
    jitter_p99: float
    """Largest of the windows' 99th percentiles [s]."""
    jitter_max: float
    """Largest period jitter [s]."""
    deadline_misses: int
    """Deadlines missed in total (realtime)."""
    latency_p50: float
    """Median of the windows' sample-to-command latency medians [s]."""
    latency_p99: float
    """Largest of the windows' 99th percentiles [s]."""
    latency_max: float
    """Largest sample-to-command latency [s]."""
    commands_received: int
    commands_rejected: int
    commands_clamped: int
    command_timeouts: int
    faults: int
    """Status windows with a latched fault."""
    first_fault_s: float
    """Stamp of the first status with a latched fault [s] (NaN: none)."""
    first_fault: str
    """That fault's name ('' when none), as ``slidercrank_msgs/PlantStatus.FAULT_*``."""
    fault_at_end: str
    """The fault latched at the last status ('' when clear)."""
    samples_dropped_by_controller: int
    """Samples the controller dropped (NaN, duplicate, out of order, unpaired); -1 unknown."""
    samples_skipped_by_controller: int = -1
    """Realtime: paired samples the controller stepped through but answered a newer one of the
    same wake-up instead (``controller_status.samples_skipped``); -1 unknown (or an older bag)."""
    command_publishers_max: int = -1
    """Most publishers of the command topic the plant saw in one status window (more than 1: a
    second commander, docs/contract.md); -1 unknown (a bag of a plant without the field)."""


def timing_figures(plant_status: StatusArrays | None, ctrl: StatusArrays | None) -> TimingFigures:
    """Summarise the plant's per-window timing statistics over the run.

    The first window is skipped when there are others: it spans start-up (discovery, the
    first command) and says nothing about the steady loop.
    """
    nan = math.nan
    dropped = int(ctrl.last("samples_dropped")) if ctrl is not None and len(ctrl) else -1
    skipped_last = ctrl.last("samples_skipped") if ctrl is not None and len(ctrl) else math.nan
    skipped = int(skipped_last) if math.isfinite(skipped_last) else -1
    if plant_status is None or len(plant_status) == 0:
        return TimingFigures("", 0, nan, nan, nan, nan, nan, nan, 0, nan, nan, nan, 0, 0, 0, 0, 0,
                             nan, "", "", dropped, skipped)  # fmt: skip
    f = plant_status.fields
    sl = slice(1, None) if len(plant_status) > 1 else slice(None)

    def col(name: str) -> FloatArray:
        c = f.get(name)
        return c[sl][np.isfinite(c[sl])] if c is not None else EMPTY

    def med(name: str) -> float:
        c = col(name)
        return float(np.median(c)) if c.size else nan

    def last_int(name: str) -> int:
        v = plant_status.last(name)
        return int(v) if math.isfinite(v) else 0

    rate = col("achieved_rate")
    # Every window (the first too): a second commander at start-up counts.
    publishers = f.get("command_publishers", EMPTY)
    fault = f.get("fault")
    faulted = np.flatnonzero(fault > 0) if fault is not None else np.zeros(0, np.int64)
    return TimingFigures(
        clock_mode=plant_status.text.get("clock_mode", ""),
        windows=int(rate.size),
        nominal_rate=plant_status.last("nominal_rate"),
        achieved_rate_mean=mean_or_nan(rate),
        achieved_rate_min=float(rate.min()) if rate.size else nan,
        jitter_p50=med("period_jitter_p50"),
        jitter_p99=max_or_nan(col("period_jitter_p99")),
        jitter_max=max_or_nan(col("period_jitter_max")),
        deadline_misses=last_int("deadline_misses"),
        latency_p50=med("command_latency_p50"),
        latency_p99=max_or_nan(col("command_latency_p99")),
        latency_max=max_or_nan(col("command_latency_max")),
        commands_received=last_int("commands_received"),
        commands_rejected=last_int("commands_rejected"),
        commands_clamped=last_int("commands_clamped"),
        command_timeouts=last_int("command_timeouts"),
        faults=int(faulted.size),
        first_fault_s=float(plant_status.t[faulted[0]]) if faulted.size else nan,
        first_fault=(
            FAULT_NAMES.get(int(fault[faulted[0]]), "?")
            if fault is not None and faulted.size
            else ""
        ),
        fault_at_end=FAULT_NAMES.get(int(fault[-1]), "?")
        if fault is not None and fault[-1]
        else "",
        samples_dropped_by_controller=dropped,
        samples_skipped_by_controller=skipped,
        command_publishers_max=int(publishers.max()) if publishers.size else -1,
    )
