"""``slidercrank-rig-device``: the example device process (drive + encoders + load cell) on UDP.

It stands for the lab's hardware, so it is not a ROS node: one socket, one loop, the behaviour
in :class:`~slidercrank_rig_example.device_core.DeviceCore`.

* ``realtime``: its own clock, absolute deadlines every period (``rate_hz``); at each it runs
  the watchdog, steps the mechanism with the held force and streams the SAMPLE to its peer (the
  host that sent CONNECT). Between deadlines it answers frames. A deadline missed is stepped
  late (the mechanism keeps wall time); more than ``RESYNC_S`` behind, it starts a new grid.
* ``lockstep``: no clock; each FORCE frame applies the force over one step and answers with
  the new SAMPLE, READ answers with the current one. Paced by the host alone.

Fault injection for tests (INJECT frames, from any address): a FAULT with a given error code,
going SILENT (nothing sent, nothing read) for a while or for good, and CLOSE (CLOSE frame to the
peer, socket closed, process ends 0). SIGINT/SIGTERM end it the same way as CLOSE.
On start it prints ``listening on HOST:PORT`` (the bound port when ``port`` is 0).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import select
import signal
import socket
import sys
import time
from pathlib import Path
from types import FrameType as StackFrame

from slidercrank_interface.cli_args import ArgumentParser, fail
from slidercrank_interface.package_files import shipped_file
from slidercrank_interface.realtime import refusal_warning, set_thread_priority
from slidercrank_interface.table import (
    ParameterError,
    coerce_mapping,
    load_ros_params_yaml,
)
from slidercrank_model.physical_params import PHYSICS_KEYS, PlantParams
from slidercrank_rig_example import protocol as p
from slidercrank_rig_example.device_core import DeviceCore, DeviceParams, ResetRefusal

DEFAULT_PARAMS = shipped_file("slidercrank_rig_example", "config/device.yaml", __file__)
RESYNC_S = 1.0  # realtime: further behind than this, the device starts a new deadline grid [s]
LOCKSTEP_POLL_S = 0.1  # lockstep: how often the blocked loop looks at the stop flag [s]


class DeviceServer:
    """The device's socket loop around a :class:`DeviceCore`."""

    def __init__(self, core: DeviceCore) -> None:
        self.core = core
        prm = core.params
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((prm.host, prm.port))
        self.sock.setblocking(False)
        self.address: tuple[str, int] = self.sock.getsockname()
        self.peer: tuple[str, int] | None = None
        self.lockstep = prm.clock_mode == "lockstep"
        self.period_ns = prm.period_ns
        self._seq = 0
        self.received = p.SequenceCounter()
        self.bad_frames = 0
        self.deadline_misses = 0
        self._silent_until: float | None = None  # monotonic [s]; inf: for good
        self.running = True

    # --- sending -------------------------------------------------------------------------------
    def _send(self, payload: p.Payload, to: tuple[str, int] | None = None) -> None:
        to = to or self.peer
        if to is None or self._silent():
            return
        frame = p.encode(payload, self._seq)
        self._seq += 1
        # A peer that is gone: its watchdog (and ours) take it from here.
        with contextlib.suppress(OSError):
            self.sock.sendto(frame, to)

    def _silent(self) -> bool:
        if self._silent_until is None:
            return False
        if time.monotonic() < self._silent_until:
            return True
        self._silent_until = None
        return False

    def _now_ns(self) -> int:
        return self.core.k * self.period_ns if self.lockstep else time.monotonic_ns()

    # --- receiving -----------------------------------------------------------------------------
    def _drain(self) -> None:
        while self.running:
            try:
                data, sender = self.sock.recvfrom(p.MAX_FRAME)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # an ICMP error of an earlier send: nothing to read
                continue
            if self._silent():
                continue
            try:
                seq, msg = p.decode(data)
            except p.FrameError:
                self.bad_frames += 1
                continue
            self._handle(seq, msg, sender)

    def _handle(self, seq: int, msg: p.Payload, sender: tuple[str, int]) -> None:
        core = self.core
        if isinstance(msg, p.Inject):
            self._send(p.Ack(p.FrameType.INJECT, seq, 1, 0), sender)
            self._inject(msg)
            return
        if isinstance(msg, p.Connect):
            self.peer = sender
            self.received.restart()
            self.received.take(seq)
            st = core.status()
            self._send(
                p.Hello(
                    self.period_ns,
                    round(core.params.watchdog_timeout * 1e9),
                    int(self.lockstep),
                    st.statusword,
                    st.error_code,
                )
            )
            return
        if sender != self.peer or not self.received.take(seq):
            return  # a stranger's frame, or a duplicate / late one of the peer
        if isinstance(msg, p.Force):
            core.force(msg.force, self._now_ns())
            if self.lockstep:
                self._send(core.step(self._now_ns() + self.period_ns))
        elif isinstance(msg, p.ControlWord):
            self._send(core.controlword(msg.controlword, self._now_ns()))
        elif isinstance(msg, p.Read):
            self._send(core.sample())
        elif isinstance(msg, p.Query):
            self._send(core.status())
        elif isinstance(msg, p.Reset):
            refusal = core.reset(msg.theta0, msg.theta_dot0)
            ok = int(refusal is ResetRefusal.NONE)
            self._send(p.Ack(p.FrameType.RESET, seq, ok, refusal))
        elif isinstance(msg, p.Close):
            core.controlword(0, self._now_ns())  # disable voltage: a host gone leaves it safe
            self.peer = None

    def _inject(self, msg: p.Inject) -> None:
        if msg.kind == p.InjectKind.FAULT:
            self.core.fault(msg.code)
        elif msg.kind == p.InjectKind.SILENT:
            self._silent_until = (
                math.inf if msg.duration_ms == 0 else time.monotonic() + msg.duration_ms * 1e-3
            )
        elif msg.kind == p.InjectKind.CLOSE:
            self.stop()

    # --- the loops -----------------------------------------------------------------------------
    def stop(self) -> None:
        """End the loop at its next pass (signal handlers, CLOSE injection)."""
        self.running = False

    def _close(self) -> None:
        self._silent_until = None
        self._send(p.Close())
        self.sock.close()

    def run(self) -> None:
        """Serve until :meth:`stop` (realtime or lockstep, as the table says), then send CLOSE
        to the peer and close the socket."""
        try:
            self._lockstep_loop() if self.lockstep else self._realtime_loop()
        finally:
            self._close()

    def _lockstep_loop(self) -> None:
        while self.running:
            select.select([self.sock], [], [], LOCKSTEP_POLL_S)
            self._drain()

    def _realtime_loop(self) -> None:
        deadline = time.monotonic_ns() + self.period_ns
        while self.running:
            deadline = self.tick(deadline)

    def tick(self, deadline: int) -> int:
        """One pass of the realtime loop: step if ``deadline`` [ns, monotonic] has come, else
        answer frames until it comes; the next deadline."""
        period = self.period_ns
        now = time.monotonic_ns()
        if now < deadline:
            readable, _, _ = select.select([self.sock], [], [], (deadline - now) * 1e-9)
            if readable:
                self._drain()
            return deadline
        if now - deadline > period:
            self.deadline_misses += 1
            # This process was not run for a while: what the host sent meanwhile is taken
            # first, so the watchdog judges the host, not our own stall.
            self._drain()
        if now - deadline > RESYNC_S * 1e9:
            deadline = now  # a stall this long: a new grid, not a burst of catch-up
        self._send(self.core.step(deadline))
        return deadline + period


