"""Helpers shared by several test files (one copy each): exact unicycle motion, a
reference wire framing independent of the bridge's encoder, the bad-config check, and
a benchmark script loaded as a module.

Import as ``from testkit import ...`` (pytest puts this folder on ``sys.path``).
"""

from __future__ import annotations

import binascii
import importlib.util
import math
import struct
from pathlib import Path

import numpy as np
import pytest

DT_S = 1.0 / 30.0
"""The default control period of the tests (s)."""


def unicycle_step(pose: np.ndarray, v_m_s: float, w_rad_s: float,
                  dt_s: float = DT_S) -> np.ndarray:
    """Exact unicycle integration over ``dt_s``: the arc of constant ``v``, ``w``.

    ``pose`` is ``(x_m, y_m, theta_rad)``; returns the new pose (3,). For ``w != 0``
    the robot moves on the circle of radius ``r = v / w``:
    ``x' = x + r (sin(th + w dt) - sin th)``, ``y' = y - r (cos(th + w dt) - cos th)``.
    """
    x, y, th = pose
    if abs(w_rad_s) < 1e-12:
        return np.array([x + v_m_s * dt_s * math.cos(th), y + v_m_s * dt_s * math.sin(th), th])
    r = v_m_s / w_rad_s
    return np.array([x + r * (math.sin(th + w_rad_s * dt_s) - math.sin(th)),
                     y - r * (math.cos(th + w_rad_s * dt_s) - math.cos(th)), th + w_rad_s * dt_s])


def cobs_reference(data: bytes) -> bytes:
    """COBS (Cheshire & Baker 1999) written from the definition, independently of
    :func:`apfnav.bridge.cobs.cobs_encode`: each zero ends a group, a group is sent as
    ``len + 1`` and its bytes, a run of 254 non-zero bytes as ``0xFF`` and the run
    (no zero implied); a trailing full run needs no closing group."""
    out = bytearray()
    groups = data.split(b"\x00")
    for i, group in enumerate(groups):
        last = i == len(groups) - 1
        while len(group) >= 254:
            out += b"\xff" + group[:254]
            group = group[254:]
            if last and not group:
                return bytes(out)
        out += bytes([len(group) + 1]) + group
    return bytes(out)


def crc_frame(raw: bytes) -> bytes:
    """``raw`` with its CRC-16/XMODEM appended little-endian (``binascii.crc_hqx``)."""
    return raw + struct.pack("<H", binascii.crc_hqx(raw, 0))


def raw_wire(msg_type: int, seq: int, body: bytes) -> bytes:
    """The delimited wire bytes of any type, seq and body with a valid CRC (the codec
    refuses to build such frames): ``00 COBS(type seq_le16 body crc_le16) 00``."""
    return b"\x00" + cobs_reference(crc_frame(struct.pack("<BH", msg_type, seq) + body)) \
        + b"\x00"


def assert_config_error(tmp_path: Path, text: str, line: int, key: str) -> None:
    """Loading the YAML ``text`` fails with ``bad.yaml:LINE: KEY`` in the message."""
    from apfnav.config import load_config
    from apfnav.errors import InputError

    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(InputError) as exc:
        load_config(f)
    assert f"bad.yaml:{line}: {key}" in str(exc.value)


def load_benchmark(name: str):
    """``benchmarks/<name>.py`` loaded as a module (the scripts are not a package)."""
    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"{name}_bench", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
