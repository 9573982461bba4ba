"""Speed of reading a 30 s vsctl-log/1 trial into columns (issue #19: goal ≤ 0.3 s).

Times, best of N in one run: ``read_log`` followed by every channel's columns (what an analysis
pays), the reader's parts (scan / JSON + columns), and, for a ratio that does not depend on the
machine's load, the plain way with the ``mcap`` library's own reader (a record object and one
``orjson.loads`` per message, then numpy columns).
"""

from __future__ import annotations

import contextlib
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import orjson
from mcap.reader import make_reader

from vsctl.config import load_config
from vsctl.logio.reader import read_log, scan
from vsctl.sim.trial import simulate_to_file


def read_columns(path: Path) -> int:
    log = read_log(path)
    n = 0
    for ch in log.channels.values():
        n += len(ch)
        _ = ch.columns
    return n


def plain_mcap(path: Path) -> int:
    rows: dict[str, list[Any]] = {}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            rows.setdefault(channel.topic, []).append(orjson.loads(message.data))
    n = 0
    for msgs in rows.values():
        n += len(msgs)
        for key in msgs[0]:
            with contextlib.suppress(TypeError, ValueError):
                np.asarray([m[key] for m in msgs], dtype=np.float64)
    return n


def best(fn: Any, repeat: int) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return min(times), out


def main() -> None:
    if len(sys.argv) > 1:
        measure(Path(sys.argv[1]))
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "paper-30s.mcap"
        simulate_to_file(load_config(), path)  # the paper's 30 s trial, shipped defaults
        measure(path)


def measure(path: Path) -> None:
    repeat = 5
    t_read, n = best(lambda: read_columns(path), repeat)
    t_scan, _ = best(lambda: scan(path), repeat)
    t_plain, _ = best(lambda: plain_mcap(path), 3)
    print(f"reading {path.name} ({path.stat().st_size / 1e6:.1f} MB, {n} messages) into "
          f"columns, best of {repeat}:")
    print(f"  read_log + every channel's columns  {t_read:.3f} s  ({n / t_read / 1e3:.0f} k msg/s;"
          " goal ≤ 0.3 s)")
    print(f"    of which the scan (records, CRCs)  {t_scan:.3f} s")
    print(f"  the mcap library's reader + orjson   {t_plain:.3f} s  "
          f"(vsctl is {t_plain / t_read:.1f}x faster)")


if __name__ == "__main__":
    main()
