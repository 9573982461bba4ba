"""Are vsctl's own Butterworth design, ``filtfilt`` and Savitzky–Golay filter worth keeping over
``scipy.signal``'s? (docs/speed.md, "Filters: vsctl's or scipy's")

Prints, in one run:

* **import** — CPU of importing ``scipy.signal`` and of importing ``vsctl.velocity.filters``
  (the design is in ``vsctl.velocity.rig``, which it imports), each in a fresh process after
  numpy and numba (which every command that runs a kernel has imported), best of ``--repeat``;
* **compute** — in-process, CPU best of ``--repeat``: the design of the 2nd-order 20 Hz low-pass at
  1 kHz, a zero-phase pass over the 30 s log's joint velocities (30 000 × 2, what ``vsctl
  velocity``'s zero-phase estimator and the sliding check run) and a 31-tick Savitzky–Golay
  pass over them, vsctl's and scipy's;
* **equal** — the largest difference between the two on those signals (0 means bit for bit);
* **who imports scipy.signal today** — for ``report``, ``check-sliding --no-predict`` and
  ``velocity`` on the log, in a fresh process each: whether ``scipy.signal`` ends up in
  ``sys.modules`` (if a command loads it anyway, vsctl's filters buy that command nothing).

    python benchmarks/filter_choice.py [LOG] [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from trees import with_bytecode

ROOT = Path(__file__).resolve().parents[1]
LOG = ROOT / "firmware_logs" / "sim-circle-sosm-friction.mcap"

_IMPORT = """
import time, numpy, numba
t = time.process_time()
import {module}
print(time.process_time() - t)
"""

_COMMAND = """
import sys
from vsctl.cli.main import cli
code = 0
try:
    cli.main(sys.argv[1:], standalone_mode=False)
except SystemExit as stop:
    code = stop.code
print(code, "scipy.signal" in sys.modules, "scipy.optimize" in sys.modules,
      "scipy.stats" in sys.modules)
"""


def import_cpu(module: str, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        out = subprocess.run([sys.executable, "-c", _IMPORT.format(module=module)],
                             capture_output=True, text=True, check=True).stdout
        best = min(best, float(out.split()[-1]))
    return best


def best_of(fn: Callable[[], Any], repeat: int) -> float:
    fn()
    best = float("inf")
    for _ in range(repeat):
        t = time.process_time()
        fn()
        best = min(best, time.process_time() - t)
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("log", nargs="?", type=Path, default=LOG)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    with_bytecode(ROOT)
    print(f"load {os.getloadavg()[0]:.1f}, {os.cpu_count()} cores")

    sp = import_cpu("scipy.signal", args.repeat)
    vs = import_cpu("vsctl.velocity.filters", args.repeat)
    print(f"\nimport, fresh process after numpy and numba, CPU best of {args.repeat}:")
    print(f"  scipy.signal              {sp:6.3f} s")
    print(f"  vsctl.velocity.filters    {vs:6.3f} s   (scipy.signal {sp / vs:.0f}× as much)")

    from scipy import signal

    from vsctl.logio.reader import read_log
    from vsctl.velocity import filters as F
    from vsctl.velocity.rig import butterworth

    log = read_log(args.log)
    fs = float(log.config.rates.control_hz)
    q = np.asarray(log.channel("/rig/encoder")["q"], dtype=np.float64)
    v = np.gradient(q, 1.0 / fs, axis=0)
    b, a = butterworth(2, 20.0, fs)
    sb, sa = signal.butter(2, 20.0, fs=fs)
    rows = [
        ("Butterworth design (2nd order, 20 Hz)", lambda: butterworth(2, 20.0, fs),
         lambda: signal.butter(2, 20.0, fs=fs),
         max(np.max(np.abs(b - sb)), np.max(np.abs(a - sa)))),
        (f"filtfilt of {v.shape[0]} × {v.shape[1]}", lambda: F.filtfilt(b, a, v),
         lambda: signal.filtfilt(b, a, v, axis=0),
         np.max(np.abs(F.filtfilt(b, a, v) - signal.filtfilt(b, a, v, axis=0)))),
        (f"Savitzky–Golay, 31 ticks, of {v.shape[0]} × {v.shape[1]}",
         lambda: F.savgol_filter(v, 31, 3),
         lambda: signal.savgol_filter(v, 31, 3, axis=0, mode="interp"),
         np.max(np.abs(F.savgol_filter(v, 31, 3)
                       - signal.savgol_filter(v, 31, 3, axis=0, mode="interp")))),
    ]
    print(f"\ncompute, in-process, CPU best of {args.repeat} (ms), and the largest difference:")
    for name, ours, theirs, diff in rows:
        o, t = best_of(ours, args.repeat), best_of(theirs, args.repeat)
        print(f"  {name:42s} vsctl {1e3 * o:8.3f}  scipy {1e3 * t:8.3f}  "
              f"({t / o:5.2f}×)  max |Δ| {diff:.1e}")

    print("\nwho imports scipy.signal today (fresh process, the command run in it):")
    with tempfile.TemporaryDirectory() as tmp:
        commands = {
            "report": ["report", str(args.log), "-o", f"{tmp}/r.pdf"],
            "check-sliding --no-predict": ["check-sliding", str(args.log), "--no-predict"],
            "velocity": ["velocity", str(args.log)],
        }
        for name, argv in commands.items():
            out = subprocess.run([sys.executable, "-c", _COMMAND, *argv], capture_output=True,
                                 text=True, env={**os.environ, "VSCTL_REPORT_JOBS": "1"})
            flags = out.stdout.split()[-4:] if out.stdout else ["?"] * 4
            print(f"  {name:28s} exit {flags[0]}  scipy.signal {flags[1]:5s}  "
                  f"optimize {flags[2]:5s}  stats {flags[3]}")
    print(f"load {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
