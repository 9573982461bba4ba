"""``vsctl velocity`` on simulated and rig-style logs."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import orjson
import pandas as pd
import pytest
from scipy import signal

from tests.helpers import run
from vsctl.analysis.velocity import compare
from vsctl.logio import read_log
from vsctl.logio.writer import TrialMetadata, write_trial
from vsctl.samples import EncoderSample, TickBlock, TorqueSample

RIG_CONFIG = {"rates": {"control_hz": 1000.0, "camera_hz": 30.0}, "encoder": {"cpr": 8192},
              "velocity_filter": {"order": 2, "cutoff_hz": 20.0}}


def rig_style_log(path: Path, n: int = 3000, nan_at: int | None = None,
                  encoder: bool = True) -> Path:
    """A log as a real rig's firmware writes it: no controller state, no truth, source rig;
    qd computed by the firmware contract from PID-style position ramps."""
    t = np.arange(n) / 1000
    true = np.column_stack([0.3 * np.sin(1.3 * t) + 0.05 * t, -0.2 * np.cos(0.7 * t)])
    counts = np.floor(true * 8192 / (2 * np.pi)).astype(np.int64)
    q = counts * 2 * np.pi / 8192
    v = np.vstack([np.zeros((1, 2)), np.diff(q, axis=0) * 1000.0])
    qd = signal.lfilter(*signal.butter(2, 20.0, fs=1000.0), v, axis=0)  # the firmware's filter
    if nan_at is not None:
        qd[nan_at, 0] = float("nan")

    def samples():  # type: ignore[no-untyped-def]
        for k in range(n):
            if encoder:
                yield EncoderSample(k, float(t[k]), (int(counts[k, 0]), int(counts[k, 1])),
                                    (float(q[k, 0]), float(q[k, 1])),
                                    (float(qd[k, 0]), float(qd[k, 1])))
            yield TorqueSample(k, float(t[k]), (0.1, 0.0), (0.1, 0.0), (100, 0))

    write_trial(path, [TickBlock.of(samples())], TrialMetadata("pd-hold", "rig", "lab", RIG_CONFIG))
    return path


def test_rig_method_reproduces_logged_qd_of_a_simulated_log(short_log, capsys):
    code, out, _ = run(["velocity", str(short_log), "--method", "rig", "--json"], capsys)
    assert code == 0
    assert max(orjson.loads(out)["max_abs_vs_logged_qd"]) < 1e-9


def test_rig_method_reproduces_logged_qd_of_a_rig_log(tmp_path, capsys):
    log = rig_style_log(tmp_path / "rig.mcap")
    code, out, _ = run(["velocity", str(log), "--method", "rig", "--json"], capsys)
    assert code == 0
    assert max(orjson.loads(out)["max_abs_vs_logged_qd"]) < 1e-9


def test_offline_estimators_beat_the_rig_threefold_without_lag(paper_log):
    c = compare(read_log(paper_log))
    assert c.reference == "truth"
    scores = {s.method: s for s in c.scores}
    rig_rms = np.hypot(*scores["rig"].rms_vs_reference)
    assert all(10 < lag < 14 for lag in scores["rig"].lag_ms)  # the Butterworth's ~12 ms
    for m in ("zero-phase", "kalman", "savgol"):
        assert np.hypot(*scores[m].rms_vs_reference) * 3 <= rig_rms, m
        assert all(abs(lag) <= 2.0 for lag in scores[m].lag_ms), m


def test_csv_has_the_columns_with_units_at_full_precision(short_log, tmp_path, capsys):
    out = tmp_path / "v.csv"
    code, _, _ = run(["velocity", str(short_log), "--method", "savgol", "-o", str(out)], capsys)
    assert code == 0
    table = pd.read_csv(out)
    assert list(table.columns) == ["tick", "t [s]", "qd_1 [rad/s]", "qd_2 [rad/s]"]
    from vsctl.analysis.velocity import Estimators, encoder_data
    data = encoder_data(read_log(short_log))
    assert np.array_equal(table[["qd_1 [rad/s]", "qd_2 [rad/s]"]].to_numpy(),
                          Estimators(data).velocity("savgol"))
    code, _, err = run(["velocity", str(short_log), "-o", str(out)], capsys)
    assert code == 2 and "pass --force" in err


def test_compare_without_truth_uses_the_best_method(tmp_path, capsys):
    log = rig_style_log(tmp_path / "rig.mcap")
    code, out, _ = run(["velocity", str(log), "--compare", "--json"], capsys)
    assert code == 0
    doc = orjson.loads(out)["compare"]
    assert doc["reference"] == "kalman"
    assert doc["methods"]["kalman"]["lag_ms"] is None
    assert 10 < doc["methods"]["rig"]["lag_ms"][0] < 14


@pytest.mark.parametrize("kind, message", [
    ("no-encoder", "has no /rig/encoder channel"),
    ("nan", "field 'qd' of message 500"),  # the reader refuses a null where a number belongs
    ("short", "too short"),
])
def test_bad_logs_get_one_line(tmp_path, capsys, kind, message):
    path = tmp_path / f"{kind}.mcap"
    if kind == "no-encoder":
        rig_style_log(path, n=100, encoder=False)
    elif kind == "nan":
        rig_style_log(path, n=1000, nan_at=500)
    else:
        rig_style_log(path, n=5)
    code, _, err = run(["velocity", str(path), "--method", "zero-phase"], capsys)
    assert code == 2
    assert message in err and err.count("\n") == 1


def test_the_settings_chosen_from_the_log_are_in_the_output(tmp_path, capsys):
    from vsctl.analysis.velocity import encoder_data
    from vsctl.velocity import settings as vs

    log = rig_style_log(tmp_path / "rig.mcap")
    code, out, _ = run(["velocity", str(log), "--json"], capsys)
    assert code == 0
    s = orjson.loads(out)["settings"]
    data = encoder_data(read_log(log))
    ml = vs.ml_accel_psd(data.counts, vs.encoder_quantum(data.counts, 8192), 1000.0)
    assert s["settings"] == "log"
    assert s["accel_psd_maximum_likelihood"] == {"value": list(ml.value), "how": ml.how}
    assert s["accel_psd"]["value"] == pytest.approx([x / 3 for x in ml.value], rel=1e-15)
    assert s["accel_psd"]["how"].startswith("a third of the maximum-likelihood q_c")
    assert s["quantum"]["rad"] == 2 * np.pi / 8192
    code, out, _ = run(["velocity", str(log)], capsys)
    assert "accel_psd:" in out and "maximum likelihood" in out


@pytest.mark.parametrize("args, name, value, how", [
    (["--accel-psd", "0.3"], "accel_psd", 0.3, "given (--accel-psd)"),
    (["--settings", "fixed"], "accel_psd", 0.02, "fixed default"),
    (["--method", "zero-phase", "--cutoff-hz", "12"], "cutoff_hz", 12.0, "given (--cutoff-hz)"),
    (["--method", "savgol", "--settings", "fixed", "--window-s", "0.05"], "window_s", 0.05,
     "given (--window-s)"),
])
def test_explicit_settings_override_the_log(tmp_path, capsys, args, name, value, how):
    log = rig_style_log(tmp_path / "rig.mcap", n=1500)
    code, out, _ = run(["velocity", str(log), "--json", *args], capsys)
    assert code == 0
    s = orjson.loads(out)["settings"][name]
    assert s["value"] == [value, value] and s["how"].startswith(how)


def test_compare_reports_each_methods_settings(short_log, capsys):
    code, out, _ = run(["velocity", str(short_log), "--compare", "--json"], capsys)
    assert code == 0
    methods = orjson.loads(out)["compare"]["methods"]
    assert methods["zero-phase"]["settings"]["cutoff_hz"]["how"].startswith("matched")
    assert methods["savgol"]["settings"]["window_s"]["how"].startswith("matched")
    assert methods["rig"]["settings"]["filter"]["cutoff_hz"] == 20.0


def test_a_joint_that_never_moves_has_its_process_noise_not_determined(tmp_path, capsys):
    log = rig_style_log(tmp_path / "rig.mcap", n=40)  # joint 2 stays on one count
    code, out, _ = run(["velocity", str(log), "--json"], capsys)
    assert code == 0
    s = orjson.loads(out)["settings"]
    assert "joint 2 at the search bound" in s["accel_psd_maximum_likelihood"]["how"]
    assert "not determined" in s["accel_psd"]["how"]


def test_a_velocity_summary_without_a_table_does_not_import_pandas(short_log):
    """pandas (about half a second to import) is needed only to write the CSV."""
    code = ("import sys; from vsctl.cli.main import main\n"
            "try:\n    main(['velocity', sys.argv[1]])\nexcept SystemExit:\n    pass\n"
            "print('pandas' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code, str(short_log)], capture_output=True,
                          text=True, timeout=300, check=True)
    assert done.stdout.split()[-1] == "False", done.stdout
