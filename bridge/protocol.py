"""The apfnav drive-bridge protocol: messages, frames and the stream decoder.

The wire format is specified byte by byte in ``docs/protocol.md``; this module
is its reference implementation (pure Python, no I/O).

Frame (before COBS)::

    offset 0   u8   message type
    offset 1   u16  sequence number (little-endian, per sender, +1 per frame)
    offset 3   ...  body (fixed length per type, little-endian)
    offset -2  u16  CRC-16/XMODEM of bytes 0 .. -3 (``binascii.crc_hqx(b, 0)``)

On the wire: ``b"\\x00" + cobs_encode(frame) + b"\\x00"`` (the leading delimiter ends
any garbage before the frame, so a frame right after noise still decodes). A decoded
frame is at most :data:`MAX_FRAME_LEN` bytes; a receiver drops anything longer before
the delimiter (bounded buffer).
"""

from __future__ import annotations

import binascii
import dataclasses
import enum
import math
import struct
from dataclasses import dataclass, field
from typing import ClassVar

from apfnav.bridge.cobs import CobsError, cobs_decode, cobs_encode, max_encoded_len

PROTOCOL_VERSION = 3
"""Carried in HELLO / HELLO_REPLY; a device refuses any other value. Version 2 added
FEEDBACK's ``gyro_z_rad_s``, version 3 its measured wheel velocities
(``velocity_left_mrad_s``, ``velocity_right_mrad_s``). HELLO and HELLO_REPLY keep their
layout in every version, so each side can tell which version the other speaks."""

OPTIONAL_F64 = "optional f64"
"""A :attr:`Message.RANGES` entry: a float64 field that may be absent -- ``None`` in
Python, a quiet NaN on the wire (``NO_VALUE_F64``); infinities are refused."""
NO_VALUE_F64 = struct.pack("<d", math.nan)
"""The wire bytes of an absent optional float64: ``00 00 00 00 00 00 f8 7f``."""
OPTIONAL_I16 = "optional i16"
"""A :attr:`Message.RANGES` entry: an int16 field that may be absent -- ``None`` in
Python, :data:`NO_VALUE_I16` (-32768, ``00 80``) on the wire; present values lie in
[-32767, 32767]."""
NO_VALUE_I16 = -32768
"""The wire value of an absent optional int16 (``INT16_MIN``)."""
VELOCITY_MRAD_S_MAX = 32767
"""Largest magnitude of a FEEDBACK wheel velocity (mrad/s): 32.767 rad/s; a device
reports faster wheels saturated at it."""

HEADER = struct.Struct("<BH")
CRC = struct.Struct("<H")
MAX_FRAME_LEN = 32
"""Maximum decoded frame length in bytes (type + seq + body + CRC)."""
MAX_ENCODED_LEN = max_encoded_len(MAX_FRAME_LEN)
"""Maximum COBS block length in bytes before the 0x00 delimiter (33)."""
DELIMITER = b"\x00"


class ErrorCode(enum.IntEnum):
    """Error codes carried by a REFUSE frame."""

    UNKNOWN_TYPE = 1
    BAD_LENGTH = 2
    BAD_VERSION = 3
    NOT_READY = 4
    """A command before a successful HELLO."""
    OUT_OF_RANGE = 5
    """A CONFIGURE value outside its range, or a non-finite wheel velocity."""
    MOTOR_FAULT = 6
    WRONG_DIRECTION = 7
    """A device-to-host message type sent to the device (or vice versa)."""


class Mode(enum.IntEnum):
    """Device time model, reported in HELLO_REPLY."""

    REALTIME = 0
    LOCKSTEP = 1


class ProtocolError(ValueError):
    """A frame with a valid CRC whose content is not acceptable.

    Attributes
    ----------
    code: :class:`ErrorCode` to refuse it with.
    msg_type, seq: of the offending frame (for the REFUSE reply).
    """

    def __init__(self, code: ErrorCode, msg_type: int, seq: int, detail: str,
                 peer_version: int | None = None) -> None:
        super().__init__(f"{code.name}: {detail}")
        self.code = code
        self.msg_type = msg_type
        self.seq = seq
        self.peer_version = peer_version
        """BAD_VERSION: the version the other side's HELLO / HELLO_REPLY carried."""


class FrameError(ValueError):
    """A block that is not a frame: bad COBS, too short or long, wrong CRC."""

    def __init__(self, kind: str, detail: str) -> None:
        super().__init__(f"{kind}: {detail}")
        self.kind = kind


