"""Pulse laws (loop arithmetic of both laws), parameters and the controller object, no ROS."""

from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path

import pytest

from slidercrank_analysis.offline import open_loop_params
from slidercrank_controller.act_and_wait import PulseHeights, PulseLimits
from slidercrank_controller.control_params import DEFAULT_YAML, ControllerParams, parameter_specs
from slidercrank_controller.controller import ActAndWaitController
from slidercrank_controller.laws import (
    PaperConfig,
    PaperLaw,
    ResonanceConfig,
    ResonanceLaw,
    signed_axial_load,
)
from slidercrank_controller.turning_points import Side, TurningPoint
from slidercrank_interface.table import ParameterError, replaced, to_mapping
from slidercrank_model import kinematics
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.plant import PlantCore

R = 0.0221


def _tp(side: Side, x_p: float, rx: float, ry: float = 0.0) -> TurningPoint:
    target = R if side is Side.TDC else -R
    return TurningPoint(
        index=0,
        side=side,
        t=1.0,
        detected_t=1.0,
        x_p=x_p,
        theta=0.0,
        theta_dot=0.0,
        rod_load_x=rx,
        rod_load_y=ry,
        rod_load=math.hypot(rx, ry),
        position_error=x_p - target,
        period=0.2,
        frequency=5.0,
    )


H = PulseHeights(1.0, -1.2)


def test_paper_law_adjusts_the_pulse_launched_at_the_turning_point():
    law = PaperLaw(
        PaperConfig(k_position=3.0, k_load=1e-3, reference_load=1.0), PulseLimits(0.0, 5.0)
    )
    # BDC side, 4 mm short, |R| = 5 N: F+ += 3 * 0.004 - 1e-3 * (5 - 1) = 0.012 - 0.004.
    step = law.update(H, _tp(Side.BDC, -R + 0.004, 3.0, 4.0), rotating=False)
    assert step.heights.positive == pytest.approx(1.0 + 0.012 - 0.004, abs=1e-15)
    assert step.heights.negative == -1.2
    assert step.position_term_positive == pytest.approx(0.012)
    assert step.load_term_positive == pytest.approx(-0.004)
    assert step.position_term_negative == step.load_term_negative == 0.0
    assert step.load_signal == 5.0
    # TDC side, rotating (no shortfall), |R| = 0.5 N below the reference: the negative pulse
    # grows by 1e-3 * 0.5; "rotating" plays no part in the printed law.
    for rotating in (True, False):
        step = law.update(H, _tp(Side.TDC, R, 0.5), rotating=rotating)
        assert step.heights == PulseHeights(1.0, -(1.2 + 0.0005))
    # Clipping at the limits.
    tight = dataclasses.replace(law, limits=PulseLimits(0.9, 1.2))
    assert tight.update(H, _tp(Side.TDC, -R, 0.0), False).heights.negative == -1.2  # 1.2+0.13
    assert tight.update(H, _tp(Side.BDC, -R, 500.0), False).heights.positive == 0.9


