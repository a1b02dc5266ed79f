"""Checks of the samples' content over the observation window (contract §2): layout, ranges and
the kinematic relations between the joint values."""

from __future__ import annotations

from slidercrank_bringup.conformance import checks as chk
from slidercrank_bringup.conformance.checks import JointArrays, Verdict
from slidercrank_bringup.conformance.registry import BlockedError, clause
from slidercrank_bringup.conformance.suite import Suite
from slidercrank_interface import interface as itf


def _arrays(s: Suite) -> JointArrays:
    # Set by DATA-LAYOUT when it passed, which every other check here needs.
    assert s.window_arr is not None
    return s.window_arr


@clause("DATA-LAYOUT")
def data_layout(s: Suite) -> Verdict:
    """Also, when it passes, where the piston's values are and the window's joint arrays.

    Too few samples fail when the driver sent too few (it fell silent while the suite was
    running, or its own samples_published counter shows no more); they leave the clause (and
    all that need it) not judged when the driver's counter shows it sent them and the suite,
    starved by the machine, did not take them.
    """
    joints = (itf.CRANK_JOINT, itf.PISTON_JOINT)
    min_samples = int(s.tol("DATA-LAYOUT", "min_samples"))
    v = chk.layout(s.window_js, s.window_rods, joints, itf.ROD_LOAD_FRAME, min_samples)
    if not v.ok and (len(s.window_js) < min_samples or len(s.window_rods) < min_samples):
        lo, hi = s.window_span_ns
        published = chk.published_during(
            [(st.stamp_ns, st.counters["samples_published"]) for st in s.probe.status], lo, hi
        )
        why = chk.shortfall_is_the_suites(
            len(s.window_js),
            len(s.window_rods),
            min_samples,
            s.window_driver_silent,
            published,
            s.window_watch.max_stall_s,
        )
        if why is not None:
            raise BlockedError(why)
        if published is not None:
            v = Verdict(
                False, f"{v.detail}; the driver's samples_published rose by {published}", v.values
            )
    if v.ok:
        s.piston_i = s.window_js[0].names.index(itf.PISTON_JOINT)
        s.window_arr = chk.joint_arrays(s.window_js, joints)
    return v


@clause("DATA-RANGE")
def data_range(s: Suite) -> Verdict:
    return chk.value_ranges(
        _arrays(s),
        s.window_rods,
        s.geometry,
        float(s.param("max_speed")),
        float(s.param("force_limit")),
        s.tol("DATA-RANGE", "x_p_margin_m"),
        s.tol("DATA-RANGE", "rod_load_max_n"),
    )


@clause("DATA-KINEMATICS-POSITION")
def data_kinematics_position(s: Suite) -> Verdict:
    return chk.kinematics_position(
        _arrays(s), s.geometry, s.tol("DATA-KINEMATICS-POSITION", "abs_m")
    )


@clause("DATA-KINEMATICS-VELOCITY")
def data_kinematics_velocity(s: Suite) -> Verdict:
    return chk.kinematics_velocity(
        _arrays(s),
        s.geometry,
        s.tol("DATA-KINEMATICS-VELOCITY", "abs_m_s"),
        s.tol("DATA-KINEMATICS-VELOCITY", "rel"),
    )
