"""Known answers for the bridge codec: COBS vectors, CRC-16/XMODEM check value, the
byte-by-byte frame layout of docs/protocol.md, hypothesis round trips for every message,
and fuzzed streams (garbage, truncation, corruption) through the stream decoder."""

from __future__ import annotations

import binascii
import math
import struct

import numpy as np
import pytest
import serial
from apfnav.bridge.cobs import CobsError, cobs_decode, cobs_encode, max_encoded_len
from apfnav.bridge.protocol import (
    MAX_ENCODED_LEN,
    MAX_FRAME_LEN,
    MESSAGE_TYPES,
    NO_VALUE_F64,
    NO_VALUE_I16,
    OPTIONAL_F64,
    OPTIONAL_I16,
    PROTOCOL_VERSION,
    ErrorCode,
    Feedback,
    FrameDecoder,
    FrameError,
    Hello,
    HelloReply,
    ProtocolError,
    SeqTracker,
    SetWheels,
    Stop,
    decode,
    encode,
    encode_frame,
    parse_frame,
    random_message,
    velocity_from_mrad_s,
    velocity_to_mrad_s,
    wrap_i32,
    wrap_u32,
)
from apfnav.robot.drive import StatusFlags
from hypothesis import given, settings
from hypothesis import strategies as st
from testkit import cobs_reference, crc_frame, raw_wire

# -- COBS ---------------------------------------------------------------------------------------

# Vectors from Cheshire & Baker's description as tabulated on Wikipedia ("Consistent
# Overhead Byte Stuffing", examples 1-11).
COBS_VECTORS = [
    (b"\x00", b"\x01\x01"),
    (b"\x00\x00", b"\x01\x01\x01"),
    (b"\x00\x11\x00", b"\x01\x02\x11\x01"),
    (b"\x11\x22\x00\x33", b"\x03\x11\x22\x02\x33"),
    (b"\x11\x22\x33\x44", b"\x05\x11\x22\x33\x44"),
    (b"\x11\x00\x00\x00", b"\x02\x11\x01\x01\x01"),
    (bytes(range(1, 255)), b"\xff" + bytes(range(1, 255))),
    (bytes(range(0, 255)), b"\x01\xff" + bytes(range(1, 255))),
    (bytes(range(1, 256)), b"\xff" + bytes(range(1, 255)) + b"\x02\xff"),
    (bytes(range(2, 256)) + b"\x00", b"\xff" + bytes(range(2, 256)) + b"\x01\x01"),
    (bytes(range(3, 256)) + b"\x00\x01", b"\xfe" + bytes(range(3, 256)) + b"\x02\x01"),
    (b"", b"\x01"),
]


@pytest.mark.parametrize("raw, enc", COBS_VECTORS)
def test_cobs_reference_vectors(raw, enc):
    assert cobs_encode(raw) == enc
    assert cobs_decode(enc) == raw
    assert cobs_reference(raw) == enc  # the tests' independent framing (tests/testkit.py)


@given(st.binary(max_size=1200))
def test_the_tests_reference_cobs_agrees_with_the_codec(data):
    assert cobs_reference(data) == cobs_encode(data)


@given(st.binary(max_size=1200))
def test_cobs_round_trip_no_zero_bounded(data):
    enc = cobs_encode(data)
    assert 0 not in enc
    assert len(enc) <= max_encoded_len(len(data))
    assert cobs_decode(enc) == data


@pytest.mark.parametrize("bad", [b"\x03\x11", b"\x02\x11\x00\x05", b"\x05\x00\x01\x01\x01"])
def test_cobs_rejects_invalid_blocks(bad):
    with pytest.raises(CobsError):
        cobs_decode(bad)


# -- CRC and frame layout ----------------------------------------------------------------------

def test_crc_is_xmodem_check_value():
    # CRC-16/XMODEM (poly 0x1021, init 0, no reflection, no xorout): check = 0x31C3.
    assert binascii.crc_hqx(b"123456789", 0) == 0x31C3


def test_set_wheels_frame_bytes_match_spec():
    """The worked example of docs/protocol.md, assembled by hand from the table."""
    msg = SetWheels(5.0, -2.5)
    body = (bytes([0x02, 0x07, 0x00])                # type SET_WHEELS, seq 7 (LE)
            + bytes.fromhex("0000000000001440")      # 5.0 as IEEE-754 float64, LE
            + bytes.fromhex("00000000000004c0"))     # -2.5
    assert binascii.crc_hqx(body, 0) == 0x2F38
    frame = body + bytes([0x38, 0x2F])
    assert encode_frame(msg, 7) == frame
    wire = encode(msg, 7)
    assert cobs_decode(wire[1:-1]) == frame
    # COBS by hand: [02 07] 0 (x7) [14 40] 0 (x6) [04 c0 38 2f] -> codes 03 01x6 03 01x5 05
    assert wire.hex(" ") == ("00 03 02 07 01 01 01 01 01 01 03 14 40 01 01 01 01 01 "
                             "05 04 c0 38 2f 00")