def _absent_wire(rng: tuple[int, int] | str | None) -> float | int:
    """The wire value of an absent (None) optional field of range kind ``rng``."""
    if rng == OPTIONAL_I16:
        return NO_VALUE_I16
    return math.nan


def _u(bits: int) -> tuple[int, int]:
    return 0, (1 << bits) - 1


def _i(bits: int) -> tuple[int, int]:
    return -(1 << (bits - 1)), (1 << (bits - 1)) - 1


@dataclass(frozen=True)
class Message:
    """Base of every message. Subclasses set TYPE, FMT and the field ranges."""

    TYPE: ClassVar[int] = -1
    FMT: ClassVar[struct.Struct] = struct.Struct("<")
    RANGES: ClassVar[tuple[tuple[int, int] | str | None, ...]] = ()
    """(lo, hi) per integer field; None for a float64 field (finite); :data:`OPTIONAL_F64`
    for a float64 field that may be None (NaN on the wire); :data:`OPTIONAL_I16` for an
    int16 field that may be None (-32768 on the wire)."""

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    def fields(self) -> tuple[int, ...]:
        """Field values in wire order."""
        return tuple(getattr(self, f) for f in self.field_names())

    def wire_values(self) -> tuple[int | float, ...]:
        """Field values as packed: an absent optional float64 (None) becomes NaN, an absent
        optional int16 :data:`NO_VALUE_I16`."""
        return tuple(_absent_wire(rng) if v is None else v
                     for v, rng in zip(self.fields(), self.RANGES, strict=True))

    @classmethod
    def from_wire(cls, values: tuple[int | float, ...]) -> Message:
        """Build a message from unpacked values: a NaN optional float64 and a -32768
        optional int16 become None.

        Raises ValueError for a non-finite float (the receiver refuses OUT_OF_RANGE)."""
        return cls(*(None if ((rng == OPTIONAL_F64 and math.isnan(v))
                              or (rng == OPTIONAL_I16 and v == NO_VALUE_I16)) else v
                     for v, rng in zip(values, cls.RANGES, strict=True)))

    def __post_init__(self) -> None:
        for name, value, rng in zip(self.field_names(), self.fields(), self.RANGES,
                                    strict=True):
            if rng in (OPTIONAL_F64, OPTIONAL_I16) and value is None:
                continue
            if rng is None or rng == OPTIONAL_F64:  # float64 field: any finite value
                if isinstance(value, bool) or not isinstance(value, (int, float)) \
                        or not math.isfinite(value):
                    raise ValueError(
                        f"{type(self).__name__}.{name} must be a finite number, got {value!r}")
                continue
            lo, hi = (-VELOCITY_MRAD_S_MAX, VELOCITY_MRAD_S_MAX) if rng == OPTIONAL_I16 \
                else rng
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(
                    f"{type(self).__name__}.{name} must be an int, got {value!r}")
            if not lo <= value <= hi:
                raise ValueError(
                    f"{type(self).__name__}.{name} must be in [{lo}, {hi}], got {value!r}")


# -- host to device (types 0x01..0x7F) ---------------------------------------------------------

@dataclass(frozen=True)
class Hello(Message):
    """Open a session: protocol version. Resets both sides' sequence tracking."""

    TYPE: ClassVar[int] = 0x01
    FMT: ClassVar[struct.Struct] = struct.Struct("<B")
    RANGES: ClassVar = (_u(8),)
    version: int = PROTOCOL_VERSION


@dataclass(frozen=True)
class SetWheels(Message):
    """Wheel angular velocity set-points (rad/s), IEEE-754 float64 each.

    float64 so that a lockstep run over the link reproduces a direct run bit for bit;
    firmware may convert to float or fixed point. NaN and infinities are refused.
    """

    TYPE: ClassVar[int] = 0x02
    FMT: ClassVar[struct.Struct] = struct.Struct("<dd")
    RANGES: ClassVar = (None, None)
    left_rad_s: float = 0.0
    right_rad_s: float = 0.0


@dataclass(frozen=True)
class Stop(Message):
    """Zero wheel velocity now (no body)."""

    TYPE: ClassVar[int] = 0x03


@dataclass(frozen=True)
class Configure(Message):
    """Command watchdog timeout (ms, 10..60000) and feedback rate (Hz, 1..1000)."""

    TYPE: ClassVar[int] = 0x04
    FMT: ClassVar[struct.Struct] = struct.Struct("<HH")
    RANGES: ClassVar = (_u(16), _u(16))
    watchdog_timeout_ms: int = 500
    feedback_rate_hz: int = 50


