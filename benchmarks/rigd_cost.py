"""The C rig side (rigd/): what the real-time side costs, and how well replay reproduces it.

1. ``rigd-bench``: ns per publish call of each stream (10^6 calls, best of 5), the same with a
   reader thread copying the newest entries meanwhile; µs per reference-firmware tick on the
   simulated HAL; the tick jitter of the paced 1 kHz simulated-HAL loop (wake-up lateness
   against each absolute deadline), at normal priority and, where allowed, SCHED_FIFO.
2. A visual-servo trial recorded by ``vsctl record --rig`` from ``vsctl-rigd --sim-hal`` (the
   shipped configuration; ``--trial-s``, default 30 s, the paper's trial) and ``vsctl replay``
   of it open loop: max |Δτ| per joint (sent and demanded) and the first diverging tick.

3. With ``--friction``: the whole friction sweep (205 s) and the pre-sliding ramps (21.5 s)
   recorded from the C rig, and ``vsctl identify-friction`` of both: the C plant's LuGre
   parameters as vsctl identifies them, against the configuration's (the truth).

Usage: python benchmarks/rigd_cost.py [--trial-s 30] [--jitter-s 5] [--friction]
Needs the build dependencies of docs/rig-side.md (apt-get install -y libcjson-dev libssl-dev).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from vsctl.config import load_config
from vsctl.config.load import config_to_table

ROOT = Path(__file__).resolve().parents[1]
RIGD = ROOT / "rigd"
# the vsctl program as the console script runs it (an earlier tree: its main)
PROGRAM = "from vsctl.cli import main as m; getattr(m, \"program\", m.main)()"
VSCTL = [sys.executable, "-c", PROGRAM]


def bench(config_json: Path, jitter_s: float) -> None:
    binary = str(RIGD / "build" / "rigd-bench")
    subprocess.run([binary, str(config_json), "--seconds", str(jitter_s)], check=True)
    if os.geteuid() == 0:
        out = subprocess.run([binary, str(config_json), "--seconds", str(jitter_s),
                              "--rt-priority", "50"], check=True, capture_output=True,
                             text=True).stdout
        print(*[line for line in out.splitlines() if line.startswith("tick jitter")], sep="\n")


def cpu_s(pid: int) -> float:
    """User + system CPU time of a process so far, s (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def record(out: Path, *args: str) -> float:
    """One trial from a fresh ``vsctl-rigd --sim-hal``, recorded by ``vsctl record --rig``;
    the daemon's CPU time over it (protocol thread and trial thread), s."""
    daemon = subprocess.Popen([str(RIGD / "build" / "vsctl-rigd"), "--sim-hal", "--port", "0"],
                              stderr=subprocess.PIPE, text=True)
    try:
        assert daemon.stderr is not None
        match = re.search(r"127\.0\.0\.1:(\d+)", daemon.stderr.readline())
        assert match is not None
        subprocess.run([*VSCTL, "record", "--rig", f"127.0.0.1:{match.group(1)}", "-o",
                        str(out), "-q", *args], check=True)
        return cpu_s(daemon.pid)
    finally:
        daemon.send_signal(signal.SIGTERM)
        daemon.wait(30)


def friction(tmp: Path) -> None:
    sweep, ramps = tmp / "sweep.mcap", tmp / "presliding.mcap"
    record(sweep, "--experiment", "friction-sweep")
    record(ramps, "--experiment", "presliding")
    done = subprocess.run([*VSCTL, "identify-friction", str(sweep), str(ramps), "-q"],
                          capture_output=True, text=True)
    truth = load_config().friction
    print("identify-friction of the C rig's sweep and pre-sliding ramps (truth: "
          + "; ".join(f"joint {j + 1} Fc {truth.fc[j]}, Fs {truth.fs[j]}, vs {truth.vs[j]}, "
                      f"σ2 {truth.sigma2[j]}, σ0 {truth.sigma0[j]}" for j in range(2)) + "):")
    print("\n".join(line for line in done.stdout.splitlines()
                    if "rejected plateau" not in line))


def replay_figures(tmp: Path, trial_s: float) -> None:
    out = tmp / "c-rig.mcap"
    used = record(out, "--duration", str(trial_s))
    print(f"vsctl-rigd used {used:.2f} s of CPU for the {trial_s:g} s trial (trial thread and "
          f"protocol thread): {100 * used / trial_s:.1f} % of a core")
    done = subprocess.run([*VSCTL, "replay", str(out), "--json", "-q"], capture_output=True,
                          text=True)
    r = json.loads(done.stdout)
    print(f"replay of a {trial_s:g} s C-firmware trial ({r['ticks']} ticks): max |Δτ| "
          f"{r['tau_max_abs_error'][0]:.3g}, {r['tau_max_abs_error'][1]:.3g} N·m (sent), "
          f"{r['tau_demand_max_abs_error'][0]:.3g}, {r['tau_demand_max_abs_error'][1]:.3g} N·m "
          f"(demand); first tick beyond {r['tolerance']:g} N·m: {r['first_divergence_tick']}")
    info = subprocess.run([*VSCTL, "info", str(out), "--json"], capture_output=True, text=True)
    tracking = json.loads(info.stdout).get("tracking") or {}
    if tracking:
        print("tracking of the C rig: " + ", ".join(
            f"{k} {v:.3g}" for k, v in tracking.items() if isinstance(v, float)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trial-s", type=float, default=30.0)
    ap.add_argument("--jitter-s", type=float, default=5.0)
    ap.add_argument("--friction", action="store_true", help="also the friction experiments")
    args = ap.parse_args()
    subprocess.run(["make", "-s", "-C", str(RIGD)], check=True)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        config_json = tmp / "rig.json"
        config_json.write_text(json.dumps(config_to_table(load_config())))
        print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        bench(config_json, args.jitter_s)
        replay_figures(tmp, args.trial_s)
        if args.friction:
            friction(tmp)


if __name__ == "__main__":
    main()
