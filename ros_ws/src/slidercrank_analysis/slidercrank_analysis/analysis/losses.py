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
from slidercrank_interface.names import (
    TOPIC_ACTUATOR_COMMAND,
    TOPIC_JOINT_STATES,
    TOPIC_ROD_LOAD,
    TOPIC_TURNING_POINT,
)

#: ``slidercrank_msgs/PlantStatus.FAULT_*`` by value.
FAULT_NAMES = {1: "COMMAND_TIMEOUT", 2: "STATE_OUT_OF_RANGE", 3: "NON_FINITE_STATE"}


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
    """Messages in the bag stamped no later than that status (comparable with ``published``)."""
    lost: int | None
    """``published − recorded_until`` (None when unknown, or when the bag holds more than the
    publisher counted: then the counter does not describe the recorded stream)."""
    gaps: int | None
    """Messages missing inside the recorded sequence (stamps at the sample period, or sequence
    numbers); None when the topic has no regular sequence."""


def topic_counts(run: RunData) -> dict[str, TopicCount]:
    """Per-topic recorded counts against the publishers' counters.

    The plant counts every sample it published (``plant_status.samples_published``; its status
    is published right after the sample with the same stamp, so the samples stamped up to the
    status stamp are exactly those counted). The controller counts its commands
    (``controller_status.commands_sent``) and turning points. Topics without such a counter get
    ``published = None``.
    """
    ns = run.namespace.rstrip("/")
    js, rl = f"{ns}/{TOPIC_JOINT_STATES}", f"{ns}/{TOPIC_ROD_LOAD}"
    cmd, tp = f"{ns}/{TOPIC_ACTUATOR_COMMAND}", f"{ns}/{TOPIC_TURNING_POINT}"
    counters: dict[str, tuple[StatusArrays | None, str]] = {
        js: (run.plant_status, "samples_published"),
        rl: (run.plant_status, "samples_published"),
        cmd: (run.controller_status, "commands_sent"),
        tp: (run.controller_status, "turning_points"),
    }
    out: dict[str, TopicCount] = {}
    for topic, n in sorted(run.recorded.items()):
        status, key = counters.get(topic, (None, ""))
        stamps = run.topic_stamps.get(topic)
        published: int | None = None
        until = math.nan
        rec_until: int | None = None
        lost: int | None = None
        if status is not None and len(status) and key in status.fields:
            published = int(status.fields[key][-1])
            until = float(status.t[-1])
            if stamps is not None:
                limit = run.time_origin_ns + round(until * 1e9)
                rec_until = int(np.count_nonzero(stamps <= limit))
            else:
                rec_until = n
            # More recorded than counted cannot be a loss: a second publisher of the topic
            # (two plants) or a restarted one; the difference is no figure of anything.
            lost = published - rec_until if published >= rec_until else None
        gaps: int | None = None
        if topic == cmd and run.commands is not None and len(run.commands):
            seq = np.sort(run.commands.sequence)
            gaps = int(seq[-1] - seq[0] + 1 - np.unique(seq).size)
        elif topic in (js, rl) and stamps is not None and stamps.size > 1:
            gaps = _stamp_gaps(stamps)
        out[topic] = TopicCount(n, published, until, rec_until, lost, gaps)
    return out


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
    )
