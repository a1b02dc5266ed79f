"""The example rig driver with its device as separate processes: it conforms to the contract in
realtime and lockstep, and each failure of the device ends in 0 N and a latched device fault
naming the cause (connection lost, the drive's fault, I/O timeout); the drive's own watchdog
faults when the driver is gone.
"""

from __future__ import annotations

import re
import socket
from dataclasses import dataclass
from pathlib import Path

import pytest
from test_conformance import (
    ALL,
    LOCKSTEP,
    LOCKSTEP_NOT_APPLICABLE,
    REALTIME_SHARED_MACHINE,
    STALL_ALLOWANCE,
    STALL_S,
    UNTIMED,
    Watcher,
    by_status,
    loop_closed_blocked_by_the_machine,
    run_suite,
    statuses,
    suite_answer_lag_max,
)

from helpers import GIVE_UP_S, Process, console_script, wait_until
from slidercrank_interface import contract_qos as itf
from slidercrank_msgs.msg import PlantStatus
from slidercrank_rig_example import protocol as p
from slidercrank_rig_example.cia402 import ErrorCode, State, state_of
from slidercrank_rig_example.client import DeviceClient

pytestmark = pytest.mark.graph

# No commander in the fault tests: a command timeout would be latched first (the first fault
# wins) and hide the device's; the kit's watchdog has its own tests.
NO_COMMANDER = ("-p", "command_timeout:=60.0", "-p", "wait_for_subscribers:=0")
IO_TIMEOUT = ("-p", "io_timeout:=0.5")  # a loaded shared machine stalls a process 0.1-0.4 s


def start_device(tmp_path: Path, *params: str) -> tuple[Process, int]:
    """``slidercrank-rig-device`` on a free port; the process and its port."""
    args = [console_script("slidercrank-rig-device"), "-p", "port=0"]
    for item in params:
        args += ["-p", item]
    proc = Process(args, log=tmp_path / "device.log")
    wait_until(lambda: "listening on" in proc.output(), GIVE_UP_S, what="the device to listen")
    found = re.search(r"listening on [0-9.]+:(\d+)", proc.output())
    assert found, proc.output()
    return proc, int(found.group(1))


def start_driver(tmp_path: Path, port: int, *ros_args: str) -> Process:
    return Process(
        [
            console_script("slidercrank-rig-driver"),
            "--ros-args",
            "-p",
            f"device_port:={port}",
            *ros_args,
        ],
        log=tmp_path / "driver.log",
    )


def stop_both(drv: Process, dev: Process) -> None:
    """Stop the driver and the device, both whatever the other's end (a failed driver stop once
    left the realtime device running at SCHED_FIFO under the rest of the suite), then require
    clean exits."""
    drv_rc = drv.stop()
    dev_rc = dev.stop()
    assert drv_rc == 0, drv.output()
    assert dev_rc == 0, dev.output()


