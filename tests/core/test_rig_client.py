"""The example rig's client against its device over real UDP on the loopback (no ROS): the CiA 402
sequence of open / enable / disable / close, samples in order, forces applied, reset, fault
query and fault reset, and each failure named: I/O timeout, connection closed or refused,
corrupted frames dropped and counted."""

from __future__ import annotations

import itertools
import socket
import threading
import time
from collections.abc import Iterator

import pytest

from helpers import GIVE_UP_S, wait_until
from slidercrank_rig_example import protocol as p
from slidercrank_rig_example.cia402 import Command, ErrorCode, State
from slidercrank_rig_example.client import (
    DeviceClient,
    DeviceConnectionError,
    DeviceFaultError,
    DeviceRefusedError,
    DeviceTimeoutError,
)
from slidercrank_rig_example.device import DeviceServer
from slidercrank_rig_example.device_core import DeviceCore, DeviceParams

IO_TIMEOUT_S = 5.0  # generous: a loaded machine is only slower; the timeout test sets its own


class Running:
    """A device server in a thread of this process."""

    def __init__(self, **changes: object) -> None:
        params = DeviceParams(port=0, thread_priority=0, **changes)  # type: ignore[arg-type]
        self.server = DeviceServer(DeviceCore(params))
        self.port = self.server.address[1]
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.thread.start()

    def client(self, io_timeout: float = IO_TIMEOUT_S) -> DeviceClient:
        return DeviceClient("127.0.0.1", self.port, io_timeout)

    def stop(self) -> None:
        self.server.stop()
        self.thread.join(timeout=10.0)
        assert not self.thread.is_alive()


@pytest.fixture
def lockstep() -> Iterator[Running]:
    dev = Running(clock_mode="lockstep")
    yield dev
    dev.stop()


@pytest.fixture
def realtime() -> Iterator[Running]:
    dev = Running(clock_mode="realtime")
    yield dev
    dev.stop()


def test_open_enable_disable_close_walk_the_cia402_states(lockstep):
    c = lockstep.client()
    hello = c.open()
    assert (hello.period_ns, hello.lockstep) == (1_000_000, 1)
    assert c.state is State.SWITCHED_ON
    assert lockstep.server.core.machine.state is State.SWITCHED_ON
    c.enable()
    assert lockstep.server.core.machine.state is State.OPERATION_ENABLED
    c.disable()
    assert c.state is State.SWITCHED_ON
    c.close()
    assert lockstep.server.core.machine.state is State.SWITCH_ON_DISABLED
    wait_until(lambda: lockstep.server.peer is None, GIVE_UP_S, what="the device to take CLOSE")


def test_lockstep_steps_once_per_force_and_applies_it(lockstep):
    c = lockstep.client()
    c.open()
    first = c.read_now()
    assert first.k == 0
    c.enable()
    for k in range(1, 6):
        c.write_force(1.5)
        s = c.read()
        assert (s.k, s.force) == (k, 1.5)
    assert c.read_now().k == 5  # READ does not step
    assert c.samples_skipped == 0
    assert lockstep.server.received.lost == 0
    c.close()


def test_a_controlword_the_drive_refuses_is_named(lockstep):
    c = lockstep.client()
    c.open()
    c._command(Command.DISABLE_VOLTAGE, State.SWITCH_ON_DISABLED)
    with pytest.raises(
        DeviceRefusedError,
        match="refused 'enable operation': it is in 'switch on disabled', expected 'operation",
    ):
        c.enable()
    assert lockstep.server.core.machine.refused == 1
    c.close()


def test_force_before_enable_is_not_applied(lockstep):
    c = lockstep.client()
    c.open()
    c.write_force(2.0)
    assert c.read().force == 0.0
    assert lockstep.server.core.forces_ignored == 1
    c.close()


def test_realtime_reads_the_newest_sample_never_an_older_one(realtime):
    c = realtime.client()
    c.open()
    c.enable()
    ks = []
    for _ in range(300):
        c.write_force(0.5)
        ks.append(c.read(wait=5e-4).k)
        time.sleep(1e-3)
    steps = [b - a for a, b in itertools.pairwise(ks)]
    assert min(steps) >= 0  # never back in time; 0: the last one again (no new one yet)
    assert c.samples_repeated == steps.count(0)
    assert c.samples_skipped == sum(s - 1 for s in steps if s > 1)
    assert ks[-1] > ks[0]
    assert c.read(wait=5e-4).force == 0.5
    c.close()