def test_resonance_law_signed_load_and_pairing():
    config = ResonanceConfig(
        k_position=2.0, k_load=0.01, reference_load=0.0, position_margin=1e-3, max_step=0.05
    )
    law = ResonanceLaw(config, PulseLimits(0.0, 5.0))
    # Rotating, TDC: R_x = +2 N means the crank holds the piston out against the spring (too
    # slow, s = +2): the positive pulse, which drives the piston to TDC, grows by 0.01 * 2.
    step = law.update(H, _tp(Side.TDC, R, 2.0, -0.5), rotating=True)
    assert step.load_signal == 2.0
    assert step.heights == PulseHeights(1.0 + 0.02, -1.2)
    assert step.load_term_positive == pytest.approx(0.02) and step.position_term_positive == 0.0
    # Rotating, BDC: R_x = +1.5 N pushes the piston away from BDC: too fast (s = -1.5): the
    # negative pulse, which drives it to BDC, shrinks by 0.015.
    step = law.update(H, _tp(Side.BDC, -R, 1.5), rotating=True)
    assert step.load_signal == -1.5
    assert step.heights == PulseHeights(1.0, -(1.2 - 0.015))
    # A position error while rotating is ignored; a load while not rotating is too:
    # loop 1 = k_position (shortfall + margin) on the pulse towards this side.
    step = law.update(H, _tp(Side.TDC, R - 0.003, 10.0), rotating=False)
    assert step.heights.positive == pytest.approx(1.0 + 2.0 * (0.003 + 0.001), abs=1e-15)
    assert step.load_term_positive == 0.0
    # The step limit bounds a large error (far from resonance the loads grow as θ̇²).
    step = law.update(H, _tp(Side.BDC, -R, -40.0), rotating=True)  # s = +40: 0.4 -> 0.05
    assert step.heights.negative == pytest.approx(-(1.2 + 0.05))
    assert step.load_term_negative == pytest.approx(0.4)  # reported before the limit
    # The reference shifts the set point.
    ref = dataclasses.replace(law, config=dataclasses.replace(config, reference_load=0.5))
    assert ref.update(H, _tp(Side.TDC, R, 0.5), True).heights == H
    with pytest.raises(ParameterError, match=r"'max_step' = 0\.0 N must be greater than 0\.0 N"):
        dataclasses.replace(config, max_step=0.0)


def test_signed_axial_load_is_the_spring_load_minus_the_inertia_at_a_dead_centre():
    """s = k r - m_p |x_p''| θ̇² on the real plant's rod load at rotating dead centres."""
    p = PlantParams()
    plant = PlantCore(p, 0.0, 60.0)
    ctl = ActAndWaitController(open_loop_params(1.06, -1.14))
    s = plant.sample()
    checked = 0
    while plant.t < 2.0:
        force = ctl.step(s)
        for ev in ctl.last_events:
            tp = ev.turning_point
            x2 = abs(float(kinematics.d2x_p_dtheta2(tp.theta, p)))
            expected = p.k * abs(tp.x_p) - p.m_p * x2 * tp.theta_dot**2
            # Off the exact dead centre by up to one sample: the θ̈ and damping terms.
            assert signed_axial_load(tp) == pytest.approx(expected, abs=0.5)
            checked += 1
        s = plant.step(force)
    assert checked > 15


# ---- parameters -------------------------------------------------------------------------------


def test_yaml_file_holds_the_defaults_and_errors_name_key_value_and_limit(tmp_path: Path):
    assert ControllerParams.from_ros_yaml(DEFAULT_YAML) == ControllerParams()
    with pytest.raises(ParameterError, match=r"'k_load' = -1\.0 is below the minimum 0\.0"):
        ControllerParams(resonance=ResonanceConfig(k_load=-1.0))
    with pytest.raises(
        ParameterError, match=r"'resonance\.k_load' = -1\.0 is below the minimum 0\.0"
    ):
        ControllerParams.from_mapping({"resonance.k_load": -1.0})
    with pytest.raises(ParameterError, match=r"'law' = 'pid' is not one of 'resonance', 'paper'"):
        ControllerParams(law="pid")
    with pytest.raises(ParameterError, match=r"'pulse_positive' = 6\.0 N: .* pulse_max = 5\.0 N"):
        ControllerParams(pulse_positive=6.0)
    assert ControllerParams(mode="open_loop", pulse_positive=6.0).pulse_positive == 6.0
    with pytest.raises(ParameterError, match=r"'pulse_min' = 2\.0 N is above .* 1\.0 N"):
        ControllerParams(pulse_min=2.0, pulse_max=1.0, pulse_positive=1.0, pulse_negative=-1.0)
    with pytest.raises(ParameterError, match=r"'model\.r' = 0\.2 m must be below .* 'l' = 0\.127"):
        ControllerParams.from_mapping({"model": {"r": 0.2}})
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    resonance:\n      k_lod: 0.1\n", encoding="utf-8")
    with pytest.raises(ParameterError, match=r"unknown parameter 'resonance\.k_lod'"):
        ControllerParams.from_ros_yaml(bad)
    node_keys = tmp_path / "node.yaml"
    node_keys.write_text(
        "/**:\n  ros__parameters:\n    status_rate_hz: 5.0\n    paper.k_load: 0.002\n",
        encoding="utf-8",
    )
    assert ControllerParams.from_ros_yaml(node_keys).paper.k_load == 0.002
    wrong_type = tmp_path / "type.yaml"
    nested = "/**:\n  ros__parameters:\n    paper:\n      k_load: true\n"
    wrong_type.write_text(nested, encoding="utf-8")
    with pytest.raises(ParameterError, match=r"'paper\.k_load' = True has type bool"):
        ControllerParams.from_ros_yaml(wrong_type)


