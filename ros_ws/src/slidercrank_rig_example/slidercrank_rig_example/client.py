"""The host's side of the device protocol: a blocking client over a connected UDP socket.

No rclpy: the driver glue calls it, and so can a lab's bench script. Every failure is an
exception whose message names the cause and the device's address:

* :class:`DeviceTimeoutError`: no answer within ``io_timeout`` (the device went silent, or is slow);
* :class:`DeviceConnectionError`: the device closed the connection (CLOSE frame) or is gone
  (the kernel's ICMP "port unreachable" on the loopback: ``ECONNREFUSED``);
* :class:`DeviceFaultError`: the drive reports FAULT, with its CiA 402 error code;
* :class:`DeviceRefusedError`: a controlword or a reset the device did not carry out.

Samples the device streams (realtime) are kept as they arrive; :meth:`DeviceClient.read`
returns the newest one not yet returned. A corrupted datagram is dropped and counted, and the
frames skipped are counted by the sequence counter.
"""

from __future__ import annotations

import contextlib
import itertools
import select
import socket
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import TypeVar

from slidercrank_rig_example import cia402
from slidercrank_rig_example import protocol as p
from slidercrank_rig_example.cia402 import Command, State
from slidercrank_rig_example.device_core import RESET_REFUSAL_TEXT, ResetRefusal

T = TypeVar("T")
MAX_BACKLOG = 500  # lockstep: answers kept unread at most (one per FORCE, so a few at most)
RECEIVE_BUFFER_BYTES = 1 << 20  # the samples of a reader's stall of ~0.5 s (~1 kB of buffer each)
RETRIES = 4  # an unanswered request is sent again every io_timeout / RETRIES


class DeviceError(RuntimeError):
    """Something went wrong talking to the device (the message says what)."""


class DeviceTimeoutError(DeviceError):
    """No answer from the device within the I/O timeout."""


class DeviceConnectionError(DeviceError):
    """The connection to the device is closed or lost."""


class DeviceFaultError(DeviceError):
    """The drive is in FAULT; ``error_code`` is its CiA 402 error code."""

    def __init__(self, message: str, error_code: int) -> None:
        super().__init__(message)
        self.error_code = error_code


class DeviceRefusedError(DeviceError):
    """The device did not carry out a request."""