def test_feedback_example_of_spec():
    """docs/protocol.md section 9, byte by byte: the v3 FEEDBACK with a gyro rate and the
    wheel velocities 5.000 and -2.500 rad/s (int16 mrad/s: 5000 = 0x1388, -2500 = 0xf63c)."""
    fb = Feedback(device_time_us=1_000_000, ticks_left=1234, ticks_right=-1234,
                  flags=int(StatusFlags.BUMPER), ack_seq=7, gyro_z_rad_s=0.5,
                  velocity_left_mrad_s=5000, velocity_right_mrad_s=-2500)
    frame = (bytes([0x82, 0x2A, 0x00]) + (1_000_000).to_bytes(4, "little")
             + (1234).to_bytes(4, "little", signed=True)
             + (-1234).to_bytes(4, "little", signed=True) + bytes([0x04, 0x07, 0x00])
             + bytes([0, 0, 0, 0, 0, 0, 0xE0, 0x3F])  # f64 0.5
             + bytes([0x88, 0x13, 0x3C, 0xF6]))      # i16 5000, i16 -2500
    frame += binascii.crc_hqx(frame, 0).to_bytes(2, "little")
    assert len(frame) == MAX_FRAME_LEN  # v3 FEEDBACK is exactly the 32-byte bound
    assert encode_frame(fb, 42) == frame
    assert frame[-2:] == bytes([0xB0, 0x8F])
    wire = encode(fb, 42)
    assert wire.hex(" ") == ("00 03 82 2a 04 40 42 0f 03 d2 04 01 07 2e fb ff ff "
                             "04 07 01 01 01 01 01 01 09 e0 3f 88 13 3c f6 b0 8f 00")
    assert len(wire) == MAX_ENCODED_LEN + 2


def test_a_hand_built_v3_feedback_decodes_to_the_known_wheel_velocities():
    """A FEEDBACK frame assembled from the byte layout of docs/protocol.md (struct, not the
    codec) decodes to its velocities: mrad/s on the wire, rad/s at the host's
    :class:`WheelFeedback` conversion."""
    body = struct.pack("<IiiBHdhh", 20_000, 10, -10, 0, 3, math.nan, 12_345, -32_767)
    (item,) = FrameDecoder().feed(raw_wire(0x82, 9, body))
    seq, msg = item
    assert seq == 9
    assert (msg.velocity_left_mrad_s, msg.velocity_right_mrad_s) == (12_345, -32_767)
    assert velocity_from_mrad_s(msg.velocity_left_mrad_s) == pytest.approx(12.345, abs=1e-12)
    assert velocity_from_mrad_s(msg.velocity_right_mrad_s) == pytest.approx(-32.767,
                                                                             abs=1e-12)
    assert msg.gyro_z_rad_s is None


def test_feedback_without_gyro_or_velocity_carries_the_absent_values():
    fb = Feedback(1_000_000, 1234, -1234, 4, 7)
    assert fb.gyro_z_rad_s is None
    assert fb.velocity_left_mrad_s is None and fb.velocity_right_mrad_s is None
    frame = encode_frame(fb, 42)
    assert frame[18:26] == NO_VALUE_F64 == bytes([0, 0, 0, 0, 0, 0, 0xF8, 0x7F])
    assert frame[26:30] == bytes([0x00, 0x80, 0x00, 0x80])  # i16 -32768 twice
    assert struct.unpack("<hh", frame[26:30]) == (NO_VALUE_I16, NO_VALUE_I16)
    assert encode(fb, 42).hex(" ").endswith("03 f8 7f 02 80 04 80 25 ae 00")
    assert decode(encode(fb, 42)[1:-1]) == (42, fb)


@pytest.mark.parametrize("rad_s, mrad_s", [
    (0.0, 0), (5.0, 5000), (-2.5, -2500), (0.0004, 0), (0.0006, 1), (-0.0006, -1),
    (32.767, 32767), (40.0, 32767), (-40.0, -32767), (None, None), (math.nan, None)])