def load_params(path: Path, overrides: list[str]) -> tuple[DeviceParams, PlantParams]:
    """The device table and the physics from a ROS-style parameter file plus ``key=value``s.

    :raises ParameterError: unreadable file, unknown key, wrong type or out of range.
    """
    raw = load_ros_params_yaml(path, "device")
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep:
            raise ParameterError(f"-p {item!r}: expected key=value")
        raw[key] = _yaml_scalar(value)
    device_keys = {k for k in raw if k not in PHYSICS_KEYS}
    physics = PlantParams.from_mapping(raw, ignore_unknown=device_keys)
    device = DeviceParams(**coerce_mapping(DeviceParams, raw, ignore_unknown=PHYSICS_KEYS))
    return device, physics


def _yaml_scalar(text: str) -> object:
    import yaml

    return yaml.safe_load(text)


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``slidercrank-rig-device``."""
    parser = ArgumentParser(prog="slidercrank-rig-device", description=__doc__)
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument(
        "--params-file",
        type=Path,
        default=DEFAULT_PARAMS,
        help="device parameters (and physics), ROS parameter-file format",
    )
    parser.add_argument(
        "-p", action="append", default=[], metavar="KEY=VALUE", help="override (repeatable)"
    )
    args = parser.parse_args(argv)
    try:
        device, physics = load_params(args.params_file, args.p)
        server = DeviceServer(DeviceCore(device, physics))
    except (ParameterError, OSError) as exc:
        return fail("slidercrank-rig-device", exc)
    refused = set_thread_priority(device.thread_priority)
    if refused is not None:
        print(refusal_warning(device.thread_priority, refused), file=sys.stderr, flush=True)

    def _stop(signum: int, frame: StackFrame | None) -> None:
        server.stop()

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    host, port = server.address
    print(f"listening on {host}:{port} ({device.clock_mode}, {device.rate_hz:g} Hz)", flush=True)
    server.run()
    print(
        f"closed: {server.core.k} samples, {server.deadline_misses} deadline misses, "
        f"{server.received.lost} frames lost, {server.bad_frames} corrupted",
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