@dataclass(frozen=True)
class Heartbeat(Message):
    """Keep-alive from the host; the device echoes the token in HEARTBEAT_REPLY."""

    TYPE: ClassVar[int] = 0x05
    FMT: ClassVar[struct.Struct] = struct.Struct("<I")
    RANGES: ClassVar = (_u(32),)
    token: int = 0


# -- device to host (types 0x81..0xFF) ---------------------------------------------------------

@dataclass(frozen=True)
class HelloReply(Message):
    """Session accepted: version, mode, watchdog (ms), feedback rate (Hz), control rate (Hz)."""

    TYPE: ClassVar[int] = 0x81
    FMT: ClassVar[struct.Struct] = struct.Struct("<BBHHH")
    RANGES: ClassVar = (_u(8), _u(8), _u(16), _u(16), _u(16))
    version: int = PROTOCOL_VERSION
    mode: int = Mode.REALTIME
    watchdog_timeout_ms: int = 500
    feedback_rate_hz: int = 50
    control_rate_hz: int = 30


@dataclass(frozen=True)
class Feedback(Message):
    """Device time (us, u32, wraps), cumulative ticks (int32, wrap), status flags, the
    sequence number of the last wheel command (SET_WHEELS or STOP) the device applied,
    (version 2) the yaw rate of the base's single-axis gyro (rad/s, float64,
    counter-clockwise positive; None -- NaN on the wire -- when the base has no gyro), and
    (version 3) the measured wheel angular velocities in mrad/s (int16 each, forward
    positive, saturated at +-:data:`VELOCITY_MRAD_S_MAX`; None -- -32768 on the wire --
    while the device has no estimate yet). Convert with :func:`velocity_to_mrad_s` and
    :func:`velocity_from_mrad_s`."""

    TYPE: ClassVar[int] = 0x82
    FMT: ClassVar[struct.Struct] = struct.Struct("<IiiBHdhh")
    RANGES: ClassVar = (_u(32), _i(32), _i(32), _u(8), _u(16), OPTIONAL_F64,
                        OPTIONAL_I16, OPTIONAL_I16)
    device_time_us: int = 0
    ticks_left: int = 0
    ticks_right: int = 0
    flags: int = 0
    ack_seq: int = 0
    gyro_z_rad_s: float | None = None
    velocity_left_mrad_s: int | None = None
    velocity_right_mrad_s: int | None = None


def velocity_to_mrad_s(rad_s: float | None) -> int | None:
    """A wheel velocity (rad/s) as FEEDBACK carries it: ``round(1000 * rad_s)`` mrad/s,
    saturated at +-:data:`VELOCITY_MRAD_S_MAX`; None (and NaN) stay absent.

    Raises ValueError for an infinity (a device bug, not a saturated speed)."""
    if rad_s is None or math.isnan(rad_s):
        return None
    if not math.isfinite(rad_s):
        raise ValueError(f"wheel velocity must be finite, got {rad_s!r}")
    mrad_s = round(rad_s * 1000.0)
    return max(-VELOCITY_MRAD_S_MAX, min(VELOCITY_MRAD_S_MAX, mrad_s))


def velocity_from_mrad_s(mrad_s: int | None) -> float | None:
    """A FEEDBACK wheel velocity (mrad/s) in rad/s: ``mrad_s / 1000``; None stays None."""
    return None if mrad_s is None else mrad_s / 1000.0


@dataclass(frozen=True)
class Ack(Message):
    """Command accepted: its sequence number and type."""

    TYPE: ClassVar[int] = 0x83
    FMT: ClassVar[struct.Struct] = struct.Struct("<HB")
    RANGES: ClassVar = (_u(16), _u(8))
    acked_seq: int = 0
    acked_type: int = 0


@dataclass(frozen=True)
class Refuse(Message):
    """Command refused: its sequence number, type and an :class:`ErrorCode`."""

    TYPE: ClassVar[int] = 0x84
    FMT: ClassVar[struct.Struct] = struct.Struct("<HBB")
    RANGES: ClassVar = (_u(16), _u(8), _u(8))
    refused_seq: int = 0
    refused_type: int = 0
    error: int = 0


@dataclass(frozen=True)
class HeartbeatReply(Message):
    """Echo of a HEARTBEAT token, with the device status flags."""

    TYPE: ClassVar[int] = 0x85
    FMT: ClassVar[struct.Struct] = struct.Struct("<IB")
    RANGES: ClassVar = (_u(32), _u(8))
    token: int = 0
    flags: int = 0