def test_velocity_scaling_rounds_and_saturates(rad_s, mrad_s):
    assert velocity_to_mrad_s(rad_s) == mrad_s
    assert Feedback(velocity_left_mrad_s=mrad_s).velocity_left_mrad_s == mrad_s


def test_velocity_field_ranges_are_checked():
    with pytest.raises(ValueError, match="velocity_left_mrad_s"):
        Feedback(velocity_left_mrad_s=-32768)  # the absent value itself is not a speed
    with pytest.raises(ValueError, match="velocity_right_mrad_s"):
        Feedback(velocity_right_mrad_s=40_000)
    with pytest.raises(ValueError, match="finite"):
        velocity_to_mrad_s(math.inf)


@pytest.mark.parametrize("bad", [math.inf, -math.inf])
def test_feedback_with_an_infinite_gyro_is_refused_out_of_range(bad):
    raw = (bytes([0x82, 1, 0]) + struct.pack("<IiiBHdhh", 0, 0, 0, 0, 0, bad, 0, 0))
    block = cobs_encode(raw + binascii.crc_hqx(raw, 0).to_bytes(2, "little"))
    with pytest.raises(ProtocolError) as err:
        decode(block)
    assert err.value.code == ErrorCode.OUT_OF_RANGE
    with pytest.raises(ValueError, match="gyro_z_rad_s"):
        Feedback(gyro_z_rad_s=bad)


def test_a_version_2_feedback_body_is_a_bad_length():
    """The 23-byte body of a v2 FEEDBACK is refused BAD_LENGTH by a v3 receiver (the
    handshake keeps it from happening: versions are checked first)."""
    body = struct.pack("<IiiBHd", 0, 0, 0, 0, 0, 0.0)
    (err,) = FrameDecoder().feed(raw_wire(0x82, 1, body))
    assert isinstance(err, ProtocolError) and err.code == ErrorCode.BAD_LENGTH


def test_feedback_layout_little_endian():
    fb = Feedback(device_time_us=0x01020304, ticks_left=-2, ticks_right=70000, flags=0b101,
                  ack_seq=0xBEEF, gyro_z_rad_s=-1.25, velocity_left_mrad_s=-300,
                  velocity_right_mrad_s=0x1234)
    frame = encode_frame(fb, 0x1234)
    assert frame[:3] == bytes([0x82, 0x34, 0x12])
    assert struct.unpack("<IiiBHdhh", frame[3:-2]) == (0x01020304, -2, 70000, 5, 0xBEEF,
                                                         -1.25, -300, 0x1234)
    assert frame[26:30] == bytes([0xD4, 0xFE, 0x34, 0x12])
    assert len(frame) == 3 + 27 + 2 == MAX_FRAME_LEN


def test_every_message_fits_the_frame_bound():
    for cls in MESSAGE_TYPES.values():
        assert 3 + cls.FMT.size + 2 <= MAX_FRAME_LEN
    assert MAX_ENCODED_LEN == max_encoded_len(MAX_FRAME_LEN)


def test_wrap_helpers():
    assert wrap_i32(2**31) == -(2**31)
    assert wrap_i32(-(2**31) - 1) == 2**31 - 1
    assert wrap_i32(12345) == 12345
    assert wrap_u32(2**32 + 7) == 7


@given(st.floats(allow_nan=False, allow_infinity=False),
       st.floats(allow_nan=False, allow_infinity=False))
def test_wheel_velocities_bit_exact(left, right):
    seq, msg = decode(encode(SetWheels(left, right), 1)[1:-1])
    assert struct.pack("<dd", msg.left_rad_s, msg.right_rad_s) == struct.pack("<dd", left, right)


def test_field_range_checked_on_encode():
    with pytest.raises(ValueError, match="left_rad_s"):
        SetWheels(math.nan, 0.0)
    with pytest.raises(ValueError, match="ack_seq"):
        Feedback(0, 0, 0, 0, 70000)
    with pytest.raises(ValueError, match="flags"):
        Feedback(0, 0, 0, 1.5, 0)


def test_non_finite_velocity_on_the_wire_is_out_of_range():
    wire = raw_wire(0x02, 4, struct.pack("<dd", math.inf, 0.0))
    (err,) = FrameDecoder().feed(wire)
    assert isinstance(err, ProtocolError) and err.code == ErrorCode.OUT_OF_RANGE


# -- hypothesis round trips for every message -------------------------------------------------

