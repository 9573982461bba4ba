"""Speed of reading a 30 s vsctl-log/1 trial into columns (issue #19: goal ≤ 0.3 s).

Times, best of N in one run: ``read_log`` followed by every channel's columns (what an analysis
pays), the reader's parts (scan / JSON + columns), the same in a fresh process (numba's import
and its cached kernels' loading included), a 1 s window (``--from 12 --to 13``: the chunks read
and the time), and, for a ratio that does not depend on the machine's load, the plain way with
the ``mcap`` library's own reader (a record object and one ``orjson.loads`` per message, then
numpy columns).

``--against DIR``: also time another vsctl source tree (e.g. an older commit, ``git archive
COMMIT vsctl | tar -x -C DIR``) on the same file, alternating with this one in fresh
processes, and print the ratio — before/after in one run.

    python benchmarks/read_speed.py [LOG] [--against DIR]
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import orjson
from mcap.reader import make_reader
from trees import with_bytecode

from vsctl.config import load_config
from vsctl.logio.reader import read_log, scan
from vsctl.logio.select import selection
from vsctl.sim.trial import simulate_to_file

# what a fresh process runs: the import, the first read_log + every channel's columns (numba's
# import and its cached kernels' loading included, as a command pays them), then the best of 3
_INNER = """
import sys, time
t = time.perf_counter()
from vsctl.logio.reader import read_log
imported = time.perf_counter() - t

def once():
    t = time.perf_counter()
    log = read_log(sys.argv[1])
    for ch in log.channels.values():
        _ = ch.columns
    return time.perf_counter() - t

first = once()
print(imported, first, min(once() for _ in range(3)))
"""


def read_columns(path: Path) -> int:
    log = read_log(path)
    n = 0
    for ch in log.channels.values():
        n += len(ch)
        _ = ch.columns
    return n


def read_window(path: Path) -> tuple[int, int | None]:
    log = read_log(path, select=selection(start="12", end="13"))
    for ch in log.channels.values():
        _ = ch.columns
    return log.quality.chunks_read, log.quality.chunks_expected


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


def fresh(path: Path, tree: str) -> tuple[float, float, float]:
    """(import, first read, best later read) in a new process whose vsctl is ``tree``'s."""
    env = dict(os.environ, PYTHONPATH=tree)
    out = subprocess.run([sys.executable, "-c", _INNER, str(path)], env=env, check=True,
                         capture_output=True, text=True).stdout
    a, b, c = (float(x) for x in out.strip().splitlines()[-1].split())
    return a, b, c


def main() -> None:
    args = sys.argv[1:]
    against = None
    if "--against" in args:
        i = args.index("--against")
        against = args[i + 1]
        del args[i:i + 2]
        with_bytecode(Path(against))  # both trees' fresh processes import from bytecode
    with_bytecode()
    if args:
        measure(Path(args[0]), against)
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "paper-30s.mcap"
        simulate_to_file(load_config(), path)  # the paper's 30 s trial, shipped defaults
        measure(path, against)


def measure(path: Path, against: str | None) -> None:
    repeat = 5
    read_columns(path)  # numba's kernels loaded (or compiled) before timing
    t_read, n = best(lambda: read_columns(path), repeat)
    t_scan, _ = best(lambda: scan(path), repeat)
    t_win, (read, total) = best(lambda: read_window(path), repeat)
    t_plain, _ = best(lambda: plain_mcap(path), 3)
    here = str(Path(__file__).resolve().parents[1])
    print(f"reading {path.name} ({path.stat().st_size / 1e6:.1f} MB, {n} messages) into "
          f"columns, best of {repeat}:")
    print(f"  read_log + every channel's columns  {t_read:.3f} s  ({n / t_read / 1e3:.0f} k msg/s;"
          " goal ≤ 0.3 s)")
    print(f"    of which the scan (records, CRCs)  {t_scan:.3f} s")
    print(f"  a 1 s window (--from 12 --to 13)     {t_win:.3f} s  ({read} of {total} chunks)")
    print(f"  the mcap library's reader + orjson   {t_plain:.3f} s  "
          f"(vsctl is {t_plain / t_read:.1f}x faster)")
    trees = [("this tree", here)] + ([("--against", against)] if against else [])
    runs: dict[str, list[tuple[float, float, float]]] = {name: [] for name, _ in trees}
    for _ in range(5):  # alternating, so both see the same load
        for name, tree in trees:
            runs[name].append(fresh(path, tree))
    best_of = {name: tuple(min(r[i] for r in runs[name]) for i in range(3)) for name in runs}
    for name, _ in trees:
        imp, first, later = best_of[name]
        print(f"  fresh process, {name:<9}: import {imp:.3f} s, first read {first:.3f} s, "
              f"later reads {later:.3f} s (best of 5 processes)")
    if against:
        a, b = best_of["--against"], best_of["this tree"]
        print(f"  this tree / {against}: first read {a[1] / b[1]:.2f}x faster, later reads "
              f"{a[2] / b[2]:.2f}x faster, import {b[0] - a[0]:+.3f} s")

if __name__ == "__main__":
    main()
