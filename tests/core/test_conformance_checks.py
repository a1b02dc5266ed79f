"""Core tier: the conformance suite's judgements (no ROS), on samples of the real plant core.

Each check must pass what the contract allows and fail what it forbids, with the figure that
decides it; a check that cannot fail would prove nothing about a driver.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from slidercrank_bringup.conformance import checks as chk
from slidercrank_bringup.conformance.contract import ContractError, Status, exit_code, load_contract
from slidercrank_model.oscillation import rest_angle
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.plant import PlantCore

P = PlantParams()
G = chk.Geometry(P.r, P.l)
JOINTS = ("crank_joint", "piston_joint")
MS = 1_000_000
T0 = 1_700_000_000 * chk.NS  # a wall-clock stamp


def samples(n: int = 400, theta_dot0: float = 60.0) -> list:
    """Samples of the offline core: a crank turning at ~60 rad/s, a small constant force."""
    core = PlantCore(P, rest_angle(P), theta_dot0)
    out = [core.sample()]
    for _ in range(n - 1):
        out.append(core.step(0.5))
    return out


def records(ss: list, scale_x: float = 1.0) -> tuple[list, list]:
    js, rods = [], []
    for k, s in enumerate(ss):
        stamp = T0 + k * MS
        js.append(
            chk.JointRecord(
                stamp_ns=stamp,
                source_ns=stamp + 300_000,
                received_ns=k * MS,
                names=JOINTS,
                position=(s.theta, s.x_p * scale_x),
                velocity=(s.theta_dot, s.v_p * scale_x),
                effort=(0.0, s.force),
            )
        )
        rods.append(
            chk.RodRecord(
                stamp_ns=stamp,
                source_ns=stamp + 310_000,
                received_ns=k * MS,
                frame_id="piston_pin",
                force=(s.rod_load_x, s.rod_load_y, 0.0),
                torque=(0.0, 0.0, 0.0),
            )
        )
    return js, rods


def test_samples_of_the_plant_core_pass_layout_ranges_and_kinematics():
    js, rods = records(samples())
    assert chk.layout(js, rods, JOINTS, "piston_pin", 100).ok
    a = chk.joint_arrays(js, JOINTS)
    assert np.ptp(a.theta) > 5.0  # the crank turned: the geometry is checked all round
    assert chk.value_ranges(a, rods, G, 500.0, 5.0, 1e-3, 1000.0).ok
    pos = chk.kinematics_position(a, G, 1e-4)
    vel = chk.kinematics_velocity(a, G, 1e-3, 1e-3)
    assert pos.ok and pos.values["max_error_m"] < 1e-12
    assert vel.ok and vel.values["max_error_m_s"] < 1e-9


def test_millimetres_fail_ranges_and_both_kinematic_clauses():
    js, rods = records(samples(), scale_x=1e3)
    a = chk.joint_arrays(js, JOINTS)
    rng = chk.value_ranges(a, rods, G, 500.0, 5.0, 1e-3, 1000.0)
    assert not rng.ok and "metres" in rng.detail
    assert rng.values["x_p_abs_max_m"] == pytest.approx(P.r * 1e3, rel=1e-3)
    pos = chk.kinematics_position(a, G, 1e-4)
    assert not pos.ok and pos.values["max_error_m"] == pytest.approx(999 * P.r, rel=1e-3)
    assert not chk.kinematics_velocity(a, G, 1e-3, 1e-3).ok


def test_encoder_noise_within_the_tolerance_passes_and_beyond_fails():
    js, _ = records(samples())
    rng = np.random.default_rng(1)
    noisy = [
        dataclasses.replace(m, position=(m.position[0], m.position[1] + rng.uniform(-5e-5, 5e-5)))
        for m in js
    ]
    a = chk.joint_arrays(noisy, JOINTS)
    assert chk.kinematics_position(a, G, 1e-4).ok
    assert not chk.kinematics_position(a, G, 2e-5).ok


def test_layout_names_the_missing_joint_and_the_wrong_frame():
    js, rods = records(samples(150))
    renamed = [dataclasses.replace(m, names=("crank", "piston_joint")) for m in js]
    bad_frame = [dataclasses.replace(w, frame_id="base_link") for w in rods]
    v = chk.layout(renamed, bad_frame, JOINTS, "piston_pin", 100)
    assert not v.ok
    assert "lack 'crank_joint'" in v.detail and "'base_link'" in v.detail
    assert not chk.layout(js[:50], rods[:50], JOINTS, "piston_pin", 100).ok


def test_pairing_ignores_the_window_edges_but_not_a_missing_half():
    stamps = [T0 + k * MS for k in range(100)]
    # The rod load topic started 3 samples late and ended 2 early: edges, not faults.
    assert chk.stamps_paired(stamps, stamps[3:-2]).ok
    holed = [*stamps[:50], *stamps[51:]]
    v = chk.stamps_paired(stamps, holed)
    assert not v.ok and v.values["joint_states_only"] == 1


def test_stamp_period_monotonic_and_gaps():
    stamps = [T0 + k * MS for k in range(100)]
    assert chk.stamp_period(stamps, MS, 0).ok
    gap = [*stamps[:40], *stamps[41:]]
    v = chk.stamp_period(gap, MS, 50_000)
    assert not v.ok and v.values["gaps"] == 1
    jitter = [s + (20_000 if k % 2 else 0) for k, s in enumerate(stamps)]
    assert chk.stamp_period(jitter, MS, 50_000).ok and not chk.stamp_period(jitter, MS, 0).ok
    swapped = [*stamps[:10], stamps[11], stamps[10], *stamps[12:]]
    assert not chk.stamps_monotonic({"joint_states": swapped}).ok
    assert chk.stamps_monotonic({"joint_states": stamps}).ok


def test_stamp_clock_realtime_and_replay():
    stamps = [T0 + k * MS for k in range(1000)]
    sent = [s + 400_000 for s in stamps]
    assert chk.stamp_clock_realtime(stamps, sent, 0.1, 0.05, live=True).ok
    # Stamps from a clock that does not advance with the wall clock (e.g. 1 % slow).
    slow = [T0 + k * 990_000 for k in range(1000)]
    drift = [T0 + 400_000 + k * MS for k in range(1000)]
    assert chk.stamp_clock_realtime(slow, drift, 0.1, 0.005, live=True).ok is False
    # A replay: every stamp an hour old, steadily -> fine read-only, not for a live driver.
    old = [s + 3600 * chk.NS for s in sent]
    assert chk.stamp_clock_realtime(stamps, old, 0.1, 0.05, live=False).ok
    assert not chk.stamp_clock_realtime(stamps, old, 0.1, 0.05, live=True).ok
    # Stamped after sending: not the sample instant.
    early = [s - 5 * MS for s in stamps]
    assert not chk.stamp_clock_realtime(stamps, early, 0.1, 0.05, live=True).ok


def test_stamp_clock_lockstep():
    stamps = [k * MS for k in range(200, 400)]
    clocks = list(range(0, 500 * MS, MS))
    assert chk.stamp_clock_lockstep(stamps, clocks, MS).ok
    assert chk.stamp_clock_lockstep(stamps, None, MS).ok
    v = chk.stamp_clock_lockstep([s + 1 for s in stamps], None, MS)
    assert not v.ok and v.values["off_grid"] == len(stamps)
    holed = [c for c in clocks if c != 300 * MS]
    assert not chk.stamp_clock_lockstep(stamps, holed, MS).ok


def test_rate_and_jitter_of_send_instants():
    sent = [k * MS for k in range(2001)]
    assert chk.publication_rate(sent, 1000.0, 0.02).values["rate_hz"] == pytest.approx(1000.0)
    assert not chk.publication_rate(sent[::2], 1000.0, 0.02).ok  # 500 Hz
    stall = sent[:1000] + [s + 60 * MS for s in sent[1000:]]
    v = chk.publication_jitter(stall, 1000.0, 0.01, 0.05)
    assert not v.ok and v.values["max_s"] == pytest.approx(0.060)
    assert chk.publication_jitter(stall, 1000.0, 0.01, 0.1).ok


def test_applied_within_latency_and_hold():
    t = np.arange(100, dtype=np.int64) * MS
    answers = [k * MS for k in range(10, 90)]
    effort = np.where(t > 12 * MS, 2.0, 0.0)
    v = chk.applied_within(t, effort, answers, 2.0, 5 * MS, 1e-6)
    assert v.ok and v.values["delay_s"] == pytest.approx(0.003)
    assert not chk.applied_within(t, effort, answers, 2.0, 2 * MS, 1e-6).ok  # too slow
    dropped = effort.copy()
    dropped[50] = 0.0  # not held
    assert "not held" in chk.applied_within(t, dropped, answers, 2.0, 5 * MS, 1e-6).detail
    assert not chk.applied_within(t, np.zeros(100), answers, 2.0, 5 * MS, 1e-6).ok


def test_watchdog_delay_bounds():
    assert chk.watchdog_delay(0.101, 0.1, 5e-4, 0.03, "w").ok
    assert not chk.watchdog_delay(0.05, 0.1, 5e-4, 0.03, "w").ok  # trips early
    assert not chk.watchdog_delay(0.2, 0.1, 5e-4, 0.03, "w").ok  # trips late
    assert "never dropped" in chk.watchdog_delay(None, 0.1, 5e-4, 0.03, "w").detail


def test_status_period_and_counters():
    stamps = [k * 100 * MS for k in range(20)]
    assert chk.status_period(stamps, 10.0, 0.25).ok
    assert not chk.status_period(stamps[::3], 10.0, 0.25).ok
    rows = [{"a": 1, "b": 5}, {"a": 2, "b": 4}]
    assert chk.monotonic_counters(rows) == ["b"]


def test_contract_file_loads_with_overrides_and_rejects_unknown_ones(tmp_path):
    c = load_contract(overrides={"DATA-KINEMATICS-POSITION.abs_m": 5e-4})
    assert c.clause("DATA-KINEMATICS-POSITION").tol("abs_m") == 5e-4
    assert load_contract().clause("DATA-KINEMATICS-POSITION").tol("abs_m") == 1e-4
    assert not c.clause("CMD-WATCHDOG").read_only_applicable
    assert c.clause("TIME-JITTER").modes == ("realtime",)
    with pytest.raises(ContractError, match="no clause 'NOPE'"):
        load_contract(overrides={"NOPE.x": 1.0})
    with pytest.raises(ContractError, match="tolerance 'abs_mm'"):
        load_contract(overrides={"DATA-KINEMATICS-POSITION.abs_mm": 1.0})
    bad = tmp_path / "c.yaml"
    bad.write_text("clauses:\n  - {id: A}\n  - {id: A}\n")
    with pytest.raises(ContractError, match="duplicate"):
        load_contract(bad)
    bad.write_text("clauses:\n  - {id: A, needs: [B]}\n")
    with pytest.raises(ContractError, match="unknown clause"):
        load_contract(bad)


def test_exit_code_counts_blocked_and_errors_as_not_conforming():
    c = load_contract()
    from slidercrank_bringup.conformance.contract import Result

    ok = [Result(c.clauses[0], Status.PASS, ""), Result(c.clauses[1], Status.NOT_APPLICABLE, "")]
    assert exit_code(ok) == 0
    for s in (Status.FAIL, Status.BLOCKED, Status.ERROR):
        assert exit_code([*ok, Result(c.clauses[2], s, "")]) == 1