def inject(port: int, kind: p.InjectKind, code: int = 0) -> None:
    """Send the device an INJECT frame from a socket of the test (it takes them from anyone)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(p.encode(p.Inject(kind, code, 0), 0), ("127.0.0.1", port))


def test_rig_driver_realtime_conforms(tmp_path):
    """As the emulator's realtime test (test_conformance.py): when the suite measured its own
    answers later than the stall allowance, this machine was too loaded to judge timing, and
    only the untimed clauses must pass; otherwise all must."""
    dev, port = start_device(tmp_path)
    drv = start_driver(tmp_path, port, *REALTIME_SHARED_MACHINE, *IO_TIMEOUT)
    try:
        # With the suite's closed-loop phase (its default: 10 s under the project's controller
        # and recorder), which a read waiting for the drive's clock failed (docs/rig-example.md).
        rc, report = run_suite(tmp_path, "realtime", "--window", "2", *STALL_ALLOWANCE)
    finally:
        stop_both(drv, dev)
    assert report["header"]["clock mode"] == "realtime"
    lag = suite_answer_lag_max(report)
    if lag is not None and lag > STALL_S:
        assert by_status(report, "pass") >= UNTIMED, (statuses(report), f"answer lag {lag} s")
        not_judged = sorted(ALL - by_status(report, "pass"))
        print(f"\nthe suite answered up to {lag:.3f} s late: {not_judged}")
        return
    judged = ALL - loop_closed_blocked_by_the_machine(report)
    assert by_status(report, "pass") >= judged, (statuses(report), f"answer lag {lag} s")
    assert by_status(report, "fail") <= ALL - judged, statuses(report)
    assert (rc == 0 and report["conforms"]) or judged != ALL


def test_rig_driver_lockstep_conforms(tmp_path):
    dev, port = start_device(tmp_path, "clock_mode=lockstep")
    drv = start_driver(tmp_path, port, *LOCKSTEP, *IO_TIMEOUT)
    try:
        rc, report = run_suite(tmp_path, "lockstep", "--window", "2")
    finally:
        stop_both(drv, dev)
    assert report["header"]["clock mode"] == "lockstep"
    assert by_status(report, "n/a") == LOCKSTEP_NOT_APPLICABLE, statuses(report)
    assert by_status(report, "pass") == ALL - LOCKSTEP_NOT_APPLICABLE, statuses(report)
    assert rc == 0


@dataclass
class Rig:
    dev: Process
    port: int
    drv: Process
    watcher: Watcher
    status: list[PlantStatus]


@pytest.fixture
def rig(tmp_path, rclpy_context):
    """Device + driver (realtime, no commander) and a watcher of plant_status."""
    dev, port = start_device(tmp_path)
    drv = start_driver(tmp_path, port, *NO_COMMANDER, *IO_TIMEOUT)
    watcher = Watcher(rclpy_context, itf.DEFAULT_NAMESPACE)
    watcher.follow(PlantStatus, itf.TOPIC_PLANT_STATUS)
    status = watcher.history[itf.TOPIC_PLANT_STATUS]
    watcher.spin_until(
        lambda: (
            bool(status) and status[-1].samples_published > 500 and status[-1].lifecycle_state == 3
        ),
        GIVE_UP_S,
        "the driver active and publishing",
    )
    assert status[-1].fault == PlantStatus.FAULT_NONE, status[-1].fault_message
    try:
        yield Rig(dev, port, drv, watcher, status)
    finally:
        watcher.close()
        drv.stop()
        dev.stop()


def latched(watcher: Watcher, status: list[PlantStatus]) -> PlantStatus:
    """The first status with a fault; then that the driver still publishes, at 0 N."""
    watcher.spin_until(
        lambda: status[-1].fault != PlantStatus.FAULT_NONE, GIVE_UP_S, "a latched fault"
    )
    first = status[-1]
    watcher.spin_until(
        lambda: status[-1].samples_published > first.samples_published + 100,
        GIVE_UP_S,
        "samples after the fault",
    )
    last = status[-1]
    assert (last.fault, last.fault_message) == (first.fault, first.fault_message)  # latched
    assert last.applied_force == 0.0
    print(f"\nlatched: {first.fault_message}")
    return first


def test_device_killed_latches_a_fault_naming_the_connection(rig):
    rig.dev.stop(sig=9)
    s = latched(rig.watcher, rig.status)
    assert s.fault == PlantStatus.FAULT_DEVICE
    assert "connection" in s.fault_message
    assert f"127.0.0.1:{rig.port}" in s.fault_message


def test_device_closing_latches_a_fault_naming_the_connection(rig):
    inject(rig.port, p.InjectKind.CLOSE)
    s = latched(rig.watcher, rig.status)
    assert s.fault == PlantStatus.FAULT_DEVICE
    assert "closed the connection" in s.fault_message
    assert rig.dev.wait_exit("the device to close") == 0


def test_device_fault_latches_a_fault_naming_the_drive_fault(rig):
    inject(rig.port, p.InjectKind.FAULT, ErrorCode.CURRENT)
    s = latched(rig.watcher, rig.status)
    assert s.fault == PlantStatus.FAULT_DEVICE
    assert "0x2310 continuous over-current" in s.fault_message


def test_silent_device_latches_an_io_timeout(rig):
    inject(rig.port, p.InjectKind.SILENT)
    s = latched(rig.watcher, rig.status)
    assert s.fault == PlantStatus.FAULT_DEVICE
    assert "I/O timeout 500 ms" in s.fault_message


def test_driver_killed_trips_the_drive_watchdog(rig):
    rig.drv.stop(sig=9)
    client = DeviceClient("127.0.0.1", rig.port, 5.0)

    def faulted() -> bool:  # CONNECT / HELLO only: asking does not change the drive's state
        hello = client.connect()
        return state_of(hello.statusword) is State.FAULT and hello.error_code == 0x8130

    wait_until(faulted, GIVE_UP_S, what="the drive's watchdog fault 0x8130")
    assert client.state is State.FAULT
    client.fault_reset()
    assert client.state is State.SWITCHED_ON
    client.close()
