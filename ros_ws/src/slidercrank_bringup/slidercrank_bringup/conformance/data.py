"""Checks of the samples' content over the observation window (contract §2): layout, ranges and
the kinematic relations between the joint values."""

from __future__ import annotations

from slidercrank_bringup.conformance import checks as chk
from slidercrank_bringup.conformance.checks import JointArrays, Verdict
from slidercrank_bringup.conformance.registry import clause
from slidercrank_bringup.conformance.suite import Suite
from slidercrank_interface import interface as itf


def _arrays(s: Suite) -> JointArrays:
    # Set by DATA-LAYOUT when it passed, which every other check here needs.
    assert s.window_arr is not None
    return s.window_arr


@clause("DATA-LAYOUT")
def data_layout(s: Suite) -> Verdict:
    """Also, when it passes, where the piston's values are and the window's joint arrays."""
    joints = (itf.CRANK_JOINT, itf.PISTON_JOINT)
    v = chk.layout(
        s.window_js,
        s.window_rods,
        joints,
        itf.ROD_LOAD_FRAME,
        int(s.tol("DATA-LAYOUT", "min_samples")),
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
