"""The example rig's device glue (``RigDevice``, the kit's device) against its drive over UDP on
the loopback, without a node: a realtime read gives the newest sample the drive streamed and
never waits for the drive's next one (a loop that waits is paced by the drive's clock once it is
late, never catches up, and takes no commands: docs/rig-example.md)."""

from __future__ import annotations

import select
import threading
from collections.abc import Iterator

import pytest

from slidercrank_driver.contract_params import DriverParams
from slidercrank_rig_example import client as cl
from slidercrank_rig_example.device import DeviceServer
from slidercrank_rig_example.device_core import DeviceCore, DeviceParams
from slidercrank_rig_example.driver import RigDevice, RigParams


@pytest.fixture
def device() -> Iterator[RigDevice]:
    server = DeviceServer(DeviceCore(DeviceParams(port=0, thread_priority=0)))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    dev = RigDevice(DriverParams(), RigParams(device_port=server.address[1], io_timeout=5.0))
    dev.open()
    dev.enable()
    yield dev
    dev.disable()
    dev.close()
    server.stop()
    thread.join(timeout=10.0)
    assert not thread.is_alive()


def test_a_realtime_read_never_waits_for_the_drives_next_sample(device, monkeypatch):
    period_ns = device.driver.period_ns
    first = device.read(period_ns)  # the first sample may be waited for (none yet)
    assert len(first) == 7
    waits: list[float] = []
    real_select = select.select

    reader = threading.get_ident()

    def spy(r, w, x, timeout=None):  # type: ignore[no-untyped-def]
        # The drive's own thread (the same process, the same select module) waits for its ticks.
        if threading.get_ident() == reader:
            waits.append(timeout)
        return real_select(r, w, x, timeout)

    monkeypatch.setattr(cl.select, "select", spy)
    ks = []
    for _ in range(50):  # back to back, far faster than the drive streams
        device.write(0.0)
        device.read(period_ns)
        assert device.client._last is not None
        ks.append(device.client._last.k)
    assert waits == []  # not one select() with a timeout: the read took what had come
    assert device.client.samples_repeated > 0  # reads faster than the drive: the last again
    assert ks == sorted(ks)  # never an older sample
