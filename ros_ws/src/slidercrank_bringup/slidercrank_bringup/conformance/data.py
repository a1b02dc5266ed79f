"""Checks of the samples' content over the observation window (contract §2): layout, ranges and
the kinematic relations between the joint values; each a function of the :class:`.Window`."""

from __future__ import annotations

from slidercrank_bringup.conformance import checks as chk
from slidercrank_bringup.conformance.checks import JointArrays, Verdict
from slidercrank_bringup.conformance.observations import Context, Window
from slidercrank_bringup.conformance.registry import BlockedError, clause
from slidercrank_interface import contract_qos as itf

JOINTS = (itf.CRANK_JOINT, itf.PISTON_JOINT)


def _arrays(w: Window) -> JointArrays:
    # Present whenever DATA-LAYOUT passed, which every other check here needs.
    if w.arrays is None:
        raise BlockedError("the window's joint values could not be read (DATA-LAYOUT)")
    return w.arrays


@clause("DATA-LAYOUT")
def data_layout(ctx: Context, w: Window) -> Verdict:
    """Too few samples fail when the driver sent too few (it fell silent while the suite was
    running, or its own samples_published counter shows no more); they leave the clause (and
    all that need it) not judged when the driver's counter shows it sent them and the suite,
    starved by the machine, did not take them.
    """
    min_samples = int(ctx.tol("DATA-LAYOUT", "min_samples"))
    v = chk.layout(w.js, w.rods, JOINTS, itf.ROD_LOAD_FRAME, min_samples)
    if not v.ok and (len(w.js) < min_samples or len(w.rods) < min_samples):
        lo, hi = w.span_ns
        published = chk.published_during(
            [(st.stamp_ns, st.counters["samples_published"]) for st in w.all_statuses], lo, hi
        )
        why = chk.shortfall_is_the_suites(
            len(w.js), len(w.rods), min_samples, w.driver_silent, published, w.max_stall_s
        )
        if why is not None:
            raise BlockedError(why)
        if published is not None:
            v = Verdict(
                False, f"{v.detail}; the driver's samples_published rose by {published}", v.values
            )
    return v


@clause("DATA-RANGE")
def data_range(ctx: Context, w: Window) -> Verdict:
    return chk.value_ranges(
        _arrays(w),
        w.rods,
        ctx.geometry,
        float(ctx.param("max_speed")),
        float(ctx.param("force_limit")),
        ctx.tol("DATA-RANGE", "x_p_margin_m"),
        ctx.tol("DATA-RANGE", "rod_load_max_n"),
    )


@clause("DATA-KINEMATICS-POSITION")
def data_kinematics_position(ctx: Context, w: Window) -> Verdict:
    return chk.kinematics_position(
        _arrays(w), ctx.geometry, ctx.tol("DATA-KINEMATICS-POSITION", "abs_m")
    )


@clause("DATA-KINEMATICS-VELOCITY")
def data_kinematics_velocity(ctx: Context, w: Window) -> Verdict:
    return chk.kinematics_velocity(
        _arrays(w),
        ctx.geometry,
        ctx.tol("DATA-KINEMATICS-VELOCITY", "abs_m_s"),
        ctx.tol("DATA-KINEMATICS-VELOCITY", "rel"),
    )
