"""Reading a recording back: decoded messages by topic (tests, tools, benchmarks).

Protobuf channels are decoded with the schemas stored in the file
(``mcap_protobuf.decoder``), JSON channels with :func:`json.loads`.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.summary import Summary
from mcap.well_known import MessageEncoding
from mcap_protobuf.decoder import DecoderFactory


@dataclass(frozen=True)
class Channel:
    """A channel of a recording: its topic, message encoding and schema name."""

    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str


def summary_of(path: str | Path) -> Summary:
    """The summary section of a finished recording.

    Raises
    ------
    ValueError
        The file has no valid footer or summary (the recording was not closed).
    """
    with open(path, "rb") as fh:
        try:
            summary = make_reader(fh).get_summary()
        except (OSError, McapError) as exc:
            raise ValueError(f"{path}: not a finished MCAP file (the recording was not "
                             f"closed): {exc}") from None
    if summary is None or summary.statistics is None:
        raise ValueError(f"{path}: no summary section (the recording was not closed)")
    return summary


def channels(path: str | Path) -> dict[str, Channel]:
    """The channels of a finished recording, by topic (from its summary section)."""
    summary = summary_of(path)
    out = {}
    for ch in summary.channels.values():
        schema = summary.schemas.get(ch.schema_id)
        out[ch.topic] = Channel(ch.topic, ch.message_encoding,
                                schema.name if schema else "", schema.encoding if schema else "")
    return out


def message_counts(path: str | Path) -> dict[str, int]:
    """Messages per topic, from the recording's statistics record."""
    summary = summary_of(path)
    topic = {cid: ch.topic for cid, ch in summary.channels.items()}
    return {topic[cid]: n for cid, n in summary.statistics.channel_message_counts.items()}


def iter_messages(path: str | Path, topics: list[str] | None = None
                  ) -> Iterator[tuple[str, float, Any]]:
    """``(topic, log_time_s, decoded)`` in log-time order; JSON messages as dicts."""
    factory = DecoderFactory()
    decoders: dict[int, Any] = {}
    with open(path, "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages(topics=topics):
            t_s = message.log_time * 1e-9
            if channel.message_encoding == MessageEncoding.JSON:
                yield channel.topic, t_s, json.loads(message.data)
                continue
            if channel.id not in decoders:
                decoders[channel.id] = factory.decoder_for(channel.message_encoding, schema)
            yield channel.topic, t_s, decoders[channel.id](message.data)

def read_topics(path: str | Path, topics: list[str] | None = None
                ) -> dict[str, list[tuple[float, Any]]]:
    """All messages by topic: ``{topic: [(log_time_s, decoded), ...]}``."""
    out: dict[str, list[tuple[float, Any]]] = {}
    for topic, t_s, msg in iter_messages(path, topics):
        out.setdefault(topic, []).append((t_s, msg))
    return out
