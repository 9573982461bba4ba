"""The trial runner: its own thread, a ring of the last buffer_s seconds, cursors per client."""

from __future__ import annotations

import numpy as np

from vsctl.config import load_config
from vsctl.control.trial import make_controller
from vsctl.riglink import protocol as P
from vsctl.riglink.runner import TrialRun


def frames(data: bytes) -> list[tuple[int, int]]:
    """(stream, seq) of every frame in ``data``."""
    out, pos = [], 0
    while pos < len(data):
        length, kind = int.from_bytes(data[pos:pos + 4], "big"), data[pos + 4]
        stream, seq, _, _, _ = P.decode_record(kind, data[pos + 5:pos + 4 + length])
        out.append((stream, seq))
        pos += 4 + length
    return out


def run_trial_of(duration_s: float, buffer_s: float) -> TrialRun:
    config = load_config(overrides=["trajectory.pd_init_s=0.5"])
    run = TrialRun("t", make_controller(config, "visual-servo"), config, duration_s, 0.5,
                   speed="max", buffer_s=buffer_s, notify=lambda: None, log=lambda s: None)
    return run


def test_a_client_too_far_behind_loses_the_oldest_samples_counted_and_the_rest_in_order():
    run = run_trial_of(1.5, buffer_s=0.2)
    late, _ = run.cursor_from({})
    run.start()
    run.join(300)  # nobody reads: the rig does not wait for this client
    assert run.state == "finished" and run.finished_reason == "complete"
    got = frames(run.take(late, 1 << 30))
    assert late.dropped > 0 and run.dropped == late.dropped
    assert late.dropped + len(got) == sum(run.seq.values())
    encoder = [seq for stream, seq in got if stream == P.STREAM_ENCODER]
    assert encoder[-1] == run.seq[P.STREAM_ENCODER] - 1
    assert np.array_equal(np.diff(encoder), np.ones(len(encoder) - 1))
    assert len(encoder) >= 200  # at least buffer_s of ticks kept
    assert run.at_end(late) and run.torque == (0.0, 0.0)


def test_a_resume_cursor_sends_only_what_the_client_lacks():
    run = run_trial_of(0.5, buffer_s=10.0)
    run.start()
    run.join(300)
    cursor, resent = run.cursor_from({P.STREAM_ENCODER: 300, P.STREAM_TORQUE: 500})
    got = frames(run.take(cursor, 1 << 30))
    assert resent == len(got)
    assert [s for s, q in got if s == P.STREAM_ENCODER and q < 300] == []
    assert [q for s, q in got if s == P.STREAM_ENCODER] == list(range(300, 500))
    assert [q for s, q in got if s == P.STREAM_TORQUE] == []
    assert [q for s, q in got if s == P.STREAM_TRUTH] == list(range(500))


def test_an_end_request_ends_the_trial_at_once_with_zero_torque():
    run = run_trial_of(30.0, buffer_s=10.0)
    run.start()
    run.request_end("watchdog")
    run.join(300)
    assert run.state == "finished" and run.finished_reason == "watchdog"
    assert run.torque == (0.0, 0.0)
    assert run.seq[P.STREAM_ENCODER] < 30000


def test_what_an_ended_trial_computed_but_did_not_send_leaves_no_gap_in_the_sequences():
    """The end comes in the middle of a block (from the runner's own notify, after 1.5 s of
    rig time were published): the rest of the block is not sent and its sequence numbers
    are not used."""
    config = load_config(overrides=["trajectory.pd_init_s=0.5"])

    def notify() -> None:
        if run.rig_time >= 1.5:
            run.request_end("stopped")

    logged: list[str] = []
    run = TrialRun("t", make_controller(config, "visual-servo"), config, 30.0, 0.5,
                   speed="max", buffer_s=60.0, notify=notify, log=logged.append)
    cursor, _ = run.cursor_from({})
    run.start()
    run.join(300)
    got = frames(run.take(cursor, 1 << 30))
    assert run.finished_reason == "stopped" and run.at_end(cursor)
    for stream in P.STREAM_NAMES:
        assert [q for s, q in got if s == stream] == list(range(run.seq[stream]))
    assert 1500 <= run.seq[P.STREAM_ENCODER] < 1600
    assert any("computed samples not sent" in line for line in logged)
