"""The commands, samples and events of the robustness study's strategies, pinned by their hashes.

Every speed-up of the offline loop (the controller's per-sample step, the guard, the supervisor,
the plant core) must leave these bits as they are: the first task of each strategy, perfect and
with the rig's imperfection, 20 s (the extremum law dithers by then). The digests were taken on
main ce97a0f (session 8) before any change of this session.
"""

from __future__ import annotations

import dataclasses
import hashlib
import struct

import pytest

from slidercrank_analysis import study as st
from slidercrank_analysis.lockstep import LockstepRun, run_lockstep_offline
from slidercrank_analysis.study.spec import SECTIONS, build_table

ROBUSTNESS = st.STUDIES_DIR / "robustness_model_error.yaml"
STEPS = 20000
RIG = {
    "theta_noise_std": 1e-4,
    "rod_load_noise_std": 0.05,
    "actuator_time_constant": 0.005,
    "actuator_delay_steps": 2,
    "theta_resolution": 6.283185307179586 / 4096,
    "x_p_resolution": 1e-5,
}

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


def _first_tasks() -> dict[str, st.Task]:
    tasks: dict[str, st.Task] = {}
    for task in st.load_study(ROBUSTNESS).tasks:
        tasks.setdefault(str(task.labels["strategy"]), task)
    return tasks


TASKS = _first_tasks()


def _run(strategy: str, imperfect: bool) -> LockstepRun:
    p = TASKS[strategy].spec["params"]
    tables = {s: build_table(s, p[s]) for s in SECTIONS}
    imperfection = tables["imperfection"]
    if imperfect:
        imperfection = dataclasses.replace(imperfection, **RIG)
    return run_lockstep_offline(
        tables["plant"], imperfection, tables["node"], tables["controller"], STEPS
    )


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def digests(run: LockstepRun) -> tuple[str, str, str]:
    """Hashes of the run's commands, samples (every field) and events (their repr)."""
    commands = struct.pack(f"<{len(run.commands)}d", *run.commands)
    rows = [v for s in run.samples for v in dataclasses.astuple(s)]
    samples = struct.pack(f"<{len(rows)}d", *rows)
    events = "\n".join(repr(e) for e in run.events).encode()
    return _digest(commands), _digest(samples), _digest(events)


@pytest.mark.parametrize("imperfect", [False, True], ids=["perfect", "rig"])
@pytest.mark.parametrize("strategy", sorted(TASKS))
def test_lockstep_bits_are_pinned(strategy: str, imperfect: bool) -> None:
    run = _run(strategy, imperfect)
    assert len(run.events) > 10  # the run reached its turning points and law updates
    assert digests(run) == PINNED[(strategy, imperfect)]


@pytest.mark.parametrize(
    ("force", "limit"),
    [(f, lim) for lim in (0.0, 5.0, 1e300) for f in (0.0, -0.0, 1.0, -1.0, 5.0, -5.0, 7.0, -7.0)],
)
def test_guard_clamps_as_min_max(force: float, limit: float) -> None:
    from slidercrank_interface.hardware import ActuatorGuard, ActuatorLimits, CommandOutcome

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
    import gc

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
