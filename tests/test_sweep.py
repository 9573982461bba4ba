"""``vsctl sweep`` and ``vsctl batch`` on Dask: local cluster, a real scheduler and workers."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from tests.helpers import run
from vsctl.errors import ConfigError
from vsctl.sweep.spec import load_spec

VSCTL = [sys.executable, "-c", "from vsctl.cli.main import program; program()"]
DASK = str(Path(sys.executable).parent / "dask")
FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "sweep-small.toml"


def spec_file(tmp: Path, body: str) -> Path:
    path = tmp / "spec.toml"
    path.write_text(body)
    return path


def test_a_local_sweep_writes_every_case_and_resumes(tmp_path, capsys):
    out = tmp_path / "results.csv"
    plot = tmp_path / "plot.png"
    code, text, err = run(["sweep", str(FIXTURE), "-o", str(out), "--workers", "2", "--plot",
                           str(plot)], capsys)
    assert code == 0, err
    table = pd.read_csv(out)
    assert len(table) == 4 and table["case_id"].is_unique
    assert table["error"].isna().all()
    assert {"rms_px", "max_abs_tau_1", "controller.kd_1", "estimates.alpha"} <= set(table)
    assert plot.exists() and f"plot: {plot}" in text
    assert "best 4 by rms_px" in text
    assert "4 cases run in " in text and "sweep: 4 cases in " in err  # the same words
    code, text, err = run(["sweep", str(FIXTURE), "-o", str(out), "--resume"], capsys)
    assert code == 0 and "0 cases run" in text and "4 already done" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plot.png", "results.csv"]
    code, _, err = run(["sweep", str(FIXTURE), "-o", str(out)], capsys)
    assert code == 2 and "--resume" in err


def test_a_failing_case_is_recorded_does_not_stop_the_sweep_and_exits_1(tmp_path, capsys):
    spec = spec_file(tmp_path, """
[sweep]
duration_s = 1.5
metrics = ["rms_px"]
[grid]
"trajectory.pd_init_s" = [0.5, 1.49]
"sim.plant_substeps" = [2]
""")
    out = tmp_path / "r.csv"
    code, text, err = run(["sweep", str(spec), "-o", str(out), "--workers", "1"], capsys)
    assert code == 1, err
    assert "1 failed" in text and not list(tmp_path.glob("*.png"))  # no plot unless asked
    table = pd.read_csv(out)
    assert len(table) == 2
    errors = table["error"]
    assert errors.isna().sum() == 1
    assert "no valid camera frame after the PD initialisation" in errors.dropna().iloc[0]


@pytest.mark.parametrize("body, message", [
    ("[sweep]\nbogus = 1\n[grid]\n\"controller.kd\" = [[1, 1]]\n", "sweep.bogus: unknown key"),
    ("[grid]\n\"controller.kd\" = []\n", "an empty grid"),
    ("[sweep]\nmetrics = [\"rms_px\"]\n", "an empty grid"),
    ("[grid]\n\"controller.kdd\" = [[1, 1]]\n", "config key controller.kdd: unknown key"),
])
def test_bad_specs_are_one_line(tmp_path, body, message):
    with pytest.raises(ConfigError, match=message):
        load_spec(spec_file(tmp_path, body))


def test_an_unreachable_scheduler_is_one_line(tmp_path, capsys):
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()
    start = time.monotonic()
    code, _, err = run(["sweep", str(FIXTURE), "-o", str(tmp_path / "r.csv"), "--scheduler",
                        f"tcp://127.0.0.1:{port}"], capsys)
    assert code == 2 and "cannot reach the Dask scheduler" in err
    assert err.count("\n") == 1 and time.monotonic() - start < 30


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _worker(address: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen([DASK, "worker", address, "--nthreads", "1", "--no-nanny",
                             "--host", "127.0.0.1"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def test_a_real_scheduler_survives_a_killed_worker(tmp_path):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port",
                                  str(port), "--no-dashboard"], stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL, start_new_session=True)
    workers = [_worker(address)]
    spec = spec_file(tmp_path, """
[sweep]
duration_s = 2.0
metrics = ["rms_px"]
samples = 4
[grid]
"trajectory.pd_init_s" = [0.5, 0.6]
[random]
"sim.seed" = {integers = [0, 100000]}
""")
    out = tmp_path / "r.csv"
    try:
        time.sleep(2.0)
        sweep = subprocess.Popen([*VSCTL, "sweep", str(spec), "-o", str(out), "--scheduler",
                                  address], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if out.exists() and len(pd.read_csv(out)) >= 2:
                break
            time.sleep(0.1)
        os.killpg(workers[0].pid, signal.SIGKILL)  # mid-sweep
        workers.append(_worker(address))
        _stdout, stderr = sweep.communicate(timeout=180)
        assert sweep.returncode == 0, stderr.decode()
        table = pd.read_csv(out)
        assert len(table) == 8 and table["case_id"].is_unique
        assert table["error"].isna().all()
        assert table["worker_pid"].nunique() == 2
    finally:
        for proc in (*workers, scheduler):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)


def test_batch_runs_an_analysis_over_many_logs(short_log, paper_log, tmp_path, capsys):
    out = tmp_path / "batch.csv"
    code, _text, err = run(["batch", "replay", str(short_log), str(paper_log), "-o", str(out),
                           "--workers", "2"], capsys)
    assert code == 0, err
    table = pd.read_csv(out)
    assert len(table) == 2 and (table["tau_max_abs_error_1"] <= 1e-6).all()
    code, _, err = run(["batch", "info", str(tmp_path / "nope.mcap"), "-o",
                        str(tmp_path / "b2.csv")], capsys)
    assert code == 2 and "no such file" in err
