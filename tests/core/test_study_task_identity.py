"""A study task's speed-ups change no number: the lockstep loop against the loop as it was (the
device's samples stamped k·dt and re-stamped for the controller, every attribute looked up per
step), for each strategy of the robustness study, perfect and with the rig's imperfection; and the
samples' columns read in C against attribute access. The commands, samples and events of each
strategy's first task (20 s, perfect and rig) pinned by their hashes, taken on main ce97a0f before
session 8 made the controller step, the guard and the task cheaper."""

from __future__ import annotations

import dataclasses
import gc
import hashlib
import math
import struct
from typing import Any

import numpy as np
import pytest

from slidercrank_analysis import study as st
from slidercrank_analysis.analysis import data as run_data
from slidercrank_analysis.lockstep import LockstepRun, run_lockstep_offline
from slidercrank_analysis.study.spec import SECTIONS, build_table
from slidercrank_controller.controller import ActAndWaitController, TurningPointEvent
from slidercrank_driver.supervisor import DeviceSupervisor
from slidercrank_interface.hardware import ActuatorGuard, ActuatorLimits, CommandOutcome
from slidercrank_interface.sample import Sample
from slidercrank_model import _fastcore
from slidercrank_model.plant import PlantCore
from slidercrank_plant.emulated import EmulatedDevice

ROBUSTNESS = st.STUDIES_DIR / "robustness_model_error.yaml"
STEPS = 8000  # 8 s: every strategy is past its first turning points and pulses


def _loop_as_it_was(plant, imperfection, node, controller, steps: int) -> LockstepRun:
    device = EmulatedDevice(plant, imperfection, node)
    device.open()
    # The core as the device built it before: samples stamped k·dt, not on the period grid.
    device.core = PlantCore(
        plant, node.start_angle(plant), node.theta_dot0, dt=node.dt, imperfection=imperfection
    )
    device.enable()
    guard = ActuatorGuard(node.limits)
    guard.set_active(True, 0.0)
    supervisor = DeviceSupervisor(device, guard, node.period_ns, node.max_speed, timed=False)
    ctrl = ActAndWaitController(controller)
    samples: list[Sample] = []
    commands: list[float] = []
    events: list[TurningPointEvent] = []
    sample = supervisor.first()
    for k in range(steps + 1):
        t_ns = k * node.period_ns
        t = t_ns / 1_000_000_000
        seen = sample if sample.t == t else dataclasses.replace(sample, t=t)
        samples.append(seen)
        force = ctrl.step(seen)
        commands.append(force)
        events.extend(ctrl.last_events)
        if k == steps:
            break
        now = t_ns / 1e9
        guard.command(force, now, 0.0)
        sample = supervisor.step(now, k + 1)
    return LockstepRun(samples=samples, commands=commands, events=events)


def _strategy_tasks() -> dict[str, st.Task]:
    tasks: dict[str, st.Task] = {}
    for task in st.load_study(ROBUSTNESS).tasks:  # the first (k, m_p) point of each strategy
        tasks.setdefault(task.labels["strategy"], task)
    return tasks


TASKS = _strategy_tasks()
RIG = {
    "theta_noise_std": 1e-4,
    "rod_load_noise_std": 0.05,
    "actuator_time_constant": 0.005,
    "actuator_delay_steps": 2,
    "theta_resolution": 2.0 * math.pi / 4096,
    "x_p_resolution": 1e-5,
}


def _bits(run: LockstepRun) -> tuple[list[tuple[float, ...]], list[float], list[str]]:
    rows = [dataclasses.astuple(s) for s in run.samples]
    return rows, run.commands, [repr(e) for e in run.events]


def _loop_args(strategy: str, imperfect: bool, steps: int) -> tuple[Any, ...]:
    """``run_lockstep_offline``'s arguments for the first task of ``strategy``."""
    p = TASKS[strategy].spec["params"]
    tables = {s: build_table(s, p[s]) for s in SECTIONS}
    imperfection = tables["imperfection"]
    if imperfect:
        imperfection = dataclasses.replace(imperfection, **RIG)
    return (tables["plant"], imperfection, tables["node"], tables["controller"], steps)


@pytest.mark.parametrize("imperfect", [False, True], ids=["perfect", "rig"])
@pytest.mark.parametrize("strategy", sorted(TASKS))
def test_lockstep_loop_equals_the_loop_as_it_was(strategy: str, imperfect: bool) -> None:
    args = _loop_args(strategy, imperfect, STEPS)
    new, old = run_lockstep_offline(*args), _loop_as_it_was(*args)
    assert len(new.events) > 10  # the run reached its turning points
    new_bits, old_bits = _bits(new), _bits(old)
    assert new_bits[0] == old_bits[0]
    assert new_bits[1] == old_bits[1]
    assert new_bits[2] == old_bits[2]


def test_device_samples_carry_the_stamps_time() -> None:
    p = TASKS["default"].spec["params"]
    tables = {s: build_table(s, p[s]) for s in SECTIONS}
    device = EmulatedDevice(tables["plant"], tables["imperfection"], tables["node"])
    device.open()
    period = tables["node"].period_ns
    times = [device.read(period).t for _ in range(5000)]
    assert times == [(k + 1) * period / 1_000_000_000 for k in range(5000)]
    # k·dt, what the core gave before, differs from the stamp's time at some samples.
    assert any(t != (k + 1) * tables["node"].dt for k, t in enumerate(times))


