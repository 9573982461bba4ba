"""``vsctl record --rig`` onto a filesystem that fills up during the trial.

Each case runs ``vsctl rig serve --sim --speed 1`` and ``vsctl record --rig`` (a 10 s
visual-servo trial, the default 2 s watchdog) with the output on a tmpfs of the given size in
a private mount namespace (``unshare -rm``: no root needed where user namespaces are allowed).
It prints per case: the recorder's exit code, how the rig's trial ended (``stopped``: by the
recorder; ``watchdog``: the rig ran on until its watchdog), the rig time at the end, whether the
recorder's one ``vsctl:`` line names the file, the rig time and the ticks kept, and the ticks
``vsctl recover`` salvages from the ``.partial`` (the tmpfs is gone once the namespace ends, so
the partial is copied out by the same shell), then the counts.

Run: python benchmarks/full_disk_record.py  (about 30 s)
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from vsctl.logio import schemas as S
from vsctl.logio.reader import scan

# the vsctl program as the console script runs it (an earlier tree: its main)
PROGRAM = "from vsctl.cli import main as m; getattr(m, \"program\", m.main)()"
VSCTL = [sys.executable, "-c", PROGRAM]
SIZES_KB = (150, 300, 600, 1200)
LINE = re.compile(r"vsctl: error: (\S+): cannot be written \(No space left on device\): the "
                  r"trial was stopped on the rig at rig time ([0-9.]+) s of 10 s: .* keeps "
                  r"(\d+) ticks")


def case(size_kb: int, work: Path) -> dict[str, object]:
    mnt, kept = work / f"tmpfs-{size_kb}", work / f"kept-{size_kb}.partial"
    mnt.mkdir()
    rig = subprocess.Popen([*VSCTL, "rig", "serve", "--sim", "--port", "0"],
                           stderr=subprocess.PIPE, text=True)
    try:
        assert rig.stderr is not None
        port = re.search(r"127\.0\.0\.1:(\d+)", rig.stderr.readline())
        assert port is not None
        out = mnt / "trial.mcap"
        record = " ".join(f"'{a}'" for a in [*VSCTL, "record", "--rig",
                                             f"127.0.0.1:{port.group(1)}", "-o", str(out),
                                             "--duration", "10", "--set",
                                             "trajectory.pd_init_s=0.5"])
        start = time.monotonic()
        done = subprocess.run(["unshare", "-rm", "sh", "-c",
                               f"mount -t tmpfs -o size={size_kb}k tmpfs '{mnt}' && "
                               f"{record}; rc=$?; cp '{out}.partial' '{kept}' 2>/dev/null; "
                               "exit $rc"], capture_output=True, text=True, timeout=120)
        wall = time.monotonic() - start
        time.sleep(0.5)
    finally:
        rig.terminate()
        _, log = rig.communicate(timeout=10)
    ended = re.search(r"finished \((\w[\w-]*)\) at rig time ([0-9.]+) s", log)
    lines = [ln for ln in done.stderr.splitlines() if ln.startswith("vsctl:")]
    named = len(lines) == 1 and LINE.match(lines[0])
    salvaged = (sum(len(c) for c in scan(kept).channels.values() if c.topic == S.TOPIC_ENCODER)
                if kept.exists() else None)
    return {"size_kb": size_kb, "exit": done.returncode, "rig_end": ended.group(1) if ended
            else "?", "rig_time": float(ended.group(2)) if ended else None, "wall_s": wall,
            "one_line": bool(named), "ticks_said": int(named.group(3)) if named else None,
            "ticks_salvaged": salvaged, "line": lines[-1] if lines else done.stderr[-200:]}


def main() -> None:
    if shutil.which("unshare") is None or subprocess.run(["unshare", "-rm", "true"]
                                                         ).returncode != 0:
        sys.exit("needs unshare(1) with user and mount namespaces")
    with tempfile.TemporaryDirectory() as tmp:
        rows = [case(size, Path(tmp)) for size in SIZES_KB]
    for r in rows:
        print(f"tmpfs {r['size_kb']:>5} kB: exit {r['exit']}, rig trial ended "
              f"{r['rig_end']} at {r['rig_time']} s (wall {r['wall_s']:.1f} s), one line "
              f"naming file/rig time/ticks: {r['one_line']}, ticks said {r['ticks_said']}, "
              f"salvaged {r['ticks_salvaged']}")
        print(f"    {r['line']}")
    n = len(rows)
    same = sum(r["ticks_said"] is not None and r["ticks_said"] == r["ticks_salvaged"]
               for r in rows)
    print(f"stopped by the recorder: {sum(r['rig_end'] == 'stopped' for r in rows)} of {n}; "
          f"by the watchdog: {sum(r['rig_end'] == 'watchdog' for r in rows)} of {n}; exit 1: "
          f"{sum(r['exit'] == 1 for r in rows)} of {n}; one line: "
          f"{sum(bool(r['one_line']) for r in rows)} of {n}; ticks said = ticks salvaged: "
          f"{same} of {n}")


if __name__ == "__main__":
    main()
