"""Consistent Overhead Byte Stuffing (COBS) with a 0x00 frame delimiter.

Cheshire & Baker, "Consistent Overhead Byte Stuffing", IEEE/ACM Trans.
Networking 7(2), 1999. The encoded block contains no 0x00 byte, so a 0x00 on
the wire always ends a frame and a receiver resynchronises at the next 0x00
after garbage or a lost byte. Overhead: at most ``ceil(n / 254)`` bytes (one
code byte per run of up to 254 non-zero bytes), plus the delimiter.

Encoding: the data is split at its zero bytes; each piece is written as a code
byte ``len(piece) + 1`` followed by the piece, where a piece of 254 bytes or more
is cut into 254-byte runs with code 0xFF (a 0xFF run implies no zero); data that
ends with a 0xFF run gets no trailing empty block. Decoding appends a zero after
every run whose code is not 0xFF, except at the end of the block.
"""

from __future__ import annotations


class CobsError(ValueError):
    """A block that is not a valid COBS encoding (a zero byte, or a run that
    points past the end of the block)."""


def max_encoded_len(n: int) -> int:
    """Upper bound of ``len(cobs_encode(data))`` for ``len(data) == n`` (no delimiter)."""
    return n + n // 254 + 1


def cobs_encode(data: bytes) -> bytes:
    """COBS-encode ``data``; the result contains no 0x00 (delimiter not appended)."""
    out = bytearray()
    pieces = bytes(data).split(b"\x00")
    last = len(pieces) - 1
    for k, piece in enumerate(pieces):
        full_run = False
        while len(piece) >= 254:
            out.append(0xFF)
            out += piece[:254]
            piece = piece[254:]
            full_run = True
        if full_run and not piece and k == last:
            break  # a final 0xFF run needs no trailing block (canonical encoding)
        out.append(len(piece) + 1)
        out += piece
    return bytes(out)


def cobs_decode(block: bytes) -> bytes:
    """Decode one COBS block (without its delimiter).

    Raises
    ------
    CobsError
        When the block contains 0x00 or a code byte runs past the end.
    """
    out = bytearray()
    i = 0
    n = len(block)
    while i < n:
        code = block[i]
        if code == 0:
            raise CobsError(f"zero byte at offset {i} inside a COBS block")
        end = i + code
        if end > n:
            raise CobsError(f"COBS run of {code - 1} bytes at offset {i} exceeds the block")
        run = block[i + 1:end]
        if 0 in run:
            raise CobsError("zero byte inside a COBS run")
        out += run
        i = end
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)
