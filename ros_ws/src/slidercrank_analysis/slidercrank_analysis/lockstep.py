"""The lockstep graph's computation without ROS: plant core and controller core in one loop.

A lockstep run through the graph is this loop with two serialisations in between: the plant
publishes sample k stamped ``k · dt`` (integer nanoseconds), the controller rebuilds the sample
from the messages (time = stamp / 1e9) and answers it, and the plant applies the answer over
step k → k+1 through its guard (clamp, zero-order hold). :func:`run_lockstep_offline` runs the
plant node's own pieces - the emulated device behind the kit's supervisor and guard - with the
controller core in one loop, so both give bit-identical commands — the graph test proves it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

from slidercrank_controller.control_params import ControllerParams
from slidercrank_controller.controller import ActAndWaitController, TurningPointEvent
from slidercrank_driver.supervisor import DeviceSupervisor
from slidercrank_interface.hardware import ActuatorGuard
from slidercrank_interface.sample import Sample
from slidercrank_interface.table import coerce_mapping, load_ros_params_yaml
from slidercrank_model.imperfection import ImperfectionParams
from slidercrank_model.physical_params import PlantParams
from slidercrank_plant.emulated import EmulatedDevice
from slidercrank_plant.plant_config import PlantNodeParams

NS_PER_S = 1_000_000_000
T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class LockstepRun:
    """Result of an offline lockstep run (what the graph would have computed)."""

    samples: list[Sample]
    """Samples 0..n as the controller sees them (time from the stamp)."""
    commands: list[float]
    """The controller's answer to each sample [N]."""
    events: list[TurningPointEvent]
    """Turning-point events in order."""
    controller: ActAndWaitController | None = None
    """The controller core after the last sample (its final state: heights, restarts ...)."""


def plant_setup(plant_yaml: Path) -> tuple[PlantParams, ImperfectionParams, PlantNodeParams]:
    """The plant node's three tables from its parameter file (as the node declares them)."""
    raw = load_ros_params_yaml(plant_yaml, "plant")

    def take(cls: type[T]) -> T:
        names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        return cls(**coerce_mapping(cls, {k: v for k, v in raw.items() if k in names}))

    return take(PlantParams), take(ImperfectionParams), take(PlantNodeParams)


def loop_parts(
    plant: PlantParams, imperfection: ImperfectionParams, node: PlantNodeParams
) -> tuple[ActuatorGuard, DeviceSupervisor]:
    """The plant node's pieces an offline loop steps: the emulated device, open and enabled,
    behind its supervisor, and the guard, active from t = 0."""
    device = EmulatedDevice(plant, imperfection, node)
    device.open()
    device.enable()
    guard = ActuatorGuard(node.limits)
    guard.set_active(True, 0.0)
    return guard, DeviceSupervisor(device, guard, node.period_ns, node.max_speed, timed=False)


def run_lockstep_offline(
    plant: PlantParams,
    imperfection: ImperfectionParams,
    node: PlantNodeParams,
    controller: ControllerParams,
    steps: int,
) -> LockstepRun:
    """Run ``steps`` lockstep steps of plant and controller as the graph does.

    :param plant: physics parameters.
    :param imperfection: the imperfection model (as the plant node applies it).
    :param node: the plant node's parameters (start state, rate, force limit).
    :param controller: the controller's parameters.
    :param steps: number of steps; ``steps + 1`` samples result.
    """
    period_ns = node.period_ns
    guard, supervisor = loop_parts(plant, imperfection, node)
    ctrl = ActAndWaitController(controller)
    samples: list[Sample] = []
    commands: list[float] = []
    events: list[TurningPointEvent] = []
    # The loop runs 10^4-10^5 times per study task: its bound methods are looked up once.
    keep_sample, keep_command = samples.append, commands.append
    answer, command, advance = ctrl.step, guard.command, supervisor.step
    sample = supervisor.first()
    for k in range(steps + 1):
        t_ns = k * period_ns
        t = t_ns / NS_PER_S  # the controller's time: the stamp, as it decodes it
        seen = sample if sample.t == t else dataclasses.replace(sample, t=t)
        keep_sample(seen)
        force = answer(seen)
        keep_command(force)
        if ctrl.last_events:
            events.extend(ctrl.last_events)
        if k == steps:
            break
        command(force, t, 0.0)
        sample = advance(t, k + 1)
    return LockstepRun(samples=samples, commands=commands, events=events, controller=ctrl)
