"""The example rig's device protocol (slidercrank_rig_example.protocol): frames survive the
round trip bit for bit, a corrupted or foreign datagram is refused naming why, and the receiver
counts lost and out-of-order frames."""

from __future__ import annotations

import math
import struct
import zlib

import pytest

from slidercrank_rig_example import protocol as p

EVERY_PAYLOAD = [
    p.Connect(),
    p.Hello(1_000_000, 500_000_000, 1, 0x0231, 0),
    p.ControlWord(0x000F),
    p.StatusWord(0x0237, 0x8130),
    p.Force(-1.25),
    p.SampleFrame(2**40 + 3, 1.4, -2.5, 0.0123, -0.04, 3.5, -1.5, 0.75, 0x0237, 0),
    p.Read(),
    p.Reset(1.5, -0.25),
    p.Inject(p.InjectKind.SILENT, 0, 250),
    p.Ack(p.FrameType.RESET, 17, 0, 2),
    p.Close(),
    p.Query(),
]


def test_every_frame_type_has_a_payload_under_test():
    assert {type(x) for x in EVERY_PAYLOAD} == set(p._TYPE_OF)
    assert len(p._TYPE_OF) == len(p.FrameType)


@pytest.mark.parametrize("payload", EVERY_PAYLOAD, ids=lambda x: type(x).__name__)
def test_round_trip_gives_back_the_payload_and_the_sequence_number(payload):
    frame = p.encode(payload, 4_000_000_123)
    assert len(frame) <= p.MAX_FRAME
    seq, back = p.decode(frame)
    assert seq == 4_000_000_123
    assert type(back) is type(payload)
    assert back == payload


def test_sample_floats_cross_bit_for_bit():
    values = (math.pi, -1e-300, 5e-324, 1.0 / 3.0, -0.0, 1e308, 2.0**-52)
    sample = p.SampleFrame(7, *values, 0x0237, 0)
    _, back = p.decode(p.encode(sample, 0))
    assert [struct.pack("<d", v) for v in back[1:8]] == [struct.pack("<d", v) for v in values]


def test_sequence_numbers_wrap_at_32_bits():
    seq, _ = p.decode(p.encode(p.Read(), 2**32 + 5))
    assert seq == 5


def test_header_layout_is_the_documented_one():
    frame = p.encode(p.ControlWord(0x0006), 9)
    magic, version, ftype, seq, length = struct.unpack_from("<HBBIH", frame)
    assert (magic, version, ftype, seq, length) == (0x5243, 1, 3, 9, 2)
    assert frame[10:12] == b"\x06\x00"
    assert struct.unpack_from("<I", frame, 12)[0] == zlib.crc32(frame[:12])
    assert len(frame) == 16


@pytest.mark.parametrize("bit", [0, 7, 8 * 6 + 3, 8 * 11, 8 * 20 + 5, -1])
def test_a_flipped_bit_anywhere_is_refused(bit):
    frame = bytearray(p.encode(p.Force(2.0), 1))
    if bit < 0:
        bit = len(frame) * 8 - 1
    frame[bit // 8] ^= 1 << (bit % 8)
    with pytest.raises(p.FrameError):
        p.decode(bytes(frame))


def test_corruption_of_the_payload_is_named_a_crc_mismatch():
    frame = bytearray(p.encode(p.Force(2.0), 1))
    frame[p.HEADER_SIZE + 2] ^= 0x10
    with pytest.raises(p.FrameError, match="CRC mismatch"):
        p.decode(bytes(frame))


def _with_crc(body: bytes) -> bytes:
    return body + struct.pack("<I", zlib.crc32(body))


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"", "shorter than a header"),
        (b"\x43\x52\x01", "shorter than a header"),
        (_with_crc(struct.pack("<HBBIH", 0x1234, 1, 5, 0, 0)), "magic 0x1234"),
        (_with_crc(struct.pack("<HBBIH", 0x5243, 2, 7, 0, 0)), "protocol version 2"),
        (_with_crc(struct.pack("<HBBIH", 0x5243, 1, 99, 0, 0)), "unknown frame type 99"),
        (_with_crc(struct.pack("<HBBIH", 0x5243, 1, 5, 0, 4) + b"\0" * 4), "FORCE payload of 4"),
        (p.encode(p.Force(1.0), 0)[:-1], "the header announces"),
        (p.encode(p.Force(1.0), 0) + b"\0", "the header announces"),
    ],
)
def test_what_is_not_a_frame_is_refused_naming_why(data, message):
    with pytest.raises(p.FrameError, match=message):
        p.decode(data)


def test_a_field_that_does_not_fit_is_refused_at_encoding():
    with pytest.raises(p.FrameError, match="CONTROLWORD"):
        p.encode(p.ControlWord(0x1_0000), 0)


def test_sequence_counter_counts_gaps_as_lost():
    c = p.SequenceCounter()
    assert all(c.take(s) for s in (10, 11, 14, 15, 20))
    assert c.lost == 2 + 4
    assert c.out_of_order == 0
    assert c.received == 5


def test_sequence_counter_drops_duplicates_and_late_frames():
    c = p.SequenceCounter()
    assert c.take(5)
    assert c.take(7)
    assert not c.take(7)  # duplicate
    assert not c.take(6)  # overtaken: it was counted lost, it stays dropped
    assert c.take(8)
    assert (c.lost, c.out_of_order) == (1, 2)


def test_sequence_counter_crosses_the_wrap():
    c = p.SequenceCounter()
    assert c.take(2**32 - 2)
    assert c.take(1)  # ... -2, -1, 0 lost ... 1
    assert c.lost == 2
    assert not c.take(2**32 - 1)


def test_sequence_counter_restart_forgets_the_sender():
    c = p.SequenceCounter()
    c.take(100)
    c.restart()
    assert c.take(0)
    assert c.lost == 0