def _message_strategy(cls):
    fields = []
    for name, rng in zip(cls.field_names(), cls.RANGES, strict=True):
        if rng is None:
            fields.append(st.floats(allow_nan=False, allow_infinity=False))
        elif rng == OPTIONAL_F64:
            fields.append(st.none() | st.floats(allow_nan=False, allow_infinity=False))
        elif rng == OPTIONAL_I16:
            fields.append(st.none() | st.integers(-32767, 32767))
        else:
            fields.append(st.just(PROTOCOL_VERSION) if name == "version" else st.integers(*rng))
    return st.tuples(*fields).map(lambda values: cls(*values))


ANY_MESSAGE = st.one_of(*(_message_strategy(c) for c in MESSAGE_TYPES.values()))


@pytest.mark.parametrize("cls", list(MESSAGE_TYPES.values()), ids=lambda c: c.__name__)
@settings(max_examples=60, deadline=None)
@given(data=st.data(), seq=st.integers(0, 0xFFFF))
def test_round_trip_every_message(cls, data, seq):
    msg = data.draw(_message_strategy(cls))
    wire = encode(msg, seq)
    assert len(wire) <= MAX_ENCODED_LEN + 2
    assert decode(wire[1:-1]) == (seq, msg)
    dec = FrameDecoder()
    assert dec.feed(wire) == [(seq, msg)]
    # byte by byte (the reader's read(in_waiting or 1) with 1 byte available)
    dec2 = FrameDecoder()
    out = []
    for b in wire:
        out += dec2.feed(bytes([b]))
    assert out == [(seq, msg)]


@given(st.integers(0, 255).filter(lambda v: v != PROTOCOL_VERSION), st.integers(0, 0xFFFF))
def test_wrong_version_is_a_protocol_error(version, seq):
    for cls in (Hello, HelloReply):
        wire = encode(cls(version=version), seq)
        with pytest.raises(ProtocolError) as err:
            decode(wire[1:-1])
        assert err.value.code == ErrorCode.BAD_VERSION
        assert err.value.seq == seq


def test_unknown_type_and_bad_length_keep_seq_for_refusal():
    dec = FrameDecoder()
    out = dec.feed(raw_wire(0x42, 9, b"\x01\x02") + raw_wire(Stop.TYPE, 10, b"\x00")
                   + encode(Stop(), 11))
    assert [type(x) for x in out] == [ProtocolError, ProtocolError, tuple]
    assert (out[0].code, out[0].msg_type, out[0].seq) == (ErrorCode.UNKNOWN_TYPE, 0x42, 9)
    assert (out[1].code, out[1].seq) == (ErrorCode.BAD_LENGTH, 10)
    assert out[2] == (11, Stop())
    assert dec.stats.protocol_errors == 2 and dec.stats.frames_good == 1


def test_oversized_block_skipped_and_buffer_bounded():
    dec = FrameDecoder()
    noise = bytes([0x55]) * 5000  # no delimiter for 5000 bytes
    out = dec.feed(noise)
    assert out == [] and len(dec._buf) <= MAX_ENCODED_LEN
    out = dec.feed(noise + encode(Stop(), 3))
    assert out == [(3, Stop())]
    assert dec.stats.oversized == 1
    # a too-long frame with a valid CRC is refused by length too
    raw = bytes([0x02, 1, 0]) + bytes(range(1, 40))
    frame = crc_frame(raw)
    with pytest.raises(FrameError) as err:
        parse_frame(frame)
    assert err.value.kind == "oversized"


def test_truncated_and_short_frames_counted():
    wire = encode(Feedback(1, 2, 3, 0, 4), 5)
    dec = FrameDecoder()
    out = dec.feed(wire[:9] + b"\x00" + b"\x00\x02\x01\x00" + wire)
    assert out == [(5, Feedback(1, 2, 3, 0, 4))]
    st_ = dec.stats
    assert st_.frames_good == 1
    assert st_.crc_errors + st_.cobs_errors + st_.short_frames == 2


# -- corruption is detected --------------------------------------------------------------------

SAMPLE_MESSAGES = [
    Hello(), SetWheels(5.0, -2.5), Stop(), HelloReply(), Feedback(123456, -7, 9, 4, 3),
]


@pytest.mark.parametrize("msg", SAMPLE_MESSAGES, ids=lambda m: type(m).__name__)
def test_every_single_byte_error_on_the_wire_is_detected(msg):
    """Exhaustive: every position of the wire bytes XOR every non-zero value."""
    wire = bytearray(encode(msg, 0x0102))
    good = (0x0102, msg)
    for pos in range(len(wire)):
        for x in range(1, 256):
            bad = bytearray(wire)
            bad[pos] ^= x
            out = FrameDecoder().feed(bytes(bad))
            decoded = [o for o in out if isinstance(o, tuple)]
            # Corrupting a delimiter leaves the frame intact: it must still decode.
            if pos in (0, len(wire) - 1):
                assert decoded in ([], [good])
            else:
                assert decoded == [], (pos, x, decoded)