def test_sample_columns_equal_attribute_access() -> None:
    rng = np.random.default_rng(5)
    samples = [Sample(*map(float, rng.normal(size=8))) for _ in range(3000)]
    samples.append(Sample(1, 2, 3, 4, 5, 6, 7, 8))  # ints convert as float() does
    arrays = run_data._sample_arrays(samples)
    for name in run_data._SAMPLE_FIELDS:
        column = getattr(arrays, name)
        assert column.flags.c_contiguous and column.flags.writeable
        expected = np.array([float(getattr(s, name)) for s in samples])
        assert column.tobytes() == expected.tobytes(), name
    # A tuple is read by attribute access, with the same floats.
    by_attribute = run_data._sample_arrays(tuple(samples))
    for name in run_data._SAMPLE_FIELDS:
        assert getattr(by_attribute, name).tobytes() == getattr(arrays, name).tobytes()


def test_sample_columns_refuse_what_is_not_a_sample_list() -> None:
    @dataclasses.dataclass(frozen=True, slots=True)
    class Other:
        t: float

    good = Sample(*([0.5] * 8))
    assert _fastcore.sample_columns([good, Other(0.0)], Sample) is None
    assert _fastcore.sample_columns([], Sample) == b""
    with pytest.raises(TypeError):
        _fastcore.sample_columns((good,), Sample)
    with pytest.raises(TypeError):
        _fastcore.sample_columns([good], Other)  # not the eight slots of a Sample
    bad = Sample(*([0.5] * 7), "x")  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        _fastcore.sample_columns([bad], Sample)


# ---- the bits pinned (session 8: before the controller, guard and task were made faster) ----

#: Steps of the pinned runs: 20 s, the extremum law dithers by then.
PINNED_STEPS = 20000

#: (strategy, imperfect) -> digests of (commands, samples, events), sha256, first 16 hex digits.
PINNED: dict[tuple[str, bool], tuple[str, str, str]] = {
    ("default", False): ("a7b36332e85079a9", "3cff51976599f048", "7e51422146743067"),
    ("default", True): ("d520d7d4a31d6493", "a5f6afc1bcb03e93", "9d8f141751394205"),
    ("law_extremum", False): ("8d74fccf23ecf503", "12dc14cb1181d0f1", "be6b5fea1e811c35"),
    ("law_extremum", True): ("a1ce23257b8f1199", "1f7755b2930aa96c", "5f133cab7629f939"),
    ("paper", False): ("dce286586599df70", "a51539370943e53e", "29e76a92426f3d1e"),
    ("paper", True): ("9154a04f70b99fda", "e6d4cd8436faf527", "12999b548317c37b"),
    ("startup_energy", False): ("91b605f15211b36a", "a1135c636675eafb", "a42fe773cd8f6089"),
    ("startup_energy", True): ("2bc4db206d7e6e61", "3191f2983a6edcdc", "8c5c8d6bb6105dff"),
}


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def _digests(run: LockstepRun) -> tuple[str, str, str]:
    """Hashes of the run's commands, samples (every field) and events (their repr)."""
    commands = struct.pack(f"<{len(run.commands)}d", *run.commands)
    rows = [v for s in run.samples for v in dataclasses.astuple(s)]
    samples = struct.pack(f"<{len(rows)}d", *rows)
    events = "\n".join(repr(e) for e in run.events).encode()
    return _digest(commands), _digest(samples), _digest(events)


@pytest.mark.parametrize("imperfect", [False, True], ids=["perfect", "rig"])
@pytest.mark.parametrize("strategy", sorted(TASKS))
def test_lockstep_bits_are_pinned(strategy: str, imperfect: bool) -> None:
    run = run_lockstep_offline(*_loop_args(strategy, imperfect, PINNED_STEPS))
    assert len(run.events) > 10  # the run reached its turning points and law updates
    assert _digests(run) == PINNED[(strategy, imperfect)]


@pytest.mark.parametrize(
    ("force", "limit"),
    [(f, lim) for lim in (0.0, 5.0, 1e300) for f in (0.0, -0.0, 1.0, -1.0, 5.0, -5.0, 7.0, -7.0)],
)
def test_guard_clamps_as_min_max(force: float, limit: float) -> None:
    guard = ActuatorGuard(ActuatorLimits(limit, 0.1))
    guard.set_active(True, 0.0)
    outcome = guard.command(force, 0.0, 0.0)
    expected = min(max(force, -limit), limit)
    assert struct.pack("<d", guard.commanded_force) == struct.pack("<d", expected)
    assert struct.pack("<d", guard.force_at(0.0)) == struct.pack("<d", expected)
    clamped = expected != force
    assert outcome is (CommandOutcome.CLAMPED if clamped else CommandOutcome.APPLIED)
    assert guard.counters.clamped == int(clamped)


def test_study_task_leaves_the_collector_as_it_was() -> None:
    spec = {**TASKS["default"].spec, "steps": 200}
    assert gc.isenabled()
    assert "error" not in st.run_task(spec)
    assert gc.isenabled()
    gc.disable()
    try:
        assert "error" not in st.run_task(spec)
        assert not gc.isenabled()
    finally:
        gc.enable()
