"""Checks of the publication timing over the observation window (contract §4): the DDS send
instants, realtime only (in lockstep the answering node sets the pace)."""

from __future__ import annotations

from slidercrank_bringup.conformance import checks as chk
from slidercrank_bringup.conformance.checks import Verdict
from slidercrank_bringup.conformance.observations import Context, Window
from slidercrank_bringup.conformance.registry import clause

_LOCKSTEP = "lockstep: the answering node sets the pace"


@clause("TIME-RATE", not_applicable_why=_LOCKSTEP)
def time_rate(ctx: Context, w: Window) -> Verdict:
    return chk.publication_rate(
        [m.source_ns for m in w.js], float(ctx.param("rate_hz")), ctx.tol("TIME-RATE", "rel")
    )


@clause("TIME-JITTER", not_applicable_why=_LOCKSTEP)
def time_jitter(ctx: Context, w: Window) -> Verdict:
    return chk.publication_jitter(
        [m.source_ns for m in w.js],
        float(ctx.param("rate_hz")),
        ctx.tol("TIME-JITTER", "p99_s"),
        ctx.tol("TIME-JITTER", "max_fraction_of_timeout") * float(ctx.param("command_timeout")),
    )
