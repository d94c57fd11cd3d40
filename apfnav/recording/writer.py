"""An MCAP file of protobuf (Foxglove schema) and JSON channels, in session time.

:class:`McapRecording` registers a channel and its schema the first time a topic
is written: protobuf messages carry their ``FileDescriptorSet`` (what Foxglove
and Lichtblick decode them with), JSON messages a JSON Schema. Log and publish
times are the session's simulated time in nanoseconds. Chunks are LZ4
compressed (``lz4`` comes with ``mcap``; zstd would need one more package).

Closing writes the summary section (index, statistics); a file is only valid
after :meth:`McapRecording.close`, which is idempotent and runs with SIGINT,
SIGTERM and SIGHUP held back (:func:`signals_deferred`): Ctrl-C in the middle of
a write cannot leave a half-written record, and a second Ctrl-C cannot stop
the close half way.
"""

from __future__ import annotations

import contextlib
import json
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

from apfnav.outputs import to_jsonable
from apfnav.recording.messages import time_ns

PROFILE = ""
"""MCAP profile: none (protobuf and JSON channels; ``ros2`` would mean CDR)."""
DEFERRED_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_deferring: list[bool] = []
"""Non-empty while the main thread is inside :func:`signals_deferred`."""


@contextlib.contextmanager
def signals_deferred(signals: tuple[signal.Signals, ...] = DEFERRED_SIGNALS) -> Iterator[None]:
    """Hold back ``signals`` while the block runs, then deliver them to the handlers
    that were in place (the first one that raises ends the delivery).

    Re-entrant: an inner block inside an outer one changes nothing. Outside the
    main thread (no handlers can be set there) the block just runs.
    """
    if threading.current_thread() is not threading.main_thread() or _deferring:
        yield
        return
    pending: list[int] = []
    previous = {s: signal.signal(s, lambda signum, frame: pending.append(signum))
                for s in signals}
    _deferring.append(True)
    try:
        yield
    finally:
        _deferring.pop()
        for s, handler in previous.items():
            signal.signal(s, handler)
        for signum in pending:
            handler = previous[signal.Signals(signum)]
            if callable(handler):
                handler(signum, None)
            elif handler == signal.SIG_DFL and signum == signal.SIGINT:
                raise KeyboardInterrupt
            elif handler == signal.SIG_DFL:
                signal.raise_signal(signum)


class McapRecording:
    """Write ``path`` (an ``.mcap`` file). Use as a context manager or call :meth:`close`.

    Parameters
    ----------
    path : output file (its folder is created).
    chunk_size : bytes per compressed chunk.
    metadata : ``{name: {key: value}}`` MCAP metadata records (strings).
    """

    def __init__(self, path: str | Path, *, chunk_size: int = 1 << 20,
                 metadata: dict[str, dict[str, str]] | None = None) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh: IO[bytes] | None = self.path.open("wb")
        self._writer = Writer(self._fh, chunk_size=chunk_size,
                              compression=CompressionType.LZ4)
        self._writer.start(profile=PROFILE, library="apfnav")
        self._channels: dict[str, tuple[int, str]] = {}
        self._schemas: dict[str, int] = {}
        self.messages: dict[str, int] = {}
        """Messages written per topic."""
        for name, data in (metadata or {}).items():
            self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    @property
    def closed(self) -> bool:
        return self._fh is None

    def _schema_id(self, name: str, encoding: str, data: bytes) -> int:
        if name not in self._schemas:
            self._schemas[name] = self._writer.register_schema(name=name, encoding=encoding,
                                                               data=data)
        return self._schemas[name]

    def _channel(self, topic: str, kind: str, make: Any) -> int:
        known = self._channels.get(topic)
        if known is not None:
            if known[1] != kind:
                raise ValueError(f"topic {topic!r} has type {known[1]}, cannot write {kind}")
            return known[0]
        schema_id, encoding = make()
        cid = self._writer.register_channel(topic=topic, message_encoding=encoding,
                                            schema_id=schema_id)
        self._channels[topic] = (cid, kind)
        return cid

    def _add(self, cid: int, topic: str, t_s: float, data: bytes) -> None:
        if self._fh is None:
            raise ValueError(f"{self.path}: recording already closed")
        ns = time_ns(t_s)
        seq = self.messages.get(topic, 0)
        with signals_deferred():
            self._writer.add_message(channel_id=cid, log_time=ns, publish_time=ns, data=data,
                                     sequence=seq)
        self.messages[topic] = seq + 1

    def write_proto(self, topic: str, message: Any, t_s: float) -> None:
        """Write a protobuf message (e.g. ``foxglove.Grid``) on ``topic`` at ``t_s`` (s)."""
        cls = type(message)
        name = cls.DESCRIPTOR.full_name

        def make() -> tuple[int, str]:
            fds = build_file_descriptor_set(cls).SerializeToString()
            return self._schema_id(name, SchemaEncoding.Protobuf, fds), MessageEncoding.Protobuf

        cid = self._channel(topic, name, make)
        self._add(cid, topic, t_s, message.SerializeToString())

    def write_json(self, topic: str, record: dict[str, Any], t_s: float,
                   schema_name: str | None = None) -> None:
        """Write a JSON object on ``topic`` at ``t_s`` (s); NumPy values and
        non-finite floats are converted (:func:`apfnav.outputs.to_jsonable`)."""
        name = schema_name or f"apfnav{topic.replace('/', '.')}"

        def make() -> tuple[int, str]:
            schema = json.dumps({"type": "object", "title": name}).encode()
            return self._schema_id(name, SchemaEncoding.JSONSchema, schema), \
                MessageEncoding.JSON

        cid = self._channel(topic, "json", make)
        data = json.dumps(to_jsonable(record), separators=(",", ":")).encode()
        self._add(cid, topic, t_s, data)

    def close(self) -> None:
        """Write the summary section and close the file (idempotent)."""
        if self._fh is None:
            return
        with signals_deferred():
            try:
                self._writer.finish()
            finally:
                self._fh.close()
                self._fh = None

    def __enter__(self) -> McapRecording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