MESSAGE_TYPES: dict[int, type[Message]] = {
    cls.TYPE: cls
    for cls in (Hello, SetWheels, Stop, Configure, Heartbeat,
                HelloReply, Feedback, Ack, Refuse, HeartbeatReply)
}
HOST_TO_DEVICE = frozenset(t for t in MESSAGE_TYPES if t < 0x80)
DEVICE_TO_HOST = frozenset(t for t in MESSAGE_TYPES if t >= 0x80)


def wrap_u32(value: int) -> int:
    """``value mod 2**32`` (device clocks wrap like a uint32_t)."""
    return value & 0xFFFF_FFFF


def wrap_i32(value: int) -> int:
    """Two's-complement wrap to int32 (encoder counters wrap like an int32_t)."""
    return ((value + (1 << 31)) & 0xFFFF_FFFF) - (1 << 31)


def encode_frame(msg: Message, seq: int) -> bytes:
    """Frame bytes before COBS: header, body, CRC-16/XMODEM (little-endian)."""
    raw = HEADER.pack(msg.TYPE, seq & 0xFFFF) + msg.FMT.pack(*msg.wire_values())
    return raw + CRC.pack(binascii.crc_hqx(raw, 0))


def encode(msg: Message, seq: int) -> bytes:
    """Wire bytes of one message: ``0x00 + COBS(frame) + 0x00``."""
    return DELIMITER + cobs_encode(encode_frame(msg, seq)) + DELIMITER


def parse_frame(frame: bytes) -> tuple[int, int, bytes]:
    """Check a decoded frame's length and CRC; return ``(msg_type, seq, body)``.

    Raises
    ------
    FrameError
        ``kind`` is ``"short"``, ``"oversized"`` or ``"crc"``.
    """
    n = len(frame)
    if n < HEADER.size + CRC.size:
        raise FrameError("short", f"{n} bytes, a frame has at least 5")
    if n > MAX_FRAME_LEN:
        raise FrameError("oversized", f"{n} bytes > {MAX_FRAME_LEN}")
    (crc,) = CRC.unpack_from(frame, n - 2)
    if binascii.crc_hqx(frame[:-2], 0) != crc:
        raise FrameError("crc", "CRC-16 mismatch")
    msg_type, seq = HEADER.unpack_from(frame, 0)
    return msg_type, seq, frame[3:-2]


def decode_body(msg_type: int, seq: int, body: bytes) -> Message:
    """Build the message of a CRC-checked frame.

    Raises
    ------
    ProtocolError
        UNKNOWN_TYPE, BAD_LENGTH, or BAD_VERSION (a HELLO / HELLO_REPLY with another version).
    """
    cls = MESSAGE_TYPES.get(msg_type)
    if cls is None:
        raise ProtocolError(ErrorCode.UNKNOWN_TYPE, msg_type, seq, f"type 0x{msg_type:02x}")
    if len(body) != cls.FMT.size:
        raise ProtocolError(ErrorCode.BAD_LENGTH, msg_type, seq,
                            f"{cls.__name__} body {len(body)} bytes, expected {cls.FMT.size}")
    try:
        msg = cls.from_wire(cls.FMT.unpack(body))
    except ValueError as exc:  # a non-finite float
        raise ProtocolError(ErrorCode.OUT_OF_RANGE, msg_type, seq, str(exc)) from None
    if isinstance(msg, Hello | HelloReply) and msg.version != PROTOCOL_VERSION:
        raise ProtocolError(ErrorCode.BAD_VERSION, msg_type, seq,
                            f"protocol version {msg.version}, this side speaks {PROTOCOL_VERSION}",
                            peer_version=msg.version)
    return msg


def decode(block: bytes) -> tuple[int, Message]:
    """Decode one COBS block (delimiter stripped) into ``(seq, message)``.

    Raises FrameError (bad block) or ProtocolError (valid CRC, bad content).
    """
    try:
        frame = cobs_decode(block)
    except CobsError as exc:
        raise FrameError("cobs", str(exc)) from None
    msg_type, seq, body = parse_frame(frame)
    return seq, decode_body(msg_type, seq, body)


@dataclass
class DecoderStats:
    """Counters of a :class:`FrameDecoder` (all since construction)."""

    frames_good: int = 0
    crc_errors: int = 0
    cobs_errors: int = 0
    short_frames: int = 0
    oversized: int = 0
    protocol_errors: int = 0
    bytes_in: int = 0


@dataclass
class LinkCounters(DecoderStats):
    """The counters both ends of a link keep: the decoder's, plus sequence accounting
    (:class:`SeqTracker`), REFUSE frames and frames sent. The device's
    ``FirmwareStats`` and the host's ``LinkStats`` extend it."""

    seq_gaps: int = 0
    duplicates: int = 0
    refusals: int = 0
    frames_sent: int = 0