class DeviceClient:
    """A connection to one example device.

    :param host: the device's address.
    :param port: its UDP port.
    :param io_timeout: longest wait for any answer or sample [s].
    """

    def __init__(self, host: str, port: int, io_timeout: float) -> None:
        self.where = f"{host}:{port}"
        self.io_timeout = io_timeout
        self._addr = (host, port)
        self._sock: socket.socket | None = None
        self._lock = threading.Lock()  # the driver's loop and service threads share the socket
        self._seq = itertools.count()  # next() is atomic: the loop and service threads send
        self.received = p.SequenceCounter()
        self.bad_frames = 0
        self.hello: p.Hello | None = None
        self.status = p.StatusWord(0, 0)
        self._queue: deque[p.SampleFrame] = deque(maxlen=4 * MAX_BACKLOG)  # not returned yet
        self._returned_k = -1
        self.samples_skipped = 0  # device samples never returned (lost or overtaken)
        self.samples_repeated = 0  # realtime reads that gave the last sample again
        self._last: p.SampleFrame | None = None
        self._last_arrival = 0.0  # monotonic time of the last SAMPLE received [s]
        self._next_probe = 0.0  # realtime: no QUERY before this while the drive is silent
        self._last_controlword = 0
        self._closed = False  # the device sent CLOSE
        self._replies: deque[p.Payload] = deque(maxlen=16)  # answers not yet waited for

    # --- CiA 402 sequence ----------------------------------------------------------------------
    def connect(self) -> p.Hello:
        """Connect (CONNECT / HELLO) without changing the drive's state."""
        if self._sock is not None:
            self._sock.close()
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
        self._sock.connect(self._addr)
        self._sock.setblocking(False)
        self.received.restart()
        self._queue.clear()
        self._returned_k = -1
        self._closed = False
        hello = self._request(p.Connect(), p.Hello, "HELLO")
        self.hello = hello
        self.status = p.StatusWord(hello.statusword, hello.error_code)
        return hello

    def open(self) -> p.Hello:
        """Connect and bring the drive to SWITCHED_ON (shutdown, switch on).

        :raises DeviceFaultError: the drive is in FAULT (:meth:`fault_reset` first).
        """
        hello = self.connect()
        self._check_fault()
        if self.state is not State.SWITCH_ON_DISABLED:
            self._command(Command.DISABLE_VOLTAGE, State.SWITCH_ON_DISABLED)
        self._command(Command.SHUTDOWN, State.READY_TO_SWITCH_ON)
        self._command(Command.SWITCH_ON, State.SWITCHED_ON)
        return hello

    def enable(self) -> None:
        """SWITCHED_ON → OPERATION_ENABLED: the drive applies forces from now on."""
        self._command(Command.ENABLE_OPERATION, State.OPERATION_ENABLED)

    def disable(self) -> None:
        """OPERATION_ENABLED → SWITCHED_ON: the force is 0 N."""
        self._command(Command.DISABLE_OPERATION, State.SWITCHED_ON)

    def fault_reset(self) -> None:
        """FAULT → SWITCH_ON_DISABLED → SWITCHED_ON (fault reset acts on a rising edge)."""
        if self._last_controlword & cia402.CW_FAULT_RESET:
            self._controlword(cia402.CONTROLWORD[Command.DISABLE_VOLTAGE])
        self._command(Command.FAULT_RESET, State.SWITCH_ON_DISABLED)
        self._command(Command.SHUTDOWN, State.READY_TO_SWITCH_ON)
        self._command(Command.SWITCH_ON, State.SWITCHED_ON)

    def close(self) -> None:
        """Disable voltage and say CLOSE, as far as the device still answers; then close."""
        if self._sock is None:
            return
        try:
            self._controlword(cia402.CONTROLWORD[Command.DISABLE_VOLTAGE])
            self._send(p.Close())
        except DeviceError:
            pass  # a device already gone has nothing to disable
        self._sock.close()
        self._sock = None

    # --- the cycle -----------------------------------------------------------------------------
    def read(self, wait: float = 0.0) -> p.SampleFrame:
        """The next sample.

        Lockstep: the answer to the last FORCE, in order, waiting up to the I/O timeout.
        Realtime: the newest sample the drive streamed, as a drive's encoders are sampled on the
        host's own clock; if none came since the last read it waits up to ``wait`` [s] for one
        (default: not at all), then gives the last one again (counted in ``samples_repeated``;
        the ones overtaken are counted in ``samples_skipped``). A loop on its own deadlines
        passes no wait: one that waits for the drive's next sample is paced by the drive's clock
        once it is late, and never catches up (docs/rig-example.md). Only when no sample came
        for the I/O timeout is it an error (and before the first sample it waits for one).
        """
        with self._lock:
            self._pump(0.0)
            if self.hello is not None and self.hello.lockstep:
                if not self._queue:
                    self._wait_locked(self._has_sample, "SAMPLE", probe=True)
                if len(self._queue) > MAX_BACKLOG:
                    del self._queue[0]
                return self._returned(self._queue.popleft())
            if not self._queue:
                now = time.monotonic()
                silent = now - self._last_arrival
                if self._last is None:
                    self._wait_locked(self._has_sample, "SAMPLE", probe=True)
                elif silent > self.io_timeout:
                    raise DeviceTimeoutError(
                        f"no SAMPLE from the device at {self.where} within the I/O timeout "
                        f"{self.io_timeout * 1e3:g} ms"
                    )
                else:
                    if silent > self.io_timeout / RETRIES and now > self._next_probe:
                        self._send(p.Query())  # a closed port answers "unreachable"
                        self._next_probe = now + self.io_timeout / RETRIES
                    if wait > 0.0:
                        with contextlib.suppress(DeviceTimeoutError):
                            self._wait_locked(self._has_sample, "SAMPLE", now + wait)
            if not self._queue:
                self.samples_repeated += 1
                assert self._last is not None
                return self._last
            newest = self._queue.pop()
            self._queue.clear()
            return self._returned(newest)

    def read_now(self) -> p.SampleFrame:
        """The device's current sample: the next one it sends after this call (lockstep: it is
        asked for one with READ, no step)."""
        with self._lock:
            self._pump(0.0)
            self._queue.clear()
            if self.hello is not None and self.hello.lockstep:
                self._send(p.Read())
            self._wait_locked(self._has_sample, "SAMPLE", probe=True)
            newest = self._queue.pop()
            self._queue.clear()
            return self._returned(newest)

    @staticmethod
    def _close_queued(sock: socket.socket) -> bool:
        while True:
            try:
                if isinstance(p.decode(sock.recv(p.MAX_FRAME))[1], p.Close):
                    return True
            except (OSError, p.FrameError):
                return False

    def _has_sample(self) -> bool:
        return bool(self._queue)

    def _returned(self, sample: p.SampleFrame) -> p.SampleFrame:
        self._last = sample
        if self._returned_k >= 0:
            self.samples_skipped += max(0, sample.k - self._returned_k - 1)
        self._returned_k = sample.k
        return sample

    def write_force(self, force: float) -> None:
        """Send the force set-point [N] (lockstep: the device steps once on it)."""
        self._send(p.Force(force))

    def reset(self, theta0: float, theta_dot0: float) -> None:
        """Put the mechanism at (θ0 [rad], θ̇0 [rad/s]).

        :raises DeviceRefusedError: naming the device's reason.
        """
        ack = self._request(p.Reset(theta0, theta_dot0), p.Ack, "ACK of RESET")
        if not ack.ok:
            reason = RESET_REFUSAL_TEXT[ResetRefusal(ack.reason)]
            raise DeviceRefusedError(f"the device at {self.where} refused the reset: {reason}")

    def inject(self, kind: p.InjectKind, code: int = 0, duration_ms: int = 0) -> None:
        """Ask the device to inject a fault (tests); returns once it acknowledged."""
        self._request(p.Inject(kind, code, duration_ms), p.Ack, "ACK of INJECT")

    def query(self) -> p.StatusWord:
        """The drive's statusword and error code, asked now (the fault query)."""
        return self._request(p.Query(), p.StatusWord, "STATUSWORD")

    @property
    def state(self) -> State:
        """The drive's state, as its last statusword said."""
        return cia402.state_of(self.status.statusword)

    def fault(self) -> str | None:
        """The drive's fault as text, or None when it reports none."""
        return self._fault_text(self.status.error_code) if self.state is State.FAULT else None

    # --- frames --------------------------------------------------------------------------------
    def _fault_text(self, code: int) -> str:
        return f"device fault {cia402.error_text(code)} (drive at {self.where})"

    def _check_fault(self) -> None:
        if self.state is State.FAULT:
            raise DeviceFaultError(self._fault_text(self.status.error_code), self.status.error_code)

    def _command(self, command: Command, expected: State) -> None:
        status = self._controlword(cia402.CONTROLWORD[command])
        if cia402.state_of(status.statusword) is not expected:
            self._check_fault()
            raise DeviceRefusedError(
                f"the device refused '{command.value}': it is in '{self.state.value}', "
                f"expected '{expected.value}' (drive at {self.where})"
            )

    def _controlword(self, controlword: int) -> p.StatusWord:
        self._last_controlword = controlword
        return self._request(p.ControlWord(controlword), p.StatusWord, "STATUSWORD")

    def _send(self, payload: p.Payload) -> int:
        if self._sock is None:
            raise DeviceConnectionError(f"not connected to the device at {self.where}")
        if self._closed:
            raise DeviceConnectionError(f"the device at {self.where} closed the connection")
        seq = next(self._seq) % p.SEQ_MOD
        try:
            self._sock.send(p.encode(payload, seq))
        except OSError as exc:
            raise self._lost(exc) from exc
        return seq

    def _lost(self, exc: OSError) -> DeviceConnectionError:
        return DeviceConnectionError(
            f"connection to the device at {self.where} lost: {exc.strerror or exc}"
        )

    def _request(self, payload: p.Payload, kind: type[T], what: str) -> T:
        """Send ``payload``; its answer, the first frame of type ``kind`` after it.

        A datagram may be lost (a receive buffer that filled while nobody read it): the request
        goes again every ``io_timeout / RETRIES`` until answered or the I/O timeout is over. A
        repeat is harmless: a controlword the drive already took names no transition (refused,
        the statusword says where it is), a reset or a CONNECT does the same again.
        """
        sent: set[int] = set()
        found: list[T] = []

        def answered() -> bool:
            while self._replies and not found:
                reply = self._replies.popleft()
                if isinstance(reply, kind) and (
                    not isinstance(reply, p.Ack) or reply.request_seq in sent
                ):
                    found.append(reply)
            return bool(found)

        with self._lock:
            self._pump(0.0)
            self._replies.clear()  # what came before the request does not answer it
            give_up = time.monotonic() + self.io_timeout
            while True:
                sent.add(self._send(payload))
                retry = min(give_up, time.monotonic() + self.io_timeout / RETRIES)
                try:
                    self._wait_locked(answered, what, retry)
                except DeviceTimeoutError:
                    if time.monotonic() >= give_up:
                        raise
                    continue
                return found[0]

    def _wait_locked(
        self, done: Callable[[], bool], what: str, until: float | None = None, probe: bool = False
    ) -> None:
        """Take frames until ``done()`` (or the device's CLOSE, or ``until``: by default the
        I/O timeout from now).

        :param probe: send a QUERY every ``io_timeout / RETRIES`` while waiting: a sample wait
            sends nothing otherwise, and only a datagram sent to a closed port brings back the
            kernel's "port unreachable" that tells a dead device from a slow one.
        """
        now = time.monotonic()
        deadline = now + self.io_timeout if until is None else until
        next_probe = now + self.io_timeout / RETRIES
        while not done():
            if probe and time.monotonic() >= next_probe:
                self._send(p.Query())
                next_probe += self.io_timeout / RETRIES
            if self._closed:
                raise DeviceConnectionError(f"the device at {self.where} closed the connection")
            left = deadline - time.monotonic()
            if left <= 0.0:
                raise DeviceTimeoutError(
                    f"no {what} from the device at {self.where} within the I/O timeout "
                    f"{self.io_timeout * 1e3:g} ms"
                )
            self._pump(min(left, max(0.0, next_probe - time.monotonic())) if probe else left)

    def _pump(self, timeout: float) -> None:
        """Take every datagram waiting (after waiting up to ``timeout`` [s] for the first)."""
        sock = self._sock
        if sock is None:
            raise DeviceConnectionError(f"not connected to the device at {self.where}")
        if self._closed:
            return
        if timeout > 0.0:
            select.select([sock], [], [], timeout)
        while True:
            try:
                data = sock.recv(p.MAX_FRAME)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                if self._close_queued(sock):  # the kernel reports its error before the CLOSE
                    raise DeviceConnectionError(
                        f"the device at {self.where} closed the connection"
                    ) from exc
                raise self._lost(exc) from exc
            try:
                seq, msg = p.decode(data)
            except p.FrameError:
                self.bad_frames += 1
                continue
            if not self.received.take(seq):
                continue
            if isinstance(msg, p.SampleFrame):
                self._queue.append(msg)
                self._last_arrival = time.monotonic()
                self.status = p.StatusWord(msg.statusword, msg.error_code)
                continue
            if isinstance(msg, p.Close):
                self._closed = True  # what came before it still counts; nothing after it
                return
            if isinstance(msg, p.StatusWord):
                self.status = msg
            elif isinstance(msg, p.Ack) and msg.request == p.FrameType.RESET and msg.ok:
                self._queue.clear()  # samples sent before the reset are of the old state
                self._last = None  # so the next read waits for one of the new state
            self._replies.append(msg)
