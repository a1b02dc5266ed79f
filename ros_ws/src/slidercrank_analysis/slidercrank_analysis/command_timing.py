"""The offline loop with the realtime job's command timing: late answers and unanswered samples.

In the realtime job the plant steps k → k+1 at the deadline of sample k+1 with the newest command
its guard holds then (:mod:`slidercrank_driver.loop`): the answer to sample k is held over that
step when it arrived within the period, one step later when it arrived within two, and so on; a
controller that fell behind steps its core through every queued sample but answers only the
newest (the others are *unanswered*, ``skipped`` in its status). Lockstep waits for every
answer, which is delay 0 everywhere.

:class:`CommandTiming` says, per sample, after how many steps its answer is first held (or that
it is never sent); :func:`run_with_timing` is the lockstep loop
(:func:`slidercrank_analysis.lockstep.run_lockstep_offline`) with the answers delivered to the
guard by that schedule, in arrival order, and :func:`timing_from_run` reads a schedule from a
realtime bag (which answer the plant held at each step, from the applied force it reports).
With :meth:`CommandTiming.on_time` the loop is the lockstep loop bit for bit.
"""

from __future__ import annotations

import dataclasses
import heapq
from dataclasses import dataclass

import numpy as np

from slidercrank_analysis.analysis.data import RunData
from slidercrank_analysis.lockstep import NS_PER_S, LockstepRun, loop_parts
from slidercrank_controller.control_params import ControllerParams
from slidercrank_controller.controller import ActAndWaitController, TurningPointEvent
from slidercrank_interface.sample import Sample
from slidercrank_model.imperfection import ImperfectionParams
from slidercrank_model.physical_params import PlantParams
from slidercrank_plant.plant_config import PlantNodeParams

UNANSWERED = -1
"""A sample whose answer is never sent (the controller answered a newer one)."""


@dataclass(frozen=True, slots=True)
class CommandTiming:
    """Per sample k: the number of steps after k at whose start its answer is first held (0: over
    k → k+1, as in lockstep), or :data:`UNANSWERED`. Beyond its length the schedule repeats."""

    delays: tuple[int, ...]

    def __post_init__(self) -> None:
        if not self.delays:
            raise ValueError("a command timing needs at least one sample")
        if any(d < UNANSWERED for d in self.delays):
            raise ValueError(f"delays must be >= 0 or UNANSWERED ({UNANSWERED})")

    @classmethod
    def on_time(cls) -> CommandTiming:
        """Every answer held over the step after its sample (the lockstep loop)."""
        return cls((0,))

    @classmethod
    def random(
        cls,
        samples: int,
        *,
        late: float = 0.0,
        unanswered: float = 0.0,
        max_delay: int = 1,
        seed: int = 0,
    ) -> CommandTiming:
        """Independent draws per sample: unanswered with probability ``unanswered``, else late
        by 1..``max_delay`` steps (uniform) with probability ``late``, else on time."""
        if not (0.0 <= late <= 1.0 and 0.0 <= unanswered <= 1.0 and max_delay >= 1):
            raise ValueError("late and unanswered are probabilities; max_delay >= 1")
        rng = np.random.Generator(np.random.PCG64(seed))
        u = rng.random(samples)
        d = rng.integers(1, max_delay + 1, samples)
        out = np.where(u < unanswered, UNANSWERED, np.where(u < unanswered + late, d, 0))
        return cls(tuple(int(x) for x in out))

    def delay(self, k: int) -> int:
        """The delay of sample ``k``'s answer [steps] or :data:`UNANSWERED`."""
        return self.delays[k % len(self.delays)]

    def summary(self) -> dict[str, float]:
        """Shares of late and unanswered samples, the largest delay."""
        d = np.asarray(self.delays)
        return {
            "samples": float(d.size),
            "late": float(np.mean(d > 0)),
            "unanswered": float(np.mean(d == UNANSWERED)),
            "max_delay": float(d.max()),
        }


