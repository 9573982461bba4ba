"""The simulated rig daemon over loopback TCP, driven by a raw protocol client.

One daemon (real-time pace) serves the whole module, one trial after another."""

from __future__ import annotations

import time
from collections.abc import Iterator

import orjson
import pytest

from tests.riglink.rigtools import (
    Daemon,
    RawClient,
    check_connections_beyond_the_cap_are_refused,
    check_the_watchdog_ends_the_trial,
    daemon,
    rig_status,
)
from vsctl.riglink import protocol as P


@pytest.fixture(scope="module")
def rig() -> Iterator[Daemon]:
    with daemon("--speed", "1", "--idle-timeout", "2", "--max-connections", "8") as d:
        yield d


def finish(port: int, client: RawClient) -> None:
    """End whatever trial ``client`` owns (a failed test must not leave one running)."""
    client.request({"cmd": "stop"})
    client.close()
    deadline = time.monotonic() + 10
    while rig_status(port)["state"] == "running" and time.monotonic() < deadline:
        time.sleep(0.05)


def test_the_watchdog_ends_the_trial_with_zero_torque_when_heartbeats_stop(rig: Daemon):
    owner = RawClient(rig.port)
    check_the_watchdog_ends_the_trial(owner, lambda: rig_status(rig.port),
                                      lambda: finish(rig.port, owner), slack_s=0.75)


def test_a_client_that_stops_reading_neither_freezes_the_rig_nor_its_watchdog(rig: Daemon):
    owner = RawClient(rig.port, rcvbuf=4096)
    try:
        owner.start_trial(duration_s=20, watchdog_s=1.0)
        started = time.monotonic()
        times = []
        while time.monotonic() - started < 6:  # the owner reads and sends nothing
            status = rig_status(rig.port)  # another connection: it does not feed the watchdog
            times.append((time.monotonic() - started, status["rig_time"]))
            if status["state"] == "finished":
                break
            time.sleep(0.1)
        status = rig_status(rig.port)
    finally:
        owner.close()
    assert status["state"] == "finished" and status["reason"] == "watchdog", times
    assert status["torque"] == [0.0, 0.0]
    # seen finished within watchdog_s, plus what the daemon's own stalls may add (at most
    # watchdog_s) and the polling
    assert times[-1][0] < 1.0 + 1.0 + 1.0, times
    # the control loop went on in real time while the client's buffer was full
    assert status["rig_time"] > 0.6, times


def test_a_slow_reader_gets_every_sample_from_the_buffer(rig: Daemon):
    owner = RawClient(rig.port, rcvbuf=8192)
    try:
        conf = owner.start_trial(duration_s=3, watchdog_s=1.0)
        started = time.monotonic()
        while time.monotonic() - started < 2.0:  # heartbeats, but reads nothing for 2 s
            owner.send({"cmd": "heartbeat"})
            time.sleep(0.2)
        meanwhile = rig_status(rig.port)
        finished = owner.read_until_finished(30, heartbeat_s=0.2)
    finally:
        finish(rig.port, owner)
    assert meanwhile["state"] == "running" and meanwhile["rig_time"] > 1.0
    assert finished["reason"] == "complete"
    for stream, total in finished["next_seq"].items():
        assert owner.seqs.get(int(stream), []) == list(range(total)), stream
    assert finished["next_seq"][str(P.STREAM_ENCODER)] == conf["ticks"] == 3000


