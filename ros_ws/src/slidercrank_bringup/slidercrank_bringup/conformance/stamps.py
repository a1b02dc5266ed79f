"""Checks of the sample stamps over the observation window (contract §5)."""

from __future__ import annotations

from slidercrank_bringup.conformance import checks as chk
from slidercrank_bringup.conformance.checks import NS, Verdict
from slidercrank_bringup.conformance.observations import Context, Window
from slidercrank_bringup.conformance.registry import clause
from slidercrank_interface import contract_qos as itf


def _js_stamps(w: Window) -> list[int]:
    return [m.stamp_ns for m in w.js]


@clause("STAMP-PAIRED")
def stamp_paired(ctx: Context, w: Window) -> Verdict:
    return chk.stamps_paired(_js_stamps(w), [r.stamp_ns for r in w.rods])


@clause("STAMP-MONOTONIC")
def stamp_monotonic(ctx: Context, w: Window) -> Verdict:
    return chk.stamps_monotonic(
        {
            itf.TOPIC_JOINT_STATES: _js_stamps(w),
            itf.TOPIC_ROD_LOAD: [r.stamp_ns for r in w.rods],
        }
    )


@clause("STAMP-PERIOD")
def stamp_period(ctx: Context, w: Window) -> Verdict:
    key = "lockstep_abs_s" if ctx.mode == "lockstep" else "realtime_abs_s"
    return chk.stamp_period(_js_stamps(w), ctx.period_ns, round(ctx.tol("STAMP-PERIOD", key) * NS))


@clause("STAMP-CLOCK")
def stamp_clock(ctx: Context, w: Window) -> Verdict:
    if ctx.mode == "lockstep":
        return chk.stamp_clock_lockstep(
            _js_stamps(w), None if w.clock_ns is None else list(w.clock_ns), ctx.period_ns
        )
    return chk.stamp_clock_realtime(
        _js_stamps(w),
        [m.source_ns for m in w.js],
        ctx.tol("STAMP-CLOCK", "latency_max_s"),
        ctx.tol("STAMP-CLOCK", "offset_spread_fraction_of_timeout")
        * float(ctx.param("command_timeout")),
        live=not ctx.read_only,
    )
