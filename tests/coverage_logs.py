"""Damaged and foreign copies of a simulated log, for the ``test_cov_*.py`` tests of the
branches that refuse them (docs/testing.md, "Branch coverage"). Not a test module.

A copy is written with the mcap library (not vsctl's writer), so what vsctl reads back is only
what the copy says: messages left out or edited, metadata replaced."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from mcap.writer import Writer

#: ``edit(topic, n, message) -> message or None`` (n: the message's index in its channel;
#: None leaves the message out; bytes are written as the payload, as they are).
Edit = Callable[[str, int, dict[str, Any]], dict[str, Any] | bytes | None]
#: ``meta(name, values) -> values or None`` (None leaves the metadata record out).
Meta = Callable[[str, dict[str, str]], dict[str, str] | None]


def rewrite_log(src: Path, dst: Path, *, edit: Edit | None = None,
                drop: Callable[[str, int], bool] | None = None, meta: Meta | None = None,
                extra: tuple[str, list[tuple[int, dict[str, Any]]]] | None = None) -> Path:
    """``src`` copied to ``dst`` with each JSON message passed through ``edit`` and each
    metadata record through ``meta``; attachments, schemas and times kept; ``drop(topic, n)``:
    messages left out, the others' payloads kept byte for byte (without ``edit``). ``extra``: a
    channel (topic, [(publish time ns, message)]) added after the copied messages, its schema
    an empty JSON Schema (a topic vsctl-log/1 does not define)."""
    with open(src, "rb") as f_in, open(dst, "wb") as f_out:
        reader = make_reader(f_in)
        w = Writer(f_out)
        w.start()
        for m in reader.iter_metadata():
            values = dict(m.metadata) if meta is None else meta(m.name, dict(m.metadata))
            if values is not None:
                w.add_metadata(m.name, values)
        for a in reader.iter_attachments():
            w.add_attachment(a.log_time, a.create_time, a.name, a.media_type, a.data)
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        seen: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.id not in channels:
                if schema.id not in schemas:
                    schemas[schema.id] = w.register_schema(schema.name, schema.encoding,
                                                           schema.data)
                channels[channel.id] = w.register_channel(channel.topic,
                                                          channel.message_encoding,
                                                          schemas[schema.id])
            n = seen.get(channel.id, 0)
            seen[channel.id] = n + 1
            if drop is not None and drop(channel.topic, n):
                continue
            data = message.data
            if edit is not None:
                body = edit(channel.topic, n, json.loads(data))
                if body is None:
                    continue
                data = body if isinstance(body, bytes) else json.dumps(body).encode()
            w.add_message(channels[channel.id], message.log_time, data,
                          message.publish_time, message.sequence)
        if extra is not None:
            topic, bodies = extra
            cid = w.register_channel(topic, "json", w.register_schema("lab", "jsonschema",
                                                                    b"{}"))
            for seq, (when, body) in enumerate(bodies):
                w.add_message(cid, when, json.dumps(body).encode(), when, seq)
        w.finish()
    return dst


def edit_rig_config(change: Callable[[dict[str, Any]], None]) -> Meta:
    """A ``meta`` that applies ``change`` to the trial's ``rig_config`` JSON."""
    def meta(name: str, values: dict[str, str]) -> dict[str, str]:
        if name == "vsctl.trial":
            config = json.loads(values["rig_config"])
            change(config)
            values["rig_config"] = json.dumps(config)
        return values
    return meta
