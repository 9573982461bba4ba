"""``vsctl recover``: salvage a log whose recorder died, up to its last complete chunk."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import orjson

from vsctl.errors import LogError
from vsctl.logio import schemas as S
from vsctl.logio.mcap_sink import McapSink
from vsctl.logio.reader import scan
from vsctl.outputs import atomic_output

NS = 1_000_000_000


@dataclass(frozen=True)
class RecoverResult:
    output: Path
    complete: bool  # the input had its footer: nothing was lost
    messages: dict[str, int]
    last_rig_time_s: float | None
    damage: str | None

    @property
    def exit_code(self) -> int:
        """The ``mcap recover`` convention: 0 nothing lost, 3 data lost."""
        return 0 if self.complete else 3


def recover(broken: Path, out: Path, *, force: bool = False) -> RecoverResult:
    raw = scan(broken)
    total = sum(len(ch) for ch in raw.channels.values())
    if total == 0 and not raw.metadata:
        raise LogError(f"{broken}: nothing recoverable (no complete chunk, no metadata)")
    if raw.metadata.get(S.TRIAL_METADATA) is None:  # refused before anything is written
        raise LogError(f"{broken}: not a vsctl-log/1 file (no {S.TRIAL_METADATA} metadata); "
                       f"nothing written to {out}")
    with atomic_output(out, force) as tmp, open(tmp, "wb") as stream:
        w = McapSink(stream, profile=raw.header.profile if raw.header else "",
                     library=raw.header.library if raw.header else "")
        for name, record in raw.metadata.items():
            w.add_metadata(name, record)
        for name, data in raw.attachments.items():
            w.add_attachment(0, 0, name, "application/toml" if name.endswith(".toml")
                             else "application/octet-stream", data)
        schema_ids: dict[tuple[str, str, bytes], int] = {}
        last: int | None = None
        for ch in raw.channels.values():
            key = (ch.schema_name, ch.schema_encoding, ch.schema_data)
            if key not in schema_ids:
                schema_ids[key] = w.register_schema(ch.schema_name, ch.schema_encoding,
                                                    ch.schema_data)
            cid = w.register_channel(ch.topic, ch.message_encoding, schema_ids[key])
            for lt, pt, seq, data in zip(ch.log_time.tolist(), ch.publish_time.tolist(),
                                         ch.sequence.tolist(), ch.data, strict=True):
                w.add_message(cid, log_time=lt, data=data, publish_time=pt, sequence=seq)
            if len(ch):
                last = max(last or 0, int(ch.publish_time.max()))
        w.finish()
    rig_time = None
    enc = next((c for c in raw.channels.values() if c.topic == S.TOPIC_ENCODER and len(c)),
               None)
    if last is not None and enc is not None:  # publish time is rig time mapped onto the epoch
        first_t = float(orjson.loads(enc.payload(0))["t"])
        rig_time = (last - int(enc.publish_time[0])) / NS + first_t
    return RecoverResult(out, raw.complete, {c.topic: len(c) for c in
                                             raw.channels.values()}, rig_time, raw.damage)