@settings(max_examples=200, deadline=None)
@given(msg=ANY_MESSAGE, seq=st.integers(0, 0xFFFF), data=st.data())
def test_burst_errors_up_to_16_bits_detected(msg, seq, data):
    """CRC-16 detects every burst of length <= 16 bits (any polynomial with x^0 term)."""
    frame = bytearray(encode_frame(msg, seq))
    nbits = len(frame) * 8
    length = data.draw(st.integers(1, 16))
    start = data.draw(st.integers(0, nbits - length))
    # exactly `length` bits from first to last flipped bit
    pattern = data.draw(st.integers(0, (1 << length) - 1)) | 1 | (1 << (length - 1))
    as_int = int.from_bytes(frame, "big") ^ (pattern << (nbits - start - length))
    bad = as_int.to_bytes(len(frame), "big")
    with pytest.raises((FrameError, ProtocolError)):
        decode(cobs_encode(bad))


def test_fuzz_stream_valid_frames_after_garbage_all_decoded():
    """Random garbage, truncated and corrupted frames mixed with valid ones (seeded):
    exactly the valid frames come out, in order; every damaged one is counted."""
    rng = np.random.default_rng(20261213)
    stream = bytearray()
    expected = []
    damaged = 0
    seq = 0
    for _ in range(3000):
        kind = rng.choice(["valid", "garbage", "truncated", "corrupt"], p=[0.55, 0.15, 0.1, 0.2])
        msg = random_message(rng)
        wire = encode(msg, seq)
        if kind == "valid":
            stream += wire
            expected.append((seq, msg))
        elif kind == "garbage":
            stream += rng.integers(0, 256, int(rng.integers(1, 80))).astype(np.uint8).tobytes()
        elif kind == "truncated":
            stream += wire[: int(rng.integers(2, len(wire) - 1))]
            damaged += 1
        else:
            bad = bytearray(wire)
            for _ in range(int(rng.integers(1, 4))):
                bad[int(rng.integers(1, len(bad) - 1))] ^= int(rng.integers(1, 256))
            stream += bad
            damaged += 1
        seq = (seq + 1) & 0xFFFF
    dec = FrameDecoder()
    out = []
    pos = 0
    while pos < len(stream):  # arbitrary chunking, as reads return
        n = int(rng.integers(1, 64))
        out += dec.feed(bytes(stream[pos:pos + n]))
        pos += n
    frames = [o for o in out if isinstance(o, tuple)]
    assert frames == expected
    s = dec.stats
    rejected = s.crc_errors + s.cobs_errors + s.short_frames + s.oversized + s.protocol_errors
    assert rejected >= damaged


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.binary(max_size=50), ANY_MESSAGE), max_size=20))
def test_hypothesis_garbage_then_frame(pairs):
    stream = b""
    expected = []
    for i, (garbage, msg) in enumerate(pairs):
        stream += garbage + encode(msg, i)
        expected.append((i, msg))
    out = [o for o in FrameDecoder().feed(stream) if isinstance(o, tuple)]
    assert out == expected


# -- sequence accounting -----------------------------------------------------------------------

def test_seq_tracker_gaps_duplicates_and_wrap():
    t = SeqTracker()
    accepted = [t.accept(s) for s in [65533, 65534, 65534, 0, 3, 2, 4]]
    assert accepted == [True, True, False, True, True, False, True]
    assert t.gaps == 1 + 2   # 65535 lost, then 1 and 2 lost
    assert t.duplicates == 2
    t.reset(100)
    assert t.accept(101) and t.gaps == 3


# -- through pyserial's loop:// ---------------------------------------------------------------

def test_frames_through_pyserial_loop_url():
    port = serial.serial_for_url("loop://", timeout=0.2)
    try:
        msgs = [SetWheels(1, -1), Stop(), Feedback(1, 2, 3, 4, 5)]
        port.write(b"junk" + b"".join(encode(m, i) for i, m in enumerate(msgs)))
        dec = FrameDecoder()
        out = []
        while len(out) < 3:
            data = port.read(port.in_waiting or 1)
            assert data, "loop:// returned nothing"
            out += dec.feed(data)
        assert out == list(enumerate(msgs))
    finally:
        port.close()
