"""The act-and-wait force profile (paper Fig. 4): switching points and forces, no ROS."""

from __future__ import annotations

import itertools
import math

import pytest

from slidercrank_analysis.offline import open_loop_params
from slidercrank_controller.act_and_wait import ActAndWaitProfile, Phase, PulseHeights
from slidercrank_controller.controller import ActAndWaitController
from slidercrank_controller.turning_points import Side
from slidercrank_model import kinematics
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.plant import PlantCore

P = PlantParams()
X_MID = float(kinematics.x_p(0.5 * math.pi, P))


def test_mid_stroke_is_x_p_at_90_degrees_not_the_spring_rest():
    ctl = ActAndWaitController(open_loop_params(1.0, -1.0))
    assert ctl.x_mid == pytest.approx(math.sqrt(P.l**2 - P.r**2) - P.l, rel=1e-12)
    assert ctl.x_mid == pytest.approx(-1.9377e-3, abs=1e-7)  # Table 1: -1.94 mm, not 0


def test_profile_phases_on_given_positions():
    prof = ActAndWaitProfile(X_MID)
    assert prof.update(0.0, None) is Phase.WAIT  # nothing before the first turning point
    assert prof.update(-0.020, Side.BDC) is Phase.LAUNCH_POSITIVE
    assert prof.update(X_MID - 1e-6, None) is Phase.LAUNCH_POSITIVE
    assert prof.update(X_MID, None) is Phase.WAIT  # reaching mid-stroke ends the launch
    # Noise back across mid-stroke does not restart it: latched until the next turning point.
    assert prof.update(X_MID - 1e-4, None) is Phase.WAIT
    assert prof.update(0.02, Side.TDC) is Phase.LAUNCH_NEGATIVE
    assert prof.update(X_MID + 1e-6, None) is Phase.LAUNCH_NEGATIVE
    assert prof.update(X_MID - 1e-6, None) is Phase.WAIT
    assert prof.update(X_MID + 1e-4, None) is Phase.WAIT
    # A small oscillation whose BDC-side end lies above mid-stroke: no positive launch at all,
    # while the negative one lasts down to the turning point.
    assert prof.update(-0.001, Side.BDC) is Phase.WAIT
    assert prof.update(0.001, Side.TDC) is Phase.LAUNCH_NEGATIVE
    assert prof.update(-0.0015, None) is Phase.LAUNCH_NEGATIVE
    heights = PulseHeights(1.25, -0.75)
    assert ActAndWaitProfile.force(Phase.LAUNCH_POSITIVE, heights) == 1.25
    assert ActAndWaitProfile.force(Phase.LAUNCH_NEGATIVE, heights) == -0.75
    assert ActAndWaitProfile.force(Phase.WAIT, heights) == 0.0
    prof.reset()
    assert prof.phase is Phase.WAIT


def test_pulse_heights_signs_are_checked():
    with pytest.raises(ValueError, match=r"positive pulse height -0\.1"):
        PulseHeights(-0.1, -1.0)
    with pytest.raises(ValueError, match=r"negative pulse height 0\.2"):
        PulseHeights(1.0, 0.2)
    assert PulseHeights(1.0, -2.0).launched_at(Side.BDC) == 1.0
    assert PulseHeights(1.0, -2.0).launched_at(Side.TDC) == -2.0


def _run(theta0: float, theta_dot0: float, positive: float, negative: float, duration: float):
    """Open loop on the plant; per sample: (sample, phase, force, event side or None)."""
    plant = PlantCore(P, theta0, theta_dot0)
    ctl = ActAndWaitController(open_loop_params(positive, negative))
    s = plant.sample()
    rows = []
    for _ in range(round(duration / plant.dt)):
        force = ctl.step(s)
        ev = ctl.last_events[0].turning_point.side if ctl.last_events else None
        rows.append((s, ctl.phase, force, ev))
        s = plant.step(force)
    return rows


def _switches(rows):
    return [
        (i, rows[i - 1][1], rows[i][1]) for i in range(1, len(rows)) if rows[i][1] != rows[i - 1][1]
    ]


def _angle_to(theta: float, targets: tuple[float, ...]) -> float:
    t = theta % (2.0 * math.pi)
    return min(min(abs(t - a), 2.0 * math.pi - abs(t - a)) for a in targets)


@pytest.mark.parametrize("direction", [+1, -1])
def test_rotating_switches_at_the_dead_centres_and_at_plus_minus_90_degrees(direction):
    rows = _run(0.0, 60.0 * direction, 1.06, -1.14, 3.0)
    switches = _switches(rows)
    assert len(switches) > 40  # four per revolution at ~5 Hz
    for i, before, after in switches:
        s, _, force, ev = rows[i]
        delta = abs(s.theta_dot) * 1e-3  # crank travel in one sample
        if after is Phase.LAUNCH_POSITIVE:
            assert ev is Side.BDC and before is Phase.WAIT and force == 1.06
            assert _angle_to(s.theta, (math.pi,)) <= delta  # at BDC
        elif after is Phase.LAUNCH_NEGATIVE:
            assert ev is Side.TDC and before is Phase.WAIT and force == -1.14
            assert _angle_to(s.theta, (0.0,)) <= delta  # at TDC
        else:
            # End of a launch: the first sample past mid-stroke, the crank at ±90°.
            prev = rows[i - 1][0]
            if before is Phase.LAUNCH_POSITIVE:
                assert prev.x_p < X_MID <= s.x_p
            else:
                assert prev.x_p > X_MID >= s.x_p
            assert _angle_to(s.theta, (0.5 * math.pi, 1.5 * math.pi)) <= delta
            assert force == 0.0
    # The force held over each step is that of the phase, and the plant applied it.
    for (_s, phase, force, _), (nxt, _, _, _) in itertools.pairwise(rows):
        assert nxt.force == force
        assert (
            force
            == {Phase.WAIT: 0.0, Phase.LAUNCH_POSITIVE: 1.06, Phase.LAUNCH_NEGATIVE: -1.14}[phase]
        )
    # Launch from a dead centre to ±90°: a quarter turn, "25 % of the oscillation period" in the
    # paper; the crank's speed varies over the turn, so the time shares are only near 25 %.
    steady = rows[len(rows) // 2 :]
    share = {ph: sum(1 for r in steady if r[1] is ph) / len(steady) for ph in Phase}
    assert share[Phase.LAUNCH_POSITIVE] == pytest.approx(0.25, abs=0.03)
    assert share[Phase.LAUNCH_NEGATIVE] == pytest.approx(0.25, abs=0.03)


def test_oscillating_launches_end_where_the_piston_passes_mid_stroke():
    rows = _run(math.radians(60.0), 0.0, 0.3, -0.3, 4.0)
    switches = _switches(rows)
    assert not any(abs(r[0].theta - math.pi) < 0.5 or abs(r[0].theta) < 0.5 for r in rows)
    ends = [(i, b) for i, b, a in switches if a is Phase.WAIT]
    assert len(ends) > 20
    for i, before in ends:
        prev, s = rows[i - 1][0], rows[i][0]
        if before is Phase.LAUNCH_POSITIVE:
            assert prev.x_p < X_MID <= s.x_p
        else:
            assert prev.x_p > X_MID >= s.x_p
