"""Checks of the sample stamps over the observation window (contract §5)."""

from __future__ import annotations

from slidercrank_bringup.conformance import checks as chk
from slidercrank_bringup.conformance.checks import NS, Verdict
from slidercrank_bringup.conformance.registry import clause
from slidercrank_bringup.conformance.suite import Suite
from slidercrank_interface import interface as itf


def _js_stamps(s: Suite) -> list[int]:
    return [m.stamp_ns for m in s.window_js]


@clause("STAMP-PAIRED")
def stamp_paired(s: Suite) -> Verdict:
    return chk.stamps_paired(_js_stamps(s), [w.stamp_ns for w in s.window_rods])


@clause("STAMP-MONOTONIC")
def stamp_monotonic(s: Suite) -> Verdict:
    return chk.stamps_monotonic(
        {
            itf.TOPIC_JOINT_STATES: _js_stamps(s),
            itf.TOPIC_ROD_LOAD: [w.stamp_ns for w in s.window_rods],
        }
    )


@clause("STAMP-PERIOD")
def stamp_period(s: Suite) -> Verdict:
    key = "lockstep_abs_s" if s.mode == "lockstep" else "realtime_abs_s"
    return chk.stamp_period(_js_stamps(s), s.period_ns, round(s.tol("STAMP-PERIOD", key) * NS))


@clause("STAMP-CLOCK")
def stamp_clock(s: Suite) -> Verdict:
    if s.mode == "lockstep":
        clocks = None if s.read_only else list(s.probe.clock)
        return chk.stamp_clock_lockstep(_js_stamps(s), clocks, s.period_ns)
    return chk.stamp_clock_realtime(
        _js_stamps(s),
        [m.source_ns for m in s.window_js],
        s.tol("STAMP-CLOCK", "latency_max_s"),
        s.tol("STAMP-CLOCK", "offset_spread_fraction_of_timeout")
        * float(s.param("command_timeout")),
        live=not s.read_only,
    )
