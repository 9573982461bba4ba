"""``vsctl recover``: salvage a log whose recorder died, up to its last complete chunk."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import orjson

from vsctl.errors import LogError
from vsctl.logio import schemas as S
from vsctl.logio.clock import clock_shift_ns, write_remapped
from vsctl.logio.reader import scan
from vsctl.outputs import atomic_output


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
    shift = clock_shift_ns(raw)  # the rig clock from the arrivals salvaged (vsctl.logio.clock)
    with atomic_output(out, force) as tmp, open(tmp, "wb") as stream:
        write_remapped(raw, stream, shift)
    rig_time = None
    enc = next((c for c in raw.channels.values() if c.topic == S.TOPIC_ENCODER and len(c)),
               None)
    if enc is not None:  # publish time is rig time mapped onto the epoch
        last = max(int(ch.publish_time.max()) for ch in raw.channels.values() if len(ch))
        first_t = float(orjson.loads(enc.payload(0))["t"])
        rig_time = (last - int(enc.publish_time[0])) / S.NS + first_t
    q = raw.quality
    return RecoverResult(out, q.complete, {c.topic: len(c) for c in raw.channels.values()},
                         rig_time, q.damage())
