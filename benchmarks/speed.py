"""Every row of the speed issue's table (#19), measured now in one run, against its goal.

Whole commands run as subprocesses of the installed ``vsctl`` (so they include Python start-up,
imports and loading the compiled kernels from the JIT cache); the in-process rows time the
library calls. Each figure is the minimum of ``--repeat`` runs, wall time, with the CPU time
(user + system) in brackets: the machine is shared, and under load the wall time counts other
people's work (the load average is printed before and after). The goal column is the issue's;
"now/goal" above 1 means the goal is not met. The JIT's first-run cost is measured with an
empty cache directory.

    python benchmarks/speed.py [--repeat N] [--quick]   # --quick: no demo, no record rows
    python benchmarks/speed.py --writer                 # only the simulate and writer rows
    python benchmarks/speed.py --baseline REV           # and the fixed costs against REV
                                                        # (fixed_cost.py), in the same run
"""

from __future__ import annotations

import argparse
import io
import os
import platform
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from trees import with_bytecode

from vsctl.config import load_config
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.logio.writer import LogWriter, TrialMetadata
from vsctl.samples import TickBlock
from vsctl.sim.log_blocks import trial_blocks
from vsctl.sim.rig import BLOCK_TICKS, simulate

ROOT = Path(__file__).resolve().parent.parent
sys.path.append(str(ROOT))  # the suite's per-sample reference, tests/logio/per_message.py
EXE = shutil.which("vsctl", path=str(Path(sys.executable).parent)) or "vsctl"


CPU: dict[str, float] = {}  # the CPU time of the last measurement, s


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def best(fn: Callable[[], Any], repeat: int) -> float:
    """Minimum wall time of ``repeat`` calls; the minimum CPU time into CPU["last"]."""
    walls, cpus = [], []
    for _ in range(repeat):
        start, cpu0, child0 = time.perf_counter(), time.process_time(), _children_cpu()
        fn()
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu0 + _children_cpu() - child0)
    CPU["last"] = min(cpus)
    return min(walls)


def command(args: list[str], repeat: int, env: dict[str, str] | None = None) -> float:
    def run() -> None:
        subprocess.run([EXE, *args], check=True, capture_output=True,
                       env={**os.environ, **(env or {})})
    return best(run, repeat)


def cpu() -> str:
    return f"(cpu {CPU['last']:.2f})"


def row(what: str, now: str, goal: str, ratio: float | None) -> None:
    shown = f"{ratio:5.2f}" if ratio is not None else "    -"
    print(f"{what:<46} {now:<44} {goal:<24} {shown}", flush=True)