def test_a_trial_belongs_to_the_connection_that_configured_it(rig: Daemon):
    owner = RawClient(rig.port)
    thief = RawClient(rig.port)
    try:
        conf = owner.start_trial(duration_s=20, watchdog_s=2.0)
        assert len(conf["secret"]) == 32
        trial_id = rig_status(rig.port)["trial_id"]
        for attempt in ({}, {"secret": "0" * 32}, {"secret": 7}):
            reply = thief.request({"cmd": "resume", "trial_id": trial_id,
                                   "from": {"1": 0}, **attempt})
            assert reply["ok"] is False and reply["error"]["type"] == "not-owner", reply
        reply = thief.request({"cmd": "stop"})
        assert reply["ok"] is False and reply["error"]["type"] == "not-owner"
        assert thief.seqs == {}  # nothing was streamed to it
        n = len(owner.seqs.get(P.STREAM_ENCODER, []))
        owner.request({"cmd": "heartbeat"})
        time.sleep(0.3)
        owner.request({"cmd": "heartbeat"})
        assert len(owner.seqs[P.STREAM_ENCODER]) > n  # still streaming to the owner
        # with the secret, a new connection takes the trial over (the recorder's resume)
        heir = RawClient(rig.port)
        reply = heir.request({"cmd": "resume", "trial_id": trial_id, "secret": conf["secret"],
                              "from": {"1": 0, "2": 0, "3": 0, "4": 0, "5": 0, "6": 0}})
        assert reply["ok"] is True and reply["resent"] > 0
        assert heir.request({"cmd": "stop"})["ok"] is True
        assert heir.read_until_finished(10)["reason"] == "stopped"
        heir.close()
    finally:
        thief.close()
        owner.close()


@pytest.mark.parametrize("request_", [
    [1, 2], "configure", 5, None,
    {"cmd": "resume", "trial_id": "x", "from": {"1": "abc"}},
    {"cmd": "resume", "trial_id": "x", "from": [1]},
    {"cmd": "configure", "trial": {"rig_config": [1], "watchdog_s": "soon"}},
    {"cmd": "configure", "trial": {"watchdog_s": 60}},
    {"cmd": ["status"]},
])
def test_a_malformed_request_gets_an_error_reply_not_a_traceback(rig: Daemon,
                                                                  request_: object):
    client = RawClient(rig.port)
    try:
        client.framer.send(P.frame(P.KIND_CONTROL, orjson.dumps(request_)))
        reply = client.next_control()
        assert reply["type"] == "reply" and reply["ok"] is False
        assert reply["error"]["type"] in ("bad-request", "invalid-trial", "unknown-trial",
                                          "wrong-state"), reply
        assert client.request({"cmd": "status"})["ok"] is True  # the connection goes on
    finally:
        client.close()
    time.sleep(0.1)
    assert "Traceback" not in rig.log


@pytest.mark.parametrize("hello", [[1], "hello", {"cmd": "hello", "version": "2"}])
def test_a_malformed_hello_gets_an_error_reply_and_the_door(rig: Daemon, hello: object):
    client = RawClient(rig.port, hello=False)
    try:
        client.framer.send(P.frame(P.KIND_CONTROL, orjson.dumps(hello)))
        reply = client.next_control()
        assert reply["ok"] is False
        with pytest.raises(P.ConnectionLost):
            client.next_control()
    finally:
        client.close()
    assert "Traceback" not in rig.log


def test_an_idle_connection_is_closed_after_the_handshake(rig: Daemon):
    client = RawClient(rig.port)
    started = time.monotonic()
    try:
        with pytest.raises(P.ConnectionLost):
            client.next_control(timeout_s=10)
    finally:
        client.close()
    assert 2.0 <= time.monotonic() - started < 8


def test_connections_beyond_the_cap_are_refused_and_big_frames_dropped(rig: Daemon):
    check_connections_beyond_the_cap_are_refused(rig.port, cap=8)
    client = RawClient(rig.port)
    try:
        # a 1 MiB request is refused from its header: nothing of it is buffered
        client.framer.send((1 << 20).to_bytes(4, "big") + bytes([P.KIND_CONTROL]))
        reply = client.next_control()
        assert reply["ok"] is False and "frame length" in reply["error"]["message"]
        with pytest.raises(P.ConnectionLost):
            client.next_control()
    finally:
        client.close()
    assert rig_status(rig.port)["state"] in ("idle", "finished")
