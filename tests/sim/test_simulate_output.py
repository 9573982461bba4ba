"""``vsctl simulate`` never fails and keeps its output: a trial whose tracking error cannot be
measured (the target never in the image) is written, complete, and its tracking is "not
determined" — the command succeeds, as its log is the faithful record of what ran."""

from __future__ import annotations

from pathlib import Path

import orjson

from tests.helpers import run
from vsctl.logio import read_log


def test_a_trial_without_a_valid_frame_is_kept_and_its_tracking_not_determined(
        tmp_path: Path, capsys):
    out = tmp_path / "w1.mcap"
    code, stdout, err = run(["simulate", "--duration", "2.5", "--set", "camera.width=1",
                             "-o", str(out)], capsys)
    assert code == 0, err
    assert read_log(out).complete
    assert stdout.splitlines()[-1] == ("tracking: not determined (no valid camera frame after "
                                       "the PD initialisation; no tracking error can be "
                                       "measured)")
    code, stdout, err = run(["simulate", "--duration", "2.5", "--set", "camera.width=1",
                             "-o", str(out), "--force", "--json"], capsys)
    summary = orjson.loads(stdout)
    assert code == 0 and summary["tracking"] is None
    assert summary["tracking_not_determined"].startswith("no valid camera frame")
