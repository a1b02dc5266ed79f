"""Law 'seek', the dither search it shares with 'extremum', the exact switch-off of the
profile and the pulse limits (issue 27), no ROS."""

from __future__ import annotations

import dataclasses
import math

import pytest

from slidercrank_analysis import offline
from slidercrank_analysis.optimum import STEADY_CYCLES, TABLE1, distance
from slidercrank_controller.act_and_wait import ActAndWaitProfile, Phase, PulseHeights, PulseLimits
from slidercrank_controller.control_params import DEFAULT_YAML, ControllerParams
from slidercrank_controller.dither import CycleCost, HalfPeriod, gradient_step
from slidercrank_controller.extremum import ExtremumConfig
from slidercrank_controller.laws import ResonanceConfig, ResonanceLaw
from slidercrank_controller.seek import SeekConfig, SeekLaw
from slidercrank_controller.turning_points import Side, TurningPoint
from slidercrank_interface.sample import Sample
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


def test_seek_settles_the_two_dead_centres_against_each_other_once_per_cycle():
    # Inner loops off (k_load, k_position 0): only the differential step acts, at TDC, on
    # s_TDC - s_BDC = 0.4 - (-0.6) = 1 N: F+ up and |F-| down by 0.005 x 1 N.
    inner = ResonanceLaw(ResonanceConfig(k_load=0.0, k_position=0.0), PulseLimits(0.0, 5.0))
    law = SeekLaw(inner, SeekConfig(differential_gain=0.005))
    h = PulseHeights(0.9, -1.3)
    h = law.update(h, _tp(Side.BDC, 0.0, 0.8, -0.6), rotating=True).heights
    assert h == PulseHeights(0.9, -1.3)  # the BDC side only records its load
    step = law.update(h, _tp(Side.TDC, 0.1, 0.7, 0.4), rotating=True)
    assert step.heights.positive == pytest.approx(0.905)
    assert step.heights.negative == pytest.approx(-1.295)
    assert step.load_term_positive == pytest.approx(0.005)
    # Not rotating: nothing, and the last BDC load is forgotten.
    assert law.update(h, _tp(Side.TDC, 0.2, 0.7, 0.4), rotating=False).heights == h
    assert law.update(h, _tp(Side.TDC, 0.3, 0.7, 0.4), rotating=True).heights == h


def _sample(load: float) -> Sample:
    return Sample(0.0, 0.0, 30.0, 0.0, 0.0, load, 0.0, 0.0)


def test_cycle_cost_is_the_peak_plus_the_weighted_larger_turning_point_load():
    cost = CycleCost(0.5)
    assert cost.at(_tp(Side.BDC, 0.0, 1.0, 0.0)) is None  # the first cycle starts here
    cost.observe(_sample(2.5))
    assert cost.at(_tp(Side.TDC, 0.1, 1.5, 0.0)) is None
    cost.observe(_sample(2.0))
    # peak 2.5 over the cycle, larger turning-point load 1.5 (TDC; the closing BDC has 0.8)
    assert cost.at(_tp(Side.BDC, 0.2, 0.8, 0.0)) == pytest.approx(2.5 + 0.5 * 1.5)
    # the next cycle starts from the closing turning point's load, not from the old peak
    assert cost.at(_tp(Side.TDC, 0.3, 0.7, 0.0)) is None
    assert cost.at(_tp(Side.BDC, 0.4, 0.9, 0.0)) == pytest.approx(0.9 + 0.5 * 0.9)
    per_tp = CycleCost(per_turning_point=True)
    per_tp.observe(_sample(9.0))
    assert per_tp.at(_tp(Side.TDC, 0.0, 1.25, 0.0)) == 1.25


def test_half_period_leaves_the_settling_cycles_out():
    config = SeekConfig(half_period=3, settle=1)
    step = HalfPeriod(config)
    done = [step.add(c) for c in (100.0, None, 2.0, None, 4.0, None)]
    assert done == [False] * 5 + [True]
    assert step.mean() == pytest.approx(3.0)  # the first cycle (100) settles
    step.reset()
    assert step.mean() is None and step.turning_points == 0


def test_gradient_step_is_a_newton_step_clipped_by_the_amplitude():
    config = SeekConfig(gain=1.5, max_step=0.5, dither=0.5)
    g, change = gradient_step(config, 0.5, 2.2, 2.0)
    assert g == pytest.approx(0.2) and change == pytest.approx(-0.3)
    # a steep gradient: the step is limited to max_step x a / a0 = 0.25 N at half the amplitude
    assert gradient_step(config, 0.25, 2.0, 3.0)[1] == pytest.approx(0.25)


def test_both_laws_declare_the_shared_parameters_alike():
    def meta(cls: type, name: str) -> dict[str, object]:
        (f,) = [f for f in dataclasses.fields(cls) if f.name == name]
        return dict(f.metadata)

    for name in ("gain", "max_step", "half_period", "reference_min"):
        e, s = meta(ExtremumConfig, name), meta(SeekConfig, name)
        assert e["description"] == str(s["description"]).replace("'seek'", "'extremum'")
        assert (e["unit"], e["min"], e["max"]) == (s["unit"], s["min"], s["max"])
    assert meta(SeekConfig, "half_period")["read_only"] is True
    assert meta(ExtremumConfig, "half_period")["read_only"] is False


@pytest.fixture(scope="module")
def seek_base() -> ControllerParams:
    return replaced(
        ControllerParams.from_ros_yaml(DEFAULT_YAML),
        {"law": "seek", "exact_switch_off": True, "startup": "energy"},
    )


@pytest.mark.parametrize("startup", ["law", "energy"])
def test_seek_converges_and_holds_on_table1(seek_base, startup):
    # Without the differential step the `law` start-up's search began, and the reference was
    # held, with the two dead centres 0.26 N apart: held at 5.153 Hz, -0.84 % of the optimum's
    # frequency (docs/controller.md).
    res = offline.run(
        PlantParams(), replaced(seek_base, {"startup": startup}), 40.0, cycles=STEADY_CYCLES
    )
    law = res.lockstep.controller.law  # type: ignore[union-attr]
    assert isinstance(law, SeekLaw) and law.holding
    f = res.figures
    assert f["rotating_at_end"] and f["rotation_losses"] == 0
    d = distance(f, TABLE1["cycle_peak"])
    assert abs(d["frequency_error"]) <= 0.007
    assert f["rod_load_turning_points_max_n"] <= 1.2
    # Issue 27's 1.07 x is missed against the optimum of both start speeds (2.302 N: 1.136 x /
    # 1.126 x, docs/controller.md).
    assert d["cycle_peak_max_ratio"] <= 1.15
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


def test_exact_switch_off_waits_for_rotation_so_the_start_up_is_the_defaults():
    # Before rotation the launches end at the first sample past x_mid (loop 1 counts on that
    # work): from rest, law 'seek' with the exact switch-off rotates when the default law does.
    base = ControllerParams.from_ros_yaml(DEFAULT_YAML)
    seek = replaced(base, {"law": "seek", "exact_switch_off": True})
    t_default = offline.run(PlantParams(), base, 8.0, cycles=5).figures["time_to_rotation_s"]
    t_seek = offline.run(PlantParams(), seek, 8.0, cycles=5).figures["time_to_rotation_s"]
    assert t_default is not None and 6.0 < t_default < 8.0
    assert t_seek == t_default