def run_with_timing(
    plant: PlantParams,
    imperfection: ImperfectionParams,
    node: PlantNodeParams,
    controller: ControllerParams,
    steps: int,
    timing: CommandTiming,
) -> LockstepRun:
    """Run ``steps`` steps of plant and controller with the answers delivered by ``timing``.

    The answer to sample k reaches the guard at the start of step k + delay (after the answers
    that arrived before it); the guard holds the newest, as the plant's command path does.
    ``commands`` are the controller's answers to every sample, sent or not.
    """
    period_ns = node.period_ns
    guard, supervisor = loop_parts(plant, imperfection, node)
    ctrl = ActAndWaitController(controller)
    samples: list[Sample] = []
    commands: list[float] = []
    events: list[TurningPointEvent] = []
    pending: list[tuple[int, int, float]] = []  # (arrival step, sample, force), a heap
    dt = period_ns / NS_PER_S
    sample = supervisor.first()
    for k in range(steps + 1):
        t = k * period_ns / NS_PER_S
        seen = sample if sample.t == t else dataclasses.replace(sample, t=t)
        samples.append(seen)
        force = ctrl.step(seen)
        commands.append(force)
        events.extend(ctrl.last_events)
        if k == steps:
            break
        d = timing.delay(k)
        if d != UNANSWERED:
            heapq.heappush(pending, (k + d, k, force))
        while pending and pending[0][0] <= k:
            _, answered, f = heapq.heappop(pending)
            guard.command(f, t, (k - answered) * dt)
        sample = supervisor.step(t, k + 1)
    return LockstepRun(samples=samples, commands=commands, events=events, controller=ctrl)


def timing_from_run(run: RunData, max_delay: int = 50) -> CommandTiming:
    """The schedule of a recorded run: per sample, after how many steps the plant held its answer.

    A sample without a recorded command is :data:`UNANSWERED`. Where an answer differs from the
    one before, the step at which the applied force (``effort`` of the next samples) first
    equals it gives the delay exactly; elsewhere the delay is the command's latency (command
    stamp minus sample stamp) in whole periods, which is what it is on a wall clock.
    """
    s, c = run.samples, run.commands
    if c is None or len(s) < 2:
        raise ValueError("the run has no commands")
    dt = float(np.median(np.diff(s.t)))
    n = len(s)
    k_cmd = np.rint(c.sample_t / dt).astype(np.int64)
    ok = (k_cmd >= 0) & (k_cmd < n)
    delays = np.full(n, UNANSWERED, dtype=np.int64)
    latency = (c.t[ok] - c.sample_t[ok]) / dt
    delays[k_cmd[ok]] = np.maximum(0, np.ceil(latency).astype(np.int64) - 1)
    answer = np.full(n, np.nan)
    answer[k_cmd[ok]] = c.force[ok]
    held = np.append(s.force[1:], np.nan)  # the force over step k -> k+1
    previous = np.nan
    for k in range(n):
        a = answer[k]
        if np.isnan(a):
            continue
        if a != previous:
            for d in range(max_delay + 1):
                if k + d >= n or np.isnan(held[k + d]):
                    break
                if held[k + d] == a:
                    delays[k] = d
                    break
        previous = a
    return CommandTiming(tuple(int(x) for x in delays))


@dataclass(frozen=True, slots=True)
class Stroke:
    """One stroke of a recorded run (turning point to turning point) and its command timing."""

    t: float
    """Time of the turning point it starts from [s]."""
    late_work: float
    """Work the plant applied beyond the answers over it, Σ (F_held − F_answered) Δx_p [J]
    (an unanswered sample's answer taken as the one before)."""
    late_answers: int
    """Changes of the answer held one step or more late."""
    unanswered: int
    """Samples of the stroke without a recorded answer."""
    next_load: float
    """|R| at the turning point that ends it [N]."""


def strokes(run: RunData, timing: CommandTiming | None = None) -> list[Stroke]:
    """The strokes of a recorded run between its turning-point events, with their late work."""
    s, c, tps = run.samples, run.commands, run.turning_points
    if c is None or tps is None or len(s) < 2:
        raise ValueError("the run has no commands or no turning points")
    timing = timing if timing is not None else timing_from_run(run)
    n = len(s)
    dt = float(np.median(np.diff(s.t)))
    k_cmd = np.rint(c.sample_t / dt).astype(np.int64)
    ok = (k_cmd >= 0) & (k_cmd < n)
    answer = np.full(n, np.nan)
    answer[k_cmd[ok]] = c.force[ok]
    meant = answer.copy()
    for k in range(1, n):  # an unanswered sample: the plant is meant to go on holding
        if np.isnan(meant[k]):
            meant[k] = meant[k - 1]
    held = np.append(s.force[1:], np.nan)
    work = np.nan_to_num((held - meant) * np.append(np.diff(s.x_p), 0.0))
    delays = np.asarray([timing.delay(k) for k in range(n)])
    changed = np.append(False, np.diff(np.nan_to_num(meant)) != 0.0)
    out = []
    for j in range(len(tps.t) - 1):
        a, b = (int(np.rint(x / dt)) for x in (tps.t[j], tps.t[j + 1]))
        seg = slice(a, b)
        out.append(
            Stroke(
                t=float(tps.t[j]),
                late_work=float(work[seg].sum()),
                late_answers=int(np.sum(changed[seg] & (delays[seg] > 0))),
                unanswered=int(np.sum(np.isnan(answer[seg]))),
                next_load=float(tps.rod_load[j + 1]),
            )
        )
    return out