@dataclass
class FrameDecoder:
    """Stream decoder: feed bytes as they arrive, get whole frames back.

    The pending buffer never holds more than :data:`MAX_ENCODED_LEN` bytes: a longer run
    without a delimiter is counted as ``oversized`` and skipped up to the next 0x00.
    Nothing raises: bad blocks are counted, and blocks with a valid CRC but bad content
    are returned as :class:`ProtocolError` items so a device can refuse them.
    """

    stats: DecoderStats = field(default_factory=DecoderStats)
    _buf: bytearray = field(default_factory=bytearray)
    _discarding: bool = False

    def reset(self) -> None:
        """Drop any partial frame (after reopening a port)."""
        self._buf.clear()
        self._discarding = False

    def feed(self, data: bytes) -> list[tuple[int, Message] | ProtocolError]:
        """Consume ``data``; return the complete frames in it, in order."""
        out: list[tuple[int, Message] | ProtocolError] = []
        st = self.stats
        st.bytes_in += len(data)
        start = 0
        n = len(data)
        while start < n:
            end = data.find(0, start)
            if end < 0:  # no delimiter: keep the tail, bounded
                if not self._discarding:
                    self._buf += data[start:]
                    if len(self._buf) > MAX_ENCODED_LEN:
                        st.oversized += 1
                        self._buf.clear()
                        self._discarding = True
                break
            if self._discarding:
                self._discarding = False
            else:
                if self._buf:
                    self._buf += data[start:end]
                    block = bytes(self._buf)
                    self._buf.clear()
                else:
                    block = data[start:end]
                if block:  # empty blocks (repeated delimiters) are legal padding
                    self._decode_block(block, out)
            start = end + 1
        return out

    def _decode_block(self, block: bytes, out: list) -> None:
        st = self.stats
        if len(block) > MAX_ENCODED_LEN:
            st.oversized += 1
            return
        try:
            out.append(decode(block))
            st.frames_good += 1
        except FrameError as exc:
            if exc.kind == "crc":
                st.crc_errors += 1
            elif exc.kind == "cobs":
                st.cobs_errors += 1
            elif exc.kind == "short":
                st.short_frames += 1
            else:
                st.oversized += 1
        except ProtocolError as exc:
            st.protocol_errors += 1
            out.append(exc)


@dataclass
class SeqTracker:
    """Receiver-side sequence accounting for one direction of a link.

    ``delta = (seq - last) mod 2**16``: 0 is a duplicate (drop), 1..32767 is new
    (``delta - 1`` frames were lost), 32768.. is stale (out of order; drop, counted as a
    duplicate). :meth:`reset` (on HELLO / HELLO_REPLY) accepts the next seq as is.
    """

    gaps: int = 0
    duplicates: int = 0
    last: int | None = None

    def reset(self, seq: int | None = None) -> None:
        self.last = seq

    def accept(self, seq: int) -> bool:
        """Record ``seq``; True when it is new and should be processed."""
        if self.last is None:
            self.last = seq
            return True
        delta = (seq - self.last) & 0xFFFF
        if delta == 0 or delta >= 0x8000:
            self.duplicates += 1
            return False
        self.gaps += delta - 1
        self.last = seq
        return True


def random_message(rng) -> Message:
    """A message of a random type with random in-range field values, for fuzzing and
    benchmarks: integer fields uniform over their ``RANGES``, float fields normal
    (sd 10), optional floats absent with probability 1/4, ``version`` always
    :data:`PROTOCOL_VERSION`. ``rng``: a NumPy Generator."""
    cls = list(MESSAGE_TYPES.values())[int(rng.integers(len(MESSAGE_TYPES)))]
    values: list[float | int | None] = []
    for name, r in zip(cls.field_names(), cls.RANGES, strict=True):
        if r == OPTIONAL_F64:
            values.append(None if rng.random() < 0.25 else float(rng.normal(0.0, 10.0)))
        elif r == OPTIONAL_I16:
            values.append(None if rng.random() < 0.25 else int(
                rng.integers(-VELOCITY_MRAD_S_MAX, VELOCITY_MRAD_S_MAX + 1)))
        elif r is None:
            values.append(float(rng.normal(0.0, 10.0)))
        else:
            values.append(PROTOCOL_VERSION if name == "version"
                          else int(rng.integers(r[0], r[1] + 1)))
    return cls(*values)
