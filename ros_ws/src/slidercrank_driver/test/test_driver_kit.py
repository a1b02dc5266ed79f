"""Core tier: the driver kit's rules without ROS (command path, staleness, stall excuse, the
device behind the guard, bad devices, the second-commander rule, the parameter tables)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import pytest

from slidercrank_driver.command_path import PUBLISH_RING, CommandPath, stall_excuse
from slidercrank_driver.contract_params import DriverParams, kit_table, reset_refusal
from slidercrank_driver.device import READING_FIELDS, Device, DeviceError, check_reading
from slidercrank_driver.supervisor import DeviceSupervisor, second_commander
from slidercrank_interface.hardware import ActuatorGuard, Fault
from slidercrank_interface.sample import Sample
from slidercrank_interface.table import ParameterError, check_fields, field_meta

MS = 1_000_000


def reading(theta: float = 0.1, theta_dot: float = 0.0, force: float = 0.0) -> Sample:
    return Sample(0.0, theta, theta_dot, 0.01, 0.0, 1.0, 0.0, force)


class ScriptedDevice(Device):
    """Returns what ``script`` says for each step (a reading, or an exception to raise)."""

    def __init__(self, script: list[object] | None = None, pause_s: float = 0.0) -> None:
        self.script = list(script or [])
        self.written: list[float] = []
        self.pause_s = pause_s
        self.device_fault: str | None = None

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def write(self, force: float) -> None:
        self.written.append(force)

    def read(self, period_ns: int) -> object:  # type: ignore[override]
        if self.pause_s:
            time.sleep(self.pause_s)
        if period_ns == 0 or not self.script:
            return reading(force=self.written[-1] if self.written else 0.0)
        item = self.script.pop(0)
        if isinstance(item, BaseException):
            raise item
        return item

    def fault(self) -> str | None:
        return self.device_fault


def supervised(device: Device, max_speed: float = 500.0) -> tuple[DeviceSupervisor, ActuatorGuard]:
    guard = ActuatorGuard(DriverParams().limits)
    guard.set_active(True, 0.0)
    sup = DeviceSupervisor(device, guard, MS, max_speed)
    sup.first()
    return sup, guard


# --- the command path --------------------------------------------------------------------------
def path_at(k: int, lockstep: bool) -> tuple[CommandPath, ActuatorGuard]:
    guard = ActuatorGuard(DriverParams().limits)
    guard.set_active(True, 0.0)
    path = CommandPath(guard, MS, lockstep)
    path.begin(5 * MS if not lockstep else 0, time.monotonic())
    for i in range(k + 1):
        path.k = i
        path.published(time.monotonic())
    return path, guard


def test_an_answer_to_a_published_sample_is_applied_and_its_latency_kept():
    path, guard = path_at(10, lockstep=False)
    path.on_command(1.5, path.stamp_ns(9), 0, time.monotonic())
    assert guard.counters.rejected == 0 and guard.force_at(path.plant_now()) == 1.5
    assert len(path.latencies) == 1 and path.latencies[0] >= 0.0


@pytest.mark.parametrize(
    ("answered", "why"),
    [
        (lambda p: p.stamp_ns(11), "a sample not published yet"),
        (lambda p: p.stamp_ns(9) + 1, "off the grid by 1 ns"),
        (lambda p: p.stamp_base_ns - MS, "before sample 0"),
    ],
)
def test_an_answer_to_an_unknown_sample_is_stale(answered, why):
    path, guard = path_at(10, lockstep=False)
    path.on_command(1.0, answered(path), 0, time.monotonic())
    assert guard.counters.rejected == 1, why


def test_staleness_needs_both_wall_time_and_samples_beyond_the_timeout():
    # Published 1 s ago (wall) but only 2 samples back (the loop was stalled): not stale.
    path, guard = path_at(10, lockstep=False)
    path.published_at(8)  # known
    long_ago = time.monotonic() + 1.0
    path.on_command(1.0, path.stamp_ns(8), 0, long_ago)
    assert guard.counters.rejected == 0
    # 200 samples back (0.2 s > command_timeout 0.1 s) and received 1 s after: stale.
    path, guard = path_at(300, lockstep=False)
    path.on_command(1.0, path.stamp_ns(100), 0, time.monotonic() + 1.0)
    assert guard.counters.rejected == 1
    # 200 samples back but received at once (a catch-up ran the samples quickly): not stale.
    path, guard = path_at(300, lockstep=False)
    path.on_command(1.0, path.stamp_ns(100), 1, time.monotonic())
    assert guard.counters.rejected == 0


def test_a_sample_beyond_the_ring_is_forgotten():
    path, guard = path_at(PUBLISH_RING + 5, lockstep=False)
    assert path.published_at(2) is None and path.published_at(PUBLISH_RING) is not None
    path.on_command(1.0, path.stamp_ns(2), 0, time.monotonic())
    assert guard.counters.rejected == 1


def test_lockstep_counts_only_the_answer_to_the_current_sample():
    path, guard = path_at(10, lockstep=True)
    path.on_command(1.0, path.stamp_ns(9), 0, time.monotonic())
    assert guard.counters.rejected == 1 and not path.answered
    path.on_command(math.nan, path.stamp_ns(10), 1, time.monotonic())  # rejected, but an answer
    assert guard.counters.rejected == 2 and path.answered
    assert path.plant_now() == 10 * MS / 1e9


def test_sequences_that_do_not_rise_are_counted_as_interleaved():
    path, _ = path_at(10, lockstep=False)
    for seq in (0, 1, 2, 3):
        path.on_command(0.0, path.stamp_ns(9), seq, time.monotonic())
    assert path.interleaved == 0
    for seq in (0, 4, 1, 5):  # a restart's 0, then two senders
        path.on_command(0.0, path.stamp_ns(9), seq, time.monotonic())
    assert path.interleaved == 2


def test_the_second_commander_rule():
    assert not second_commander(1, 1000)  # one publisher: a restart, however many
    assert not second_commander(2, 1)  # a killed one still on the graph, a restarted one
    assert second_commander(2, 2)


def test_the_stall_excuse():
    assert stall_excuse(0.004, 0.001, 0.005) == 0.0
    assert stall_excuse(0.25, 0.001, 0.005) == pytest.approx(0.249)


# --- the device behind the guard ---------------------------------------------------------------
def test_write_comes_before_read_with_the_guarded_force():
    dev = ScriptedDevice([reading(force=2.0)])
    sup, guard = supervised(dev)
    guard.command(9.0, 0.0, 0.0)  # clamped at the 5 N limit
    assert sup.step(0.0, 1).force == 2.0
    assert dev.written == [5.0]


@pytest.mark.parametrize(
    ("bad", "fault", "words"),
    [
        (DeviceError("drive: no reply within 2 ms"), Fault.DEVICE, "drive: no reply within 2 ms"),
        (DeviceError("integrator", Fault.NON_FINITE_STATE), Fault.NON_FINITE_STATE, "integrator"),
        (ZeroDivisionError("division by zero"), Fault.DEVICE, "raised ZeroDivisionError"),
        (reading(theta=math.nan), Fault.DEVICE, "theta = nan, not finite"),
        ((0.0,) * 6, Fault.DEVICE, "6 values, expected 7"),
        ("theta", Fault.DEVICE, "5 values, expected 7"),
        (None, Fault.DEVICE, "returned NoneType"),
        ((0.0, 0.0, 0.0, 0.0, 0.0, "x", 0.0), Fault.DEVICE, "rod_load_y = 'x', not a number"),
    ],
)
def test_a_bad_device_latches_a_fault_naming_the_cause_and_holds_0_n(bad, fault, words):
    dev = ScriptedDevice([bad, reading(force=1.0)])
    sup, guard = supervised(dev)
    guard.command(1.0, 0.0, 0.0)
    last = sup.last
    out = sup.step(0.0, 1)
    assert guard.fault is fault and words in guard.fault_message, guard.fault_message
    assert "step 1" in guard.fault_message and "force set to 0 N" in guard.fault_message
    assert last is not None and out == Sample(**_with_force0(last))  # the last valid, at 0 N
    sup.step(0.001, 2)
    assert dev.written[-1] == 0.0  # latched: 0 N from then on


def _with_force0(s: Sample) -> dict:
    return {f: (0.0 if f == "force" else getattr(s, f)) for f in ("t", *READING_FIELDS)}


def test_a_sequence_of_7_numbers_is_a_reading():
    got = check_reading((1, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0))
    assert got == Sample(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0)
    assert isinstance(got, Sample) and isinstance(got.theta, float)
    assert "not a number" in str(check_reading((True, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)))


def test_a_device_fault_and_an_overspeed_latch_with_their_causes():
    dev = ScriptedDevice([reading()])
    dev.device_fault = "drive fault register 0x7310 (overcurrent)"
    sup, guard = supervised(dev)
    sup.step(0.0, 1)
    assert guard.fault is Fault.DEVICE and "0x7310 (overcurrent)" in guard.fault_message
    sup, guard = supervised(ScriptedDevice([reading(theta_dot=600.0)]))
    sup.step(0.0, 1)
    assert guard.fault is Fault.STATE_OUT_OF_RANGE and "beyond max_speed 500" in guard.fault_message


def test_a_device_step_longer_than_a_period_is_a_stall():
    sup, guard = supervised(ScriptedDevice(pause_s=0.003))
    for k in range(3):
        sup.step(0.0, k + 1)
    assert sup.device_stalls == 3 and guard.fault is Fault.NONE
    sup, _ = supervised(ScriptedDevice())
    sup.step(0.0, 1)
    assert sup.device_stalls == 0


def test_a_lifecycle_call_that_raises_is_a_refusal_with_its_cause():
    sup, _ = supervised(ScriptedDevice())

    def refuse() -> None:
        raise DeviceError("CiA 402: fault (0x0008) on switch on")

    assert sup.call("enable()", refuse) == "device enable(): CiA 402: fault (0x0008) on switch on"
    assert sup.call("open()", lambda: 1 / 0) == (
        "device open() raised ZeroDivisionError: division by zero"
    )
    assert sup.call("close()", lambda: None) is None


def test_a_failing_first_read_gives_a_zero_sample_and_a_fault():
    dev = ScriptedDevice()
    dev.read = lambda period_ns: (_ for _ in ()).throw(OSError("port closed"))  # type: ignore
    guard = ActuatorGuard(DriverParams().limits)
    sup = DeviceSupervisor(dev, guard, MS, 500.0)
    assert sup.first().theta == 0.0
    assert guard.fault is Fault.DEVICE and "read(0) raised OSError: port closed" in (
        guard.fault_message
    )


# --- parameters --------------------------------------------------------------------------------
def test_the_period_and_the_limits_come_from_one_place():
    p = DriverParams(rate_hz=3000.0, force_limit=2.0, command_timeout=0.2)
    assert p.period_ns == 333_333 and p.dt == 1.0 / 3000.0
    assert (p.limits.force_limit, p.limits.command_timeout) == (2.0, 0.2)


@dataclass(frozen=True, slots=True)
class _Clash:
    rate_hz: float = field(default=1.0, metadata=field_meta("the device's own rate", "Hz"))

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True, slots=True)
class _Port:
    port: str = field(default="/dev/ttyUSB0", metadata=field_meta("the drive's serial line"))

    def __post_init__(self) -> None:
        check_fields(self)


def test_tables_need_one_kit_table_and_distinct_names():
    assert kit_table((_Port, DriverParams)) is DriverParams
    with pytest.raises(
        ParameterError, match="'rate_hz' is declared by both DriverParams and _Clash"
    ):
        kit_table((DriverParams, _Clash))
    with pytest.raises(ParameterError, match="exactly one DriverParams"):
        kit_table((_Clash,))


def test_reset_limits():
    assert reset_refusal(0.3, 25.0, 500.0) is None
    assert "finite" in str(reset_refusal(math.nan, 0.0, 500.0))
    assert reset_refusal(1e20, 0.0, 500.0) == "theta0 = 1e+20 rad is beyond the limit +-1e+06 rad"


def test_cpu_affinity_and_lock_memory_parameters():
    assert DriverParams().cpu_affinity == -1 and DriverParams().lock_memory is True
    with pytest.raises(ParameterError, match="cpu_affinity"):
        DriverParams(cpu_affinity=-2)


def test_cpu_affinity_pins_the_calling_thread_or_says_which_cpus_it_may_use():
    import os
    import threading

    from slidercrank_interface.realtime import affinity_warning, set_cpu_affinity

    allowed = sorted(os.sched_getaffinity(0))
    got: dict[str, object] = {}

    def pinned() -> None:  # a thread of its own: the test's thread keeps its CPUs
        got["refusal"] = set_cpu_affinity(allowed[-1])
        got["cpus"] = os.sched_getaffinity(0)

    t = threading.Thread(target=pinned)
    t.start()
    t.join()
    assert got == {"refusal": None, "cpus": {allowed[-1]}}
    assert sorted(os.sched_getaffinity(0)) == allowed
    refusal = set_cpu_affinity(1023)
    assert refusal is not None and f"this process may use CPUs {allowed}" in refusal
    assert affinity_warning(1023, refusal).startswith("cpu_affinity 1023 refused: CPU 1023: ")
    assert set_cpu_affinity(-1) is None


def test_a_refused_lock_memory_names_the_memlock_limit():
    import os
    import shutil
    import subprocess
    import sys

    # A 64 KiB memlock limit refuses mlockall without CAP_IPC_LOCK; root has it, so a root run
    # drops it from the bounding set first (util-linux setpriv).
    code = (
        "import resource; resource.setrlimit(resource.RLIMIT_MEMLOCK, (65536, 65536));"
        "from slidercrank_interface.realtime import lock_memory, memory_warning;"
        "r = lock_memory(); print('LOCKED' if r is None else memory_warning(r))"
    )
    argv = [sys.executable, "-c", code]
    if os.geteuid() == 0:
        setpriv = shutil.which("setpriv")
        assert setpriv, "setpriv (util-linux) is needed to run this as root"
        argv = [setpriv, "--bounding-set", "-ipc_lock", *argv]
    out = subprocess.run(argv, capture_output=True, text=True, timeout=60, check=True).stdout
    assert out.startswith("lock_memory refused: mlockall: "), out
    assert "memlock limit 64 KiB" in out and "needs ulimit -l unlimited" in out
