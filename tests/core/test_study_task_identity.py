"""A study task's speed-ups change no number: the lockstep loop against the loop as it was (the
device's samples stamped k·dt and re-stamped for the controller, every attribute looked up per
step), for each strategy of the robustness study, perfect and with the rig's imperfection; and the
samples' columns read in C against attribute access."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from slidercrank_analysis import study as st
from slidercrank_analysis.analysis import data as run_data
from slidercrank_analysis.lockstep import LockstepRun, run_lockstep_offline
from slidercrank_analysis.study.spec import SECTIONS, build_table
from slidercrank_controller.controller import ActAndWaitController, TurningPointEvent
from slidercrank_driver.supervisor import DeviceSupervisor
from slidercrank_interface.hardware import ActuatorGuard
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


@pytest.mark.parametrize("imperfect", [False, True], ids=["perfect", "rig"])
@pytest.mark.parametrize("strategy", sorted(TASKS))
def test_lockstep_loop_equals_the_loop_as_it_was(strategy: str, imperfect: bool) -> None:
    p = TASKS[strategy].spec["params"]
    tables = {s: build_table(s, p[s]) for s in SECTIONS}
    imperfection = tables["imperfection"]
    if imperfect:
        imperfection = dataclasses.replace(imperfection, **RIG)
    args = (tables["plant"], imperfection, tables["node"], tables["controller"], STEPS)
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
