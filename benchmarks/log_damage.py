"""Fault injection into vsctl-log/1 files: how many damaged logs pass as intact (goal 0).

A 3 s simulated trial is mutated in seeded, reproducible ways — single bit flips anywhere in
the file, bit flips inside chunk data, truncations at random lengths, a zeroed 64-byte block, a
deleted byte range — and each mutant is read as every command reads it (``read_log`` and every
channel's columns). Each mutant ends in one of:

* refused — one ``LogError`` line (not a log, or unusable);
* damaged — read, and the read says so (``complete`` False: the commands warn and exit 3);
* harmless — read as complete and every message, metadata record and attachment is identical
  to the original (the mutation hit bytes nothing reads, e.g. a message index);
* PASSED AS INTACT — read as complete but something differs from the original (the bad case);
* traceback — any other exception (a bug).

Run: ``python benchmarks/log_damage.py [N]`` (N mutants per kind, default 60). Message
indexes are not read (harmless when hit); metadata, header and attachments outside chunks are
covered by the data-section CRC only when the writer writes one.
"""

from __future__ import annotations

import sys
import tempfile
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from vsctl.config import load_config
from vsctl.errors import VsctlError
from vsctl.logio.reader import read_log, scan
from vsctl.sim.trial import simulate_to_file

Mutation = Callable[[bytes, np.random.Generator], bytes]


def _spans(data: bytes, chunks: bool) -> list[tuple[int, int]]:
    """Byte ranges of chunk records (``chunks``), or of every other record but message
    indexes (header, schemas, channels, metadata, attachment, summary, footer)."""
    spans, pos = [], 8
    while pos + 9 <= len(data):
        op, length = data[pos], int.from_bytes(data[pos + 1:pos + 9], "little")
        if (op == 0x06) == chunks and op != 0x07:
            spans.append((pos, pos + 9 + length))
        if op == 0x02:
            break
        pos += 9 + length
    return spans


def flip_anywhere(data: bytes, rng: np.random.Generator) -> bytes:
    out = bytearray(data)
    out[int(rng.integers(8, len(data)))] ^= 1 << int(rng.integers(8))
    return bytes(out)


def _flip_in(spans: list[tuple[int, int]], data: bytes, rng: np.random.Generator) -> bytes:
    sizes = np.array([b - a for a, b in spans], dtype=float)
    a, b = spans[int(rng.choice(len(spans), p=sizes / sizes.sum()))]
    out = bytearray(data)
    out[int(rng.integers(a, b))] ^= 1 << int(rng.integers(8))
    return bytes(out)


def flip_in_chunk(data: bytes, rng: np.random.Generator) -> bytes:
    return _flip_in(_spans(data, chunks=True), data, rng)


def flip_outside_chunks(data: bytes, rng: np.random.Generator) -> bytes:
    return _flip_in(_spans(data, chunks=False), data, rng)


def truncate(data: bytes, rng: np.random.Generator) -> bytes:
    return data[: int(rng.integers(9, len(data)))]


def zero_block(data: bytes, rng: np.random.Generator) -> bytes:
    at = int(rng.integers(8, len(data) - 64))
    return data[:at] + bytes(64) + data[at + 64:]


def delete_range(data: bytes, rng: np.random.Generator) -> bytes:
    at = int(rng.integers(8, len(data) - 256))
    return data[:at] + data[at + int(rng.integers(1, 256)):]


KINDS: dict[str, Mutation] = {
    "bit flip anywhere": flip_anywhere, "bit flip in a chunk": flip_in_chunk,
    "bit flip in another record (metadata, schema, summary...)": flip_outside_chunks,
    "truncation": truncate, "zeroed 64-byte block": zero_block,
    "deleted byte range": delete_range,
}


def content(path: Path) -> Any:
    raw = scan(path)
    return ({ch.topic: (list(ch.sequence), list(ch.log_time), list(ch.publish_time),
                        list(ch.data)) for ch in raw.channels.values()},
            raw.metadata, raw.attachments)


def outcome(path: Path, original: Any) -> str:
    try:
        log = read_log(path)
        for ch in log.channels.values():
            _ = ch.columns
    except VsctlError:
        return "refused"
    except Exception:
        return "traceback"
    if not log.complete:
        return "damaged"
    return "harmless" if content(path) == original else "PASSED AS INTACT"


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 60
    rng = np.random.default_rng(2026)
    columns = ["refused", "damaged", "harmless", "PASSED AS INTACT", "traceback"]
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base.mcap"
        simulate_to_file(load_config(overrides=["trajectory.pd_init_s=0.5"]), base,
                         duration_s=3.0)
        data = base.read_bytes()
        original = content(base)
        print(f"mutants of a 3 s trial ({len(data) / 1e3:.0f} kB), {n} per kind, seed 2026:")
        print(f"| mutation | {' | '.join(columns)} |")
        print("|---|" + "---:|" * len(columns))
        total: Counter[str] = Counter()
        for name, mutate in KINDS.items():
            counts: Counter[str] = Counter()
            for k in range(n):
                path = Path(tmp) / f"m{k}.mcap"
                path.write_bytes(mutate(data, rng))
                counts[outcome(path, original)] += 1
            total.update(counts)
            print(f"| {name} | " + " | ".join(str(counts[c]) for c in columns) + " |")
        print("| **all** | " + " | ".join(f"**{total[c]}**" for c in columns) + " |")


if __name__ == "__main__":
    main()
