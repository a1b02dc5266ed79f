"""Law 'seek', the exact switch-off of the profile and the pulse limits (issue 27), no ROS."""

from __future__ import annotations

import math

import pytest

from slidercrank_analysis import offline
from slidercrank_analysis.optimum import STEADY_CYCLES, TABLE1, distance
from slidercrank_controller.act_and_wait import ActAndWaitProfile, Phase, PulseHeights, PulseLimits
from slidercrank_controller.control_params import DEFAULT_YAML, ControllerParams
from slidercrank_controller.laws import ResonanceConfig, ResonanceLaw
from slidercrank_controller.seek import SeekConfig, SeekLaw
from slidercrank_controller.turning_points import Side, TurningPoint
from slidercrank_interface.table import replaced
from slidercrank_model.physical_params import PlantParams

X_MID = -1.94e-3


def test_exact_switch_off_holds_the_share_of_the_last_step_before_mid_stroke():
    exact = ActAndWaitProfile(X_MID, exact_switch_off=True)
    plain = ActAndWaitProfile(X_MID)
    for profile in (exact, plain):
        assert profile.update(-0.02, Side.BDC, 0.0, 1e-3) is Phase.LAUNCH_POSITIVE
        assert profile.fraction == 1.0
    # 0.2 mm before x_mid at 0.8 m/s: the next 1 ms step would cover 0.8 mm, a quarter of it
    # lies before x_mid.
    x = X_MID - 0.2e-3
    assert exact.update(x, None, 0.8, 1e-3) is Phase.LAUNCH_POSITIVE
    assert exact.fraction == pytest.approx(0.25)
    assert plain.update(x, None, 0.8, 1e-3) is Phase.LAUNCH_POSITIVE
    assert plain.fraction == 1.0
    # Past x_mid: the launch has ended, nothing is held.
    assert exact.update(X_MID + 0.6e-3, None, 0.8, 1e-3) is Phase.WAIT
    assert exact.fraction == 1.0
    # The negative launch, mirrored; far from x_mid the whole height.
    assert exact.update(0.02, Side.TDC, 0.0, 1e-3) is Phase.LAUNCH_NEGATIVE
    assert exact.update(0.005, None, -0.8, 1e-3) is Phase.LAUNCH_NEGATIVE
    assert exact.fraction == 1.0
    assert exact.update(X_MID + 0.4e-3, None, -0.8, 1e-3) is Phase.LAUNCH_NEGATIVE
    assert exact.fraction == pytest.approx(0.5)


def test_pulse_limits_check_and_clip_once():
    limits = PulseLimits(0.5, 2.0)
    assert limits.clip(PulseHeights(3.0, -0.1)) == PulseHeights(2.0, -0.5)
    assert limits.add(PulseHeights(1.0, -1.0), 5.0, -5.0) == PulseHeights(2.0, -0.5)
    assert limits.contains(0.5) and not limits.contains(2.01)
    with pytest.raises(ValueError, match=r"'pulse_min' = 2\.0 N is above the limit"):
        PulseLimits(2.0, 1.0)
    with pytest.raises(ValueError, match="0 <= pulse_min"):
        PulseLimits(-0.1, 1.0)
    assert ControllerParams(pulse_min=0.2, pulse_max=3.0).pulse_limits == PulseLimits(0.2, 3.0)


def _tp(side: Side, t: float, load: float, signed: float) -> TurningPoint:
    rx = signed if side is Side.TDC else -signed
    return TurningPoint(
        index=0,
        side=side,
        t=t,
        detected_t=t,
        x_p=0.0221 if side is Side.TDC else -0.0221,
        theta=0.0,
        theta_dot=30.0,
        rod_load_x=rx,
        rod_load_y=math.sqrt(max(0.0, load**2 - rx**2)),
        rod_load=load,
        position_error=0.0,
        period=0.2,
        frequency=5.0,
    )


def test_seek_finds_the_minimum_of_a_measured_cost_and_holds():
    # A cost J(s_ref) = 2 + 0.35 (s_ref + 0.8)^2, measured as the rod load (the cost of a cycle is
    # its peak + w x its larger turning-point load = (1 + w) x the load here); the inner loop has
    # settled (s = s_ref), so the search starts after the first half period.
    config = SeekConfig()
    law = SeekLaw(ResonanceLaw(ResonanceConfig(), PulseLimits(0.0, 5.0)), config)
    heights = PulseHeights(0.9, -1.3)
    amplitudes = []
    t = 0.0
    for k in range(2000):
        side = Side.BDC if k % 2 == 0 else Side.TDC
        ref = law.reference
        load = (2.0 + 0.35 * (ref + 0.8) ** 2) / (1.0 + config.turning_point_weight)
        heights = law.update(heights, _tp(side, t, load, ref), rotating=True).heights
        amplitudes.append(law.amplitude)
        t += 0.1
    assert law.holding and law.amplitude == 0.0
    assert law.estimate == pytest.approx(-0.8, abs=0.03)
    assert [p.amplitude for p in law.history] == [0.5, 0.25, 0.125]
    assert law.reference == law.estimate  # no dither once held
    assert amplitudes[-1] == 0.0 and max(amplitudes) == config.dither


@pytest.fixture(scope="module")
def seek_base() -> ControllerParams:
    return replaced(
        ControllerParams.from_ros_yaml(DEFAULT_YAML),
        {"law": "seek", "exact_switch_off": True, "startup": "energy"},
    )


def test_seek_converges_and_holds_on_table1(seek_base):
    res = offline.run(PlantParams(), seek_base, 40.0, cycles=STEADY_CYCLES)
    law = res.lockstep.controller.law  # type: ignore[union-attr]
    assert isinstance(law, SeekLaw) and law.holding
    f = res.figures
    assert f["rotating_at_end"] and f["rotation_losses"] == 0
    d = distance(f, TABLE1["cycle_peak"])
    assert d["cycle_peak_max_ratio"] <= 1.07
    assert f["rod_load_turning_points_max_n"] <= 1.2
    assert abs(d["frequency_error"]) <= 0.01
    # Held: the steady cycle peak barely varies (the launch-work jitter is gone).
    assert f["rod_load_cycle_peak_max_n"] - f["rod_load_cycle_peak_n"] < 0.1


def test_seek_converges_on_a_stiffer_heavier_mechanism(seek_base):
    # The controller keeps Table 1; the mechanism has k and m_p 5 % higher.
    plant = replaced(PlantParams(), {"k": 760.0 * 1.05, "m_p": 0.72 * 1.05})
    res = offline.run(plant, seek_base, 40.0, cycles=STEADY_CYCLES)
    law = res.lockstep.controller.law  # type: ignore[union-attr]
    assert isinstance(law, SeekLaw) and law.holding
    assert law.estimate != SeekConfig().initial_reference  # it searched
    f = res.figures
    assert f["rotating_at_end"] and f["rotation_losses"] == 0
    default = offline.run(
        plant,
        replaced(seek_base, {"law": "resonance", "exact_switch_off": False}),
        40.0,
        cycles=STEADY_CYCLES,
    ).figures
    assert f["rod_load_cycle_peak_max_n"] < default["rod_load_cycle_peak_max_n"]
    assert f["rod_load_cycle_peak_max_n"] - f["rod_load_cycle_peak_n"] < 0.1