def test_reset_puts_the_mechanism_at_the_angle_and_a_fault_refuses_it(lockstep):
    c = lockstep.client()
    c.open()
    c.reset(2.0, 0.5)
    s = c.read_now()
    assert (s.theta, s.theta_dot) == (2.0, 0.5)
    c.inject(p.InjectKind.FAULT, ErrorCode.CURRENT)
    with pytest.raises(DeviceRefusedError, match="refused the reset: the drive is in FAULT"):
        c.reset(1.0, 0.0)
    c.close()


def test_a_device_fault_is_reported_and_cleared_by_a_fault_reset(lockstep):
    c = lockstep.client()
    c.open()
    c.enable()
    assert c.fault() is None
    c.inject(p.InjectKind.FAULT, ErrorCode.TEMPERATURE)
    c.write_force(1.0)
    s = c.read()
    assert s.force == 0.0
    assert c.state is State.FAULT
    where = f"127.0.0.1:{lockstep.port}"
    assert c.fault() == f"device fault 0x4310 excess temperature of the drive (drive at {where})"
    with pytest.raises(DeviceFaultError, match="0x4310"):
        c.disable()  # a drive in FAULT leaves it by a fault reset only
    c.fault_reset()
    assert c.state is State.SWITCHED_ON
    assert c.fault() is None
    c.enable()
    c.write_force(1.0)
    assert c.read().force == 1.0
    c.close()


def test_open_refuses_a_faulted_drive_naming_its_fault(lockstep):
    lockstep.server.core.fault(ErrorCode.SENSOR)
    c = lockstep.client()
    with pytest.raises(DeviceFaultError, match="0x7300 encoder or load cell fault") as info:
        c.open()
    assert info.value.error_code == 0x7300
    c.fault_reset()
    assert c.state is State.SWITCHED_ON
    c.close()


def test_a_silent_device_is_an_io_timeout(lockstep):
    c = lockstep.client(io_timeout=0.2)
    c.open()
    c.inject(p.InjectKind.SILENT, duration_ms=0)
    c.write_force(0.0)
    with pytest.raises(
        DeviceTimeoutError, match=r"no SAMPLE from the device .* I/O timeout 200 ms"
    ):
        c.read()


def test_a_closing_device_is_a_closed_connection(lockstep):
    c = lockstep.client()
    c.open()
    c.inject(p.InjectKind.CLOSE)
    with pytest.raises(DeviceConnectionError, match="closed the connection"):
        for _ in range(100):
            c.read_now()
    lockstep.thread.join(timeout=10.0)
    assert not lockstep.thread.is_alive()


def test_a_device_that_is_gone_is_a_refused_connection(lockstep):
    c = lockstep.client()
    c.open()
    # As a killed process: its port closes and it sends no CLOSE.
    lockstep.server._send = lambda *args, **kwargs: None  # type: ignore[method-assign]
    lockstep.server.stop()
    lockstep.thread.join(timeout=10.0)
    c.write_force(0.0)  # answered by the kernel: port unreachable
    with pytest.raises(DeviceConnectionError, match=r"connection to the device at .* lost"):
        c.read()


def test_a_device_gone_while_a_read_waits_is_a_refused_connection_not_a_timeout(lockstep):
    c = lockstep.client(io_timeout=2.0)
    c.open()
    lockstep.server._send = lambda *args, **kwargs: None  # type: ignore[method-assign]
    lockstep.server.stop()
    lockstep.thread.join(timeout=10.0)
    # Nothing is sent while the read waits but its probes, whose "port unreachable" tells.
    with pytest.raises(DeviceConnectionError, match=r"connection to the device at .* lost"):
        c.read()


def test_the_fault_query_asks_the_drive(lockstep):
    c = lockstep.client()
    c.open()
    lockstep.server.core.fault(ErrorCode.SENSOR)  # from the drive's side, no frame sent
    assert c.fault() is None  # what the client last heard
    status = c.query()
    assert (status.error_code, c.state) == (ErrorCode.SENSOR, State.FAULT)
    assert "0x7300" in (c.fault() or "")
    c.close()


def test_connect_leaves_the_drive_as_it_is(lockstep):
    c = lockstep.client()
    c.open()
    c.enable()
    other = lockstep.client()
    hello = other.connect()
    assert hello.statusword == lockstep.server.core.machine.statusword
    assert lockstep.server.core.machine.state is State.OPERATION_ENABLED