def load() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def simulate_rows(tmp: Path, repeat: int) -> Path:
    config = load_config()
    duration = config.trajectory.duration_s
    out = tmp / "sim.mcap"
    wall = command(["simulate", "-o", str(out), "--force", "-q"], repeat)
    row("vsctl simulate, 30 s paper trial, command", f"{wall:.2f} s {cpu()} {duration / wall:.0f}x",
        "<= 0.5 s", wall / 0.5)
    samples: list[Any] = []

    def loop_only() -> None:
        for _ in simulate(config):
            pass
    loop = best(loop_only, repeat)
    loop_cpu = CPU["last"]
    ticks = round(duration * config.rates.control_hz)
    blocks = -(-ticks // BLOCK_TICKS)
    row("simulate loop alone (compiled, sim.rig.simulate)",
        f"{loop:.3f} s (cpu {loop_cpu:.3f}), {1e6 * loop / ticks:.1f} us/tick "
        f"(cpu {1e6 * loop_cpu / ticks:.1f}), {duration / loop:.0f}x, {blocks} Python calls",
        "<= 3 us/tick (300x)", 1e6 * loop / ticks / 3.0)

    def to_samples() -> None:
        from tests.logio.per_message import trial_samples

        samples[:] = trial_samples(trial_blocks(config))
    wall = best(to_samples, repeat)
    row("the loop's samples (the blocks' samples: NamedTuples)", f"{wall:.2f} s {cpu()}, "
        f"{len(samples)} samples", "(writer's input)", None)
    meta = TrialMetadata("visual-servo", "sim", "bench", {}, started_at_ns=1)

    def write() -> None:
        w = LogWriter(io.BytesIO(), meta, topics=tuple(S.SCHEMAS))
        w.take(TickBlock.of(samples))
        w.finish()
    wall = best(write, repeat)
    row("writing the samples (LogWriter.take, one block)", f"{wall:.2f} s {cpu()}, "
        f"{len(samples)} messages",
        "<= 0.2 s", wall / 0.2)
    writer_parts(samples, repeat)
    samples.clear()
    bulk_rows(config, repeat, loop, loop_cpu)
    return out


def bulk_rows(config: Any, repeat: int, loop: float, loop_cpu: float) -> None:
    """The trial written from the loop's blocks (the one path) against the blocks' samples
    one by one packed as one block of samples, on the same 30 s trial, run in turn in this
    run; both write the same bytes (checked here)."""
    from vsctl.samples import pipe
    meta = TrialMetadata("visual-servo", "sim", "bench", {}, started_at_ns=1)
    files: dict[str, bytes] = {}

    def per_sample() -> None:
        buf = io.BytesIO()
        w = LogWriter(buf, meta, topics=tuple(S.SCHEMAS))
        from tests.logio.per_message import trial_samples

        w.take(TickBlock.of(trial_samples(trial_blocks(config))))
        w.finish()
        files["per sample"] = buf.getvalue()

    def from_blocks() -> None:
        buf = io.BytesIO()
        w = LogWriter(buf, meta, topics=tuple(S.SCHEMAS))
        pipe(trial_blocks(config), w)
        w.finish()
        files["bulk"] = buf.getvalue()
    walls: dict[str, list[float]] = {"per sample": [], "bulk": []}
    cpus: dict[str, list[float]] = {"per sample": [], "bulk": []}
    for _ in range(repeat):  # in turn, so that both see the same machine
        for name, fn in (("per sample", per_sample), ("bulk", from_blocks)):
            walls[name].append(best(fn, 1))
            cpus[name].append(CPU["last"])
    if files["per sample"] != files["bulk"]:
        raise RuntimeError("the bulk writer's file differs from the per-sample path's")
    ps, bulk = min(walls["per sample"]), min(walls["bulk"])
    ps_cpu, bulk_cpu = min(cpus["per sample"]), min(cpus["bulk"])
    row("simulate + write, per sample", f"{ps:.2f} s (cpu {ps_cpu:.2f}), "
        f"{len(files['bulk']) / 1e6:.1f} MB file", "(the reference)", None)
    row("simulate + write from the blocks (bulk)", f"{bulk:.2f} s (cpu {bulk_cpu:.2f}), same "
        f"bytes, {ps_cpu / bulk_cpu:.1f}x less cpu", "", None)
    row("writing the trial, bulk (minus the loop)",
        f"{bulk - loop:.2f} s (cpu {bulk_cpu - loop_cpu:.2f})", "<= 0.2 s", (bulk - loop) / 0.2)


def writer_parts(samples: list[Any], repeat: int) -> None:
    """Where the writer's time goes: the JSON objects alone, orjson alone, zstd alone."""
    import orjson
    import zstandard

    from vsctl.logio.writer import sample_message
    objs: list[Any] = []

    def build() -> None:
        objs[:] = [sample_message(s)[2] for s in samples]
    t_build = best(build, repeat)
    datas: list[bytes] = []

    def encode() -> None:
        datas[:] = [orjson.dumps(o) for o in objs]
    t_json = best(encode, repeat)
    raw = b"".join(datas)
    t_zstd = best(lambda: zstandard.ZstdCompressor(level=1).compress(raw), repeat)
    row("  writer parts: objects / orjson / zstd",
        f"{t_build:.2f} / {t_json:.2f} / {t_zstd:.2f} s, {len(raw) / 1e6:.0f} MB of JSON",
        "(the floor)", None)


def replay_rows(tmp: Path, log30: Path, repeat: int) -> None:
    from vsctl.replay import REPLAY_TOPICS, _inputs, _replayed, replay_config
    fw = ROOT / "firmware_logs" / "sim-circle-sosm-friction.mcap"
    wall = command(["replay", str(fw)], repeat)
    used = cpu()
    log = read_log(fw, topics=REPLAY_TOPICS)
    config = replay_config(log)
    inputs = _inputs(log)
    loop = best(lambda: _replayed(config, inputs), repeat)
    ticks = len(inputs.t)
    per_tick = 1e6 * loop / ticks
    row("open-loop replay, 30 s firmware log, command", f"{wall:.2f} s {used} {30 / wall:.0f}x",
        "<= 0.5 s", wall / 0.5)
    row("open-loop replay loop (compiled)",
        f"{per_tick:.2f} us/tick ({1e6 / per_tick / 1000:.0f}x)",
        "<= 3.3 us/tick (300x)", per_tick / 3.33)
    wall = command(["replay", str(fw), "--closed-loop", "-o", str(tmp / "cl.mcap"), "--force",
                    "-q"], repeat)
    row("closed-loop replay with output, 30 s log", f"{wall:.2f} s {cpu()} {30 / wall:.0f}x",
        ">= 60x (<= 0.5 s)", wall / 0.5)
    def read_columns() -> None:
        for channel in read_log(log30).channels.values():
            _ = channel.columns  # decoded lazily: every column, as an analysis pays
    wall = best(read_columns, repeat)
    used = cpu()
    n = sum(len(c) for c in read_log(log30).channels.values())
    row("reading a 30 s log into columns", f"{wall:.2f} s {used} {n / wall / 1e3:.0f} k msg/s",
        "<= 0.3 s", wall / 0.3)


def report_rows(tmp: Path, log30: Path, repeat: int) -> None:
    from vsctl.analysis.velocity import encoder_data
    from vsctl.velocity import offline
    other = ROOT / "firmware_logs" / "sim-circle-sosm.mcap"
    one = command(["report", str(log30), "-o", str(tmp / "r1.pdf"), "--force", "-q"], repeat)
    one_cpu = CPU["last"]
    two = command(["report", str(log30), str(other), "-o", str(tmp / "r2.pdf"), "--force",
                   "-q"], repeat)
    row("vsctl report, one 30 s trial / two",
        f"{one:.2f} / {two:.2f} s (cpu {one_cpu:.2f} / {CPU['last']:.2f})", "<= 2 s / 3 s",
        max(one / 2.0, two / 3.0))
    data = encoder_data(read_log(log30))
    params = offline.KalmanParams(quantum_rad=2 * np.pi / data.cpr)
    wall = best(lambda: offline.kalman_rts(data.q, data.fs, params), repeat)
    row("  kalman_rts of a 30 s log (compiled)", f"{1e3 * wall:.1f} ms", "(filterpy: ~1.7 s/11 s)",
        None)


def start_rows(repeat: int) -> None:
    top = command(["--help"], repeat)
    top_cpu = CPU["last"]
    info = command(["info", "--help"], repeat)
    row("vsctl --help / info --help",
        f"{top:.2f} / {info:.2f} s (cpu {top_cpu:.2f} / {CPU['last']:.2f})", "<= 0.3 s",
        top / 0.3)


def jit_rows(tmp: Path) -> None:
    cold = tmp / "cold-cache"
    wall_cold = command(["simulate", "-o", str(tmp / "c.mcap"), "--force", "-q"], 1,
                        {"NUMBA_CACHE_DIR": str(cold)})
    cpu_cold = CPU["last"]
    wall_warm = command(["simulate", "-o", str(tmp / "c.mcap"), "--force", "-q"], 1,
                        {"NUMBA_CACHE_DIR": str(cold)})
    row("JIT first run: simulate, empty cache / cached",
        f"{wall_cold:.2f} / {wall_warm:.2f} s (cpu {cpu_cold:.2f} / {CPU['last']:.2f})",
        "(compile cost, once)", None)


def demo_row(tmp: Path) -> None:
    wall = command(["demo", "-O", str(tmp / "demo"), "-q"], 1)
    row("vsctl demo", f"{wall:.1f} s {cpu()}", "<= 15 s", wall / 15.0)


def record_row(tmp: Path) -> None:
    daemon = subprocess.Popen([EXE, "rig", "serve", "--sim", "--port", "0", "--speed", "max"],
                              stderr=subprocess.PIPE, text=True)
    try:
        assert daemon.stderr is not None
        found = re.search(r"127\.0\.0\.1:(\d+)", daemon.stderr.readline())
        if found is None:
            raise RuntimeError("rig serve did not print its address")
        start = time.perf_counter()
        subprocess.run([EXE, "record", "--rig", f"127.0.0.1:{found.group(1)}", "-o",
                        str(tmp / "rec.mcap"), "--duration", "10", "-q"], check=True,
                       capture_output=True)
        via_daemon = 10.0 / (time.perf_counter() - start)
    finally:
        daemon.send_signal(signal.SIGTERM)
        daemon.wait(10)
    wall = command(["record", "-o", str(tmp / "rec2.mcap"), "--duration", "10", "--speed", "max",
                    "--force", "-q"], 1)
    row("record --speed max via rig serve --sim / in-process",
        f"{via_daemon:.1f}x / {10.0 / wall:.1f}x real time", ">= 50x", 50.0 / via_daemon)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="skip the demo and record rows")
    ap.add_argument("--writer", action="store_true", help="only the simulate and writer rows")
    ap.add_argument("--baseline", metavar="REV",
                    help="also every command's fixed cost against git revision REV")
    args = ap.parse_args()
    with_bytecode()  # the commands start as an install starts them: from bytecode
    print(f"machine: {os.cpu_count()} cores, {platform.python_implementation()} "
          f"{platform.python_version()}, load average {load()} (1, 5, 15 min)")
    print(f"{'what':<46} {'now':<44} {'goal':<24} now/goal")
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        if not args.writer:
            start_rows(args.repeat)
        log30 = simulate_rows(tmp, args.repeat)
        if not args.writer:
            jit_rows(tmp)
            replay_rows(tmp, log30, args.repeat)
            report_rows(tmp, log30, args.repeat)
            if args.baseline:
                from fixed_cost import measure
                measure(log30, args.baseline, args.repeat)
        if not (args.quick or args.writer):
            record_row(tmp)
            demo_row(tmp)
    print(f"load average at the end {load()}")


if __name__ == "__main__":
    main()
