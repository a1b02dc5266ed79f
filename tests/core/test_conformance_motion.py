"""Core tier: the direction clauses (ACT-DIRECTION, ENC-CONSISTENCY, ROD-LOAD-SENSOR) judged on
samples of the model itself, pulsed as the suite's actuation phase pulses, and on the same
samples with one mistake of a first rig driver each (no graph)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from slidercrank_bringup.conformance import motion
from slidercrank_bringup.conformance.contract import load_contract
from slidercrank_bringup.conformance.records import Geometry, JointArrays
from slidercrank_bringup.conformance.registry import BlockedError
from slidercrank_model.oscillation import rest_angle
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.plant import PlantCore

CONTRACT = load_contract()
P = PlantParams()
GEO = Geometry(P.r, P.l)
ACT = CONTRACT.clause("ACT-DIRECTION")
ENC = CONTRACT.clause("ENC-CONSISTENCY")
ROD = CONTRACT.clause("ROD-LOAD-SENSOR")


def _run(sign: float = 1.0) -> tuple[JointArrays, np.ndarray, list[tuple[float, int, int]]]:
    """The actuation phase on the model: 0.5 s near rest, +F and -F pulses each followed by
    free motion; ``sign`` multiplies the force the mechanism gets (-1: flipped drive). Returns
    the arrays, the rod load x and the pulses (force, last index before, last index of)."""
    core = PlantCore(P, rest_angle(P) + 0.01)
    force = ACT.tol("fraction_of_limit") * 5.0
    n_pulse = round(ACT.tol("pulse_s") * 1000)
    n_free = round(ACT.tol("free_s") * 1000)
    plan = [0.0] * 500
    pulses = []
    for f in (force, -force):
        pulses.append((f, len(plan), len(plan) + n_pulse))
        plan += [f] * n_pulse + [0.0] * n_free
    samples = [core.sample()] + [core.step(sign * f) for f in plan]
    arr = JointArrays(
        stamp_ns=np.arange(len(samples), dtype=np.int64) * 1_000_000,
        theta=np.array([s.theta for s in samples]),
        theta_dot=np.array([s.theta_dot for s in samples]),
        x_p=np.array([s.x_p for s in samples]),
        v_p=np.array([s.v_p for s in samples]),
        crank_effort=np.zeros(len(samples)),
        piston_effort=np.array([0.0, *plan]),  # what was commanded, flipped or not
    )
    return arr, np.array([s.rod_load_x for s in samples]), pulses


def _direction(arr: JointArrays, pulses: list[tuple[float, int, int]]):
    responses = [motion.pulse_response(arr, f, b, e, GEO) for f, b, e in pulses]
    return motion.actuation_direction(responses, ACT.tol("min_displacement_m"), GEO.r)


def _encoders(arr: JointArrays):
    return motion.encoder_consistency(
        arr, GEO, ENC.tol("difference_span_s"), ENC.tol("min_motion_rad"), ENC.tol("rate_rel")
    )


def _rod(arr: JointArrays, rod_x: np.ndarray):
    return motion.rod_load_sensor(
        arr,
        rod_x,
        GEO,
        ROD.tol("min_variation_n"),
        ROD.tol("min_excursion_m"),
        ROD.tol("min_accel_m_s2"),
        int(ROD.tol("min_turning_points")),
        ROD.tol("agree_fraction"),
    )


def test_the_model_pulsed_as_the_suite_pulses_passes_all_three():
    arr, rod_x, pulses = _run()
    for v in (_direction(arr, pulses), _encoders(arr), _rod(arr, rod_x)):
        assert v.ok, v.detail
    assert _rod(arr, rod_x).values["turning_points"] >= 3


def test_a_drive_that_flips_the_force_fails_the_direction_naming_it():
    arr, _, pulses = _run(sign=-1.0)
    v = _direction(arr, pulses)
    assert not v.ok
    assert "+2 N commanded (towards TDC (+x))" in v.detail
    assert "the actuator pushes the wrong way" in v.detail
    assert "towards BDC (-x)" in v.detail


def test_a_pulse_that_moves_nothing_is_blocked_not_passed():
    arr, _, pulses = _run()
    still = dataclasses.replace(arr, x_p=np.full_like(arr.x_p, arr.x_p[0]))
    still = dataclasses.replace(still, v_p=np.zeros_like(arr.v_p))
    with pytest.raises(BlockedError, match="too little motion to judge the direction"):
        _direction(still, pulses)


def test_an_encoder_counting_backwards_fails_naming_which_and_how():
    arr, _, _ = _run()
    v = _encoders(dataclasses.replace(arr, theta=-arr.theta))
    assert not v.ok
    assert "theta runs against theta_dot" in v.detail and "counts backwards" in v.detail
    v = _encoders(dataclasses.replace(arr, x_p=-arr.x_p, v_p=-arr.v_p))
    assert not v.ok and "counts positive towards BDC" in v.detail
    v = _encoders(dataclasses.replace(arr, theta_dot=arr.theta_dot * 180 / np.pi))
    assert not v.ok and "not the rate of theta in rad/s" in v.detail


def test_an_encoder_at_rest_is_blocked_with_how_little_it_moved():
    arr, _, _ = _run()
    n = 400
    rest = {f.name: np.full(n, getattr(arr, f.name)[0]) for f in dataclasses.fields(arr)}
    rest["stamp_ns"] = arr.stamp_ns[:n]
    with pytest.raises(BlockedError, match=r"the crank moved only 0 rad over 400 samples"):
        _encoders(JointArrays(**rest))


def test_a_dead_or_reversed_load_cell_fails():
    arr, rod_x, _ = _run()
    v = _rod(arr, np.zeros_like(rod_x))
    assert not v.ok and "constant at 0 N" in v.detail and "dead or unconnected" in v.detail
    v = _rod(arr, -rod_x)
    assert not v.ok
    assert "pointed along the piston's acceleration" in v.detail and "sign is flipped" in v.detail