def test_corrupted_frames_are_dropped_and_counted(lockstep):
    c = lockstep.client()
    c.open()
    # A datagram from the device that is not a valid frame (a CLOSE with a broken CRC):
    # refused, counted, ignored.
    assert c._sock is not None
    broken = bytearray(p.encode(p.Close(), 999))
    broken[-1] ^= 0xFF
    lockstep.server.sock.sendto(bytes(broken), c._sock.getsockname())
    s = c.read_now()
    assert s.k == 0
    assert c.bad_frames == 1
    c.close()


def test_the_device_counts_lost_frames_of_its_peer(lockstep):
    c = lockstep.client()
    c.open()
    skipped = next(c._seq) + 1  # as if this frame and 49 more had been lost on the way
    c._seq = itertools.count(skipped + 49)
    c.read_now()
    assert lockstep.server.received.lost == 50
    c.close()


def test_realtime_reads_after_a_reset_are_of_the_new_state(realtime):
    c = realtime.client()
    c.open()
    for _ in range(20):
        c.read()
    c.reset(2.5, 0.0)
    s = c.read()  # the samples queued before the reset's ACK are dropped
    assert abs(s.theta - 2.5) < 0.02, s  # at most a few ms after it (it was at ~1.5 rad)
    c.close()


def test_a_request_whose_answer_is_lost_is_sent_again(lockstep):
    c = lockstep.client(io_timeout=2.0)
    c.open()
    c.inject(p.InjectKind.SILENT, duration_ms=200)  # the device drops what it gets meanwhile
    c.enable()
    assert c.state is State.OPERATION_ENABLED
    assert lockstep.server.core.machine.state is State.OPERATION_ENABLED


def test_a_request_after_the_receive_buffer_filled_is_answered(realtime):
    # Nobody reads for a while (a driver between configure and activate): the streamed samples
    # fill the socket's buffer, which then drops what comes next, the answer included.
    c = realtime.client(io_timeout=2.0)
    c.open()
    time.sleep(1.0)
    c.enable()
    assert realtime.server.core.machine.state is State.OPERATION_ENABLED
    c.close()


def test_a_reader_that_stalled_gets_the_newest_sample_at_once(realtime):
    c = realtime.client()
    c.open()
    first = c.read_now()
    time.sleep(0.3)  # a driver not run for 0.3 s: ~300 samples arrive meanwhile
    started = time.monotonic()
    s = c.read(wait=5e-4)
    assert time.monotonic() - started < 0.1  # it did not wait for the drive
    assert s.k - first.k >= 200  # the newest, not the oldest of what came meanwhile
    assert c.samples_skipped == s.k - first.k - 1
    c.close()


def test_realtime_reads_repeat_the_last_sample_until_the_io_timeout(realtime):
    c = realtime.client(io_timeout=0.3)
    c.open()
    last = c.read_now()
    c.inject(p.InjectKind.SILENT, duration_ms=0)
    c.read(wait=0.0)  # may be one that came with the ACK
    repeated = c.read(wait=0.0)
    assert repeated.k >= last.k
    assert c.read(wait=0.0) == repeated
    assert c.samples_repeated >= 2
    time.sleep(0.35)
    with pytest.raises(DeviceTimeoutError, match=r"no SAMPLE .* I/O timeout 300 ms"):
        c.read(wait=0.0)


def test_a_stall_of_the_device_itself_does_not_trip_its_watchdog():
    # The device process not run for longer than its watchdog while the host kept sending:
    # its late steps first take what arrived, so the watchdog judges the host, not the stall.
    params = DeviceParams(port=0, thread_priority=0, watchdog_timeout=0.05)
    server = DeviceServer(DeviceCore(params))
    host = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def taken() -> bool:
        server._drain()
        return server.received.last == seq

    try:
        host.connect(server.address)
        for seq, msg in enumerate(
            (p.Connect(), p.ControlWord(0x06), p.ControlWord(0x07), p.ControlWord(0x0F))
        ):
            host.send(p.encode(msg, seq))
        wait_until(taken, GIVE_UP_S, what="the device to take the controlwords")
        assert server.core.machine.state is State.OPERATION_ENABLED
        seq += 1
        host.send(p.encode(p.Force(1.0), seq))
        wait_until(taken, GIVE_UP_S, what="the device to take the force")
        forced = time.monotonic_ns()
        for _ in range(10):  # the host goes on sending while the device is not run
            time.sleep(0.01)
            seq += 1
            host.send(p.encode(p.Force(1.0), seq))
        # A deadline of the stall, 80 ms after the last force the device took before it.
        server.tick(forced + 80_000_000)
        assert server.core.machine.state is State.OPERATION_ENABLED
        assert server.deadline_misses == 1
        assert server.received.last == seq
    finally:
        host.close()
        server.sock.close()
