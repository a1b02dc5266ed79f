"""Late and unanswered commands (issue 28 item 7): the offline loop with the realtime job's
command timing, and the controller giving back the work the plant applied beyond its answers,
no ROS."""

from __future__ import annotations

import math

import pytest

from slidercrank_analysis import offline
from slidercrank_analysis.command_timing import (
    UNANSWERED,
    CommandTiming,
    run_with_timing,
    strokes,
)
from slidercrank_analysis.lockstep import plant_setup, run_lockstep_offline
from slidercrank_controller.act_and_wait import (
    LATE_WORK_SHARE,
    USUAL_STROKES,
    LateWork,
    PulseLimits,
)
from slidercrank_controller.control_params import DEFAULT_YAML, ControllerParams
from slidercrank_controller.turning_points import Side
from slidercrank_interface.table import replaced
from slidercrank_model import dynamics
from slidercrank_model.physical_params import PlantParams


def test_on_time_is_the_lockstep_loop_bit_for_bit():
    plant, imperfection, node = plant_setup(offline.PLANT_YAML)
    params = ControllerParams.from_ros_yaml(DEFAULT_YAML)
    steps = 1500
    a = run_lockstep_offline(plant, imperfection, node, params, steps)
    b = run_with_timing(plant, imperfection, node, params, steps, CommandTiming.on_time())
    assert a.commands == b.commands
    assert a.samples == b.samples


def test_a_late_answer_is_held_later_and_an_unanswered_one_never():
    plant, imperfection, node = plant_setup(offline.PLANT_YAML)
    params = ControllerParams.from_ros_yaml(DEFAULT_YAML)
    steps = 400
    ref = run_lockstep_offline(plant, imperfection, node, params, steps)
    # The first answer that is not 0 (the first launch): held one step late, then never sent.
    k = next(i for i, f in enumerate(ref.commands) if f != 0.0)
    for delay, held_from in ((1, k + 2), (UNANSWERED, k + 2)):
        timing = CommandTiming(tuple([0] * k + [delay] + [0] * (steps + 1)))
        run = run_with_timing(plant, imperfection, node, params, steps, timing)
        assert run.samples[k + 1].force == 0.0  # step k -> k+1 still holds the answer to k - 1
        assert run.samples[held_from].force == run.commands[k + 1]


def test_random_timing_has_the_shares_asked_for():
    timing = CommandTiming.random(200_000, late=0.05, unanswered=0.02, max_delay=3, seed=4)
    shares = timing.summary()
    assert shares["late"] == pytest.approx(0.05, abs=0.002)
    assert shares["unanswered"] == pytest.approx(0.02, abs=0.002)
    assert shares["max_delay"] == 3
    with pytest.raises(ValueError):
        CommandTiming((0, -2))


def test_late_work_is_the_unusual_work_of_the_forces_held_instead_of_the_answers():
    late = LateWork()
    limits = PulseLimits(0.0, 5.0)
    for _ in range(USUAL_STROKES):  # strokes held as answered
        late.record(1.0, 1.0, 7e-4)
        late.arrive(Side.TDC)
    assert late.excess == 0.0 and late.total == 0.0
    # The switch-off's share 0.25 came one step late: the full 1 N was held over 0.7 mm.
    late.record(1.0, 0.25, 7e-4)
    late.arrive(Side.TDC)
    assert late.excess == pytest.approx(0.75 * 7e-4)
    # The next launch (negative, 20 mm to x_mid) gives it back: |F| lower by excess / 20 mm.
    height = late.launch_height(-1.2, 0.02, limits)
    assert height == pytest.approx(-1.2 + 0.75 * 7e-4 / 0.02)
    assert late.excess == pytest.approx(0.0, abs=1e-15)
    # A stall's worth is given back at most LATE_WORK_SHARE of a height at a time.
    late.record(2.0, 0.0, 0.05)
    late.arrive(Side.TDC)
    assert late.launch_height(1.0, 0.02, limits) == pytest.approx(1.0 - LATE_WORK_SHARE)
    assert late.excess == pytest.approx(0.1 - LATE_WORK_SHARE * 0.02)
    assert math.isclose(late.total, 0.75 * 7e-4 + 0.1)


def test_the_usual_late_work_of_a_lagging_actuator_is_not_given_back():
    # Every stroke 3 mJ (a lag's F v_p τ): after the warm-up nothing is unusual.
    late = LateWork()
    for _ in range(3 * USUAL_STROKES):
        late.record(0.5, 1.0, -6e-3)
        late.arrive(Side.BDC)
    assert late.excess == 0.0 and late.total == pytest.approx(3 * USUAL_STROKES * 3e-3)


def _energies_after(run: offline.OfflineRun, t: float, n: int) -> list[float]:
    """The crank's energy at the first ``n`` turning points after ``t`` [J]."""
    samples = run.lockstep.samples
    out = []
    for e in run.events:
        if e.turning_point.t > t and len(out) < n:
            s = samples[round(e.turning_point.t * 1000)]
            out.append(float(dynamics.energy(s.theta, s.theta_dot, PlantParams())))
    return out


def test_a_late_switch_off_does_not_stay_in_the_crank():
    # The realtime bags' case (seek run 20261222-003256 at 34.14 s): the share of a switch-off
    # held two steps late and its 0 one step late. The crank arrives at the next turning point
    # with that work (~0.9 mJ, +0.5 N there) whatever the controller does; with the late work
    # given back at the next launch it is gone from the turning point after, without it the
    # crank keeps it for many strokes (the damper takes ~10 % per stroke).
    params = replaced(
        ControllerParams.from_ros_yaml(DEFAULT_YAML),
        {"law": "resonance", "exact_switch_off": True, "startup": "energy"},
    )
    ref = offline.run(PlantParams(), params, 12.0)
    cmd = ref.lockstep.commands
    k = next(
        i
        for i in range(10_000, len(cmd) - 1)
        if cmd[i - 1] != 0.0 and cmd[i] != cmd[i - 1] and cmd[i + 1] == 0.0
    )
    delays = [0] * 12_001
    delays[k], delays[k + 1] = 2, 1
    timing = CommandTiming(tuple(delays))
    lockstep = _energies_after(ref, k / 1000, 6)
    for compensate in (True, False):
        run = offline.run(
            PlantParams(),
            replaced(params, {"late_work_compensation": compensate}),
            12.0,
            timing=timing,
        )
        excess = [b - a for a, b in zip(lockstep, _energies_after(run, k / 1000, 6), strict=True)]
        assert excess[0] > 0.5e-3  # the late work arrived at the next turning point
        if compensate:
            assert max(abs(e) for e in excess[1:]) < 0.1e-3
            assert run.lockstep.controller.late_work.total > 0.5e-3  # type: ignore[union-attr]
        else:
            assert min(excess[1:4]) > 0.4e-3
            # The bag analysis finds the same stroke from the applied forces alone.
            late = [r for r in strokes(run.data) if abs(r.late_work) > 1e-4]
            assert len(late) == 1 and late[0].t < k / 1000
            assert late[0].late_work == pytest.approx(excess[0], rel=0.2)
