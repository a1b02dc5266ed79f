"""Checks of the directions (contract §2, §6) over the actuation phase: force pulses from near
rest and the free motion after them (for a read-only source: the window's own motion). The
judgements are :mod:`.motion`'s."""

from __future__ import annotations

import numpy as np

from slidercrank_bringup.conformance import motion
from slidercrank_bringup.conformance.observations import Context, Motion
from slidercrank_bringup.conformance.records import Verdict
from slidercrank_bringup.conformance.registry import BlockedError, clause


@clause("ACT-DIRECTION")
def act_direction(ctx: Context, m: Motion) -> Verdict:
    if not m.settled:
        raise BlockedError(
            f"the mechanism did not come near rest before the pulses (|v_p| up to "
            f"{m.settle_v_p:.3g} m/s at 0 N): a pulse's response cannot be told from the motion"
        )
    missing = [p.force for p in m.pulses if p.last < 0]
    if missing:
        raise BlockedError(f"the pulse force {missing} never showed on the piston effort")
    responses = [
        motion.pulse_response(m.arrays, p.force, p.before, p.last, ctx.geometry) for p in m.pulses
    ]
    return motion.actuation_direction(
        responses,
        ctx.tol("ACT-DIRECTION", "min_displacement_m"),
        ctx.geometry.r,
        max_duration_s=2.0 * ctx.tol("ACT-DIRECTION", "pulse_s"),
    )


@clause("ENC-CONSISTENCY")
def enc_consistency(ctx: Context, m: Motion) -> Verdict:
    return motion.encoder_consistency(
        m.arrays,
        ctx.geometry,
        ctx.tol("ENC-CONSISTENCY", "difference_span_s"),
        ctx.tol("ENC-CONSISTENCY", "min_motion_rad"),
        ctx.tol("ENC-CONSISTENCY", "rate_rel"),
    )


@clause("ROD-LOAD-SENSOR")
def rod_load_sensor(ctx: Context, m: Motion) -> Verdict:
    cid = "ROD-LOAD-SENSOR"
    return motion.rod_load_sensor(
        m.arrays,
        np.asarray(m.rod_x, dtype=float),
        ctx.geometry,
        ctx.tol(cid, "min_variation_n"),
        ctx.tol(cid, "min_excursion_m"),
        ctx.tol(cid, "min_accel_m_s2"),
        int(ctx.tol(cid, "min_turning_points")),
        ctx.tol(cid, "agree_fraction"),
    )