def test_every_parameter_has_description_unit_and_range():
    specs = list(parameter_specs())
    assert [s.name for s in specs] == list(to_mapping(ControllerParams()))
    for s in specs:
        assert s.description
        if s.type is float:
            assert s.min is not None and s.max is not None, s.name
        if s.type is str:
            assert s.choices, s.name


# ---- the controller object ------------------------------------------------------------------


def _closed_loop_forces(params: ControllerParams, steps: int) -> tuple[list[float], list]:
    plant = PlantCore(PlantParams(), 1.6)
    ctl = ActAndWaitController(params)
    s = plant.sample()
    forces, events = [], []
    for _ in range(steps):
        f = ctl.step(s)
        forces.append(f)
        events.extend(ctl.last_events)
        s = plant.step(f)
    return forces, events


def test_controller_is_deterministic_and_reset_restarts_it():
    a, ev_a = _closed_loop_forces(ControllerParams(), 6000)
    b, ev_b = _closed_loop_forces(ControllerParams(), 6000)
    assert a == b and ev_a == ev_b
    assert any(f > 0 for f in a) and any(f < 0 for f in a)
    # reset: the same controller object replays the same run.
    plant = PlantCore(PlantParams(), 1.6)
    ctl = ActAndWaitController(ControllerParams())
    for _ in range(2):
        ctl.reset()
        plant.reset(1.6)
        s = plant.sample()
        forces = []
        for _ in range(6000):
            forces.append(ctl.step(s))
            s = plant.step(forces[-1])
        assert forces == a


def test_status_and_events_carry_the_decisions():
    _, events = _closed_loop_forces(ControllerParams(), 4000)
    assert len(events) > 20
    for e in events:
        assert e.pulse_height_positive >= 0.0 >= e.pulse_height_negative
        assert e.rotating is False and e.direction == 0  # 4 s: still oscillating
    # Each turning point of the default law raises the pulse driving towards it (loop 1).
    for prev, e in itertools.pairwise(events):
        if e.turning_point.side is Side.TDC:
            assert e.pulse_height_positive > prev.pulse_height_positive
            assert e.pulse_height_negative == prev.pulse_height_negative
    ctl = ActAndWaitController(ControllerParams())
    st = ctl.status()
    assert st.mode == "closed_loop" and st.law == "resonance" and st.turning_points == 0
    assert math.isnan(st.position_error_bdc) and st.frequency == 0.0
    assert ActAndWaitController(open_loop_params(1.0, -1.1)).status().law == ""


def test_update_params_keeps_state_and_refuses_read_only_changes():
    ctl = ActAndWaitController(ControllerParams())
    plant = PlantCore(PlantParams(), 1.6)
    s = plant.sample()
    for _ in range(3000):
        s = plant.step(ctl.step(s))
    before = ctl.heights
    assert before != PulseHeights(0.5, -0.5)
    ctl.update_params(replaced(ctl.params, {"resonance.k_load": 0.004}))
    assert ctl.heights == before and ctl.params.resonance.k_load == 0.004
    ctl.update_params(dataclasses.replace(ctl.params, pulse_max=0.6))
    assert ctl.heights.positive <= 0.6 and ctl.heights.negative >= -0.6
    with pytest.raises(ValueError, match=r"read-only controller parameters .*: law"):
        ctl.update_params(dataclasses.replace(ctl.params, law="paper"))
