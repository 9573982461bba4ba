"""The C daemon speaks vsctl-rig/2 as docs/rig-protocol.md says: authentication, ownership,
the watchdog, a slow reader, and hostile frames that close their own connection while the
trial runs on. One daemon (with a token, a 2 s idle timeout, 8 connections) serves the module."""

from __future__ import annotations

import contextlib
import socket
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import orjson
import pytest

from tests.rigd.conftest import Rigd, rigd
from tests.riglink.rigtools import (
    RawClient,
    check_connections_beyond_the_cap_are_refused,
    check_the_watchdog_ends_the_trial,
)
from vsctl.riglink import protocol as P
from vsctl.riglink.client import RigClient

TOKEN = b"correct horse battery staple"


@pytest.fixture(scope="module")
def token_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rigd-token") / "token"
    path.write_bytes(TOKEN + b"\n")
    return path


@pytest.fixture(scope="module")
def rig(rigd_binary: Path, token_file: Path) -> Iterator[Rigd]:
    with rigd(rigd_binary, "--token-file", str(token_file), "--idle-timeout", "2",
              "--max-connections", "8") as d:
        yield d


def authed(port: int, token: bytes = TOKEN, rcvbuf: int | None = None) -> RawClient:
    """A raw session that has passed the HMAC handshake and checked the daemon's proof."""
    client = RawClient(port, rcvbuf=rcvbuf, hello=False)
    assert client.hello["auth"] == "hmac-sha256" and len(client.hello["nonce"]) == 32
    cnonce = P.new_nonce()
    reply = client.request({"cmd": "hello", "version": P.VERSION, "nonce": cnonce,
                            "proof": P.auth_proof(token, client.hello["nonce"], cnonce,
                                                  "client")})
    assert reply["ok"], reply
    want = P.auth_proof(token, client.hello["nonce"], cnonce, "server")
    assert P.proofs_match(reply["proof"], want)
    return client


def status(port: int) -> dict[str, object]:
    client = authed(port)
    try:
        return client.request({"cmd": "status"})
    finally:
        client.close()


def finish(port: int, client: RawClient) -> None:
    """End whatever trial ``client`` owns (a failed test must not leave one running)."""
    with contextlib.suppress(Exception):
        client.request({"cmd": "stop"})
    client.close()
    deadline = time.monotonic() + 10
    while status(port)["state"] == "running" and time.monotonic() < deadline:
        time.sleep(0.05)


def closed(client: RawClient) -> bool:
    try:
        client.next_control(timeout_s=5)
    except P.ConnectionLost:
        return True
    return False


def test_the_handshake_refuses_a_wrong_token_and_another_version(rig: Rigd):
    wrong = RawClient(rig.port, hello=False)
    cnonce = P.new_nonce()
    reply = wrong.request({"cmd": "hello", "version": P.VERSION, "nonce": cnonce,
                           "proof": P.auth_proof(b"guess", wrong.hello["nonce"], cnonce,
                                                 "client")})
    assert reply["ok"] is False and reply["error"]["type"] == "auth-failed"
    assert "proof" not in reply
    assert closed(wrong)
    old = RawClient(rig.port, hello=False)
    reply = old.request({"cmd": "hello", "version": 1})
    assert reply["error"]["type"] == "unsupported-version"
    assert closed(old)


def test_vsctls_rig_client_and_the_daemon_prove_the_token_to_each_other(rig: Rigd):
    """The handshake `vsctl record --token-file` does (vsctl.riglink.client): it checks the
    daemon's proof, and a wrong token is refused with one clear error."""
    client = RigClient("127.0.0.1", rig.port, TOKEN, on_data=lambda *a: None,
                       on_control=lambda m: None)
    try:
        assert client.request({"cmd": "status"})["ok"]
    finally:
        client.close()
    with pytest.raises(P.ProtocolError, match="authentication failed"):
        RigClient("127.0.0.1", rig.port, b"not the token", on_data=lambda *a: None,
                  on_control=lambda m: None)


def test_hostile_frames_close_their_connection_and_the_trial_runs_on(rig: Rigd):
    owner = authed(rig.port)
    try:
        conf = owner.start_trial(duration_s=2.0, watchdog_s=10.0)  # no heartbeats meanwhile
        # a length beyond the client limit: refused from the header, nothing buffered
        big = RawClient(rig.port, hello=False)
        big.framer.send((1 << 20).to_bytes(4, "big") + bytes([P.KIND_CONTROL]))
        reply = big.next_control()
        assert reply["ok"] is False and "frame length" in reply["error"]["message"]
        assert closed(big)
        # a zero length
        zero = authed(rig.port)
        zero.framer.send((0).to_bytes(4, "big") + bytes([P.KIND_CONTROL]))
        assert zero.next_control()["error"]["type"] == "bad-request"
        assert closed(zero)
        # garbage instead of the hello
        garbage = RawClient(rig.port, hello=False)
        garbage.framer.send(P.frame(P.KIND_CONTROL, b"\xff{not json"))
        assert garbage.next_control()["error"]["type"] == "bad-request"
        assert closed(garbage)
        # a wrong proof
        liar = RawClient(rig.port, hello=False)
        reply = liar.request({"cmd": "hello", "version": P.VERSION, "nonce": P.new_nonce(),
                              "proof": "0" * 64})
        assert reply["error"]["type"] == "auth-failed"
        assert closed(liar)
        # after the handshake garbage JSON gets an error reply and the connection goes on
        # (docs/rig-protocol.md); a takeover without the secret is refused
        rude = authed(rig.port)
        rude.framer.send(P.frame(P.KIND_CONTROL, b"[1, 2"))
        assert rude.next_control()["error"]["type"] == "bad-request"
        rude.framer.send(P.frame(P.KIND_BINARY, b"\x01\x00\x00\x00\x00"))
        assert rude.next_control()["error"]["type"] == "bad-request"
        assert rude.request({"cmd": "stop"})["error"]["type"] == "not-owner"
        assert rude.request({"cmd": "resume", "trial_id": conf["trial_id"],
                             "secret": "0" * 32, "from": {}})["error"]["type"] == "not-owner"
        rude.close()
        # a frame begun and abandoned
        cut = socket.create_connection(("127.0.0.1", rig.port))
        cut.sendall((100).to_bytes(4, "big") + b"\x01{")
        cut.close()
        finished = owner.read_until_finished(30, heartbeat_s=0.25)
    finally:
        finish(rig.port, owner)
    assert finished["reason"] == "complete", rig.log
    assert finished["dropped"] == 0
    for stream, n in ((P.STREAM_ENCODER, 2000), (P.STREAM_TORQUE, 2000),
                      (P.STREAM_STATE, 2000), (P.STREAM_TRUTH, 2000)):
        assert owner.seqs[stream] == list(range(n)), stream
        assert finished["next_seq"][str(stream)] == n
    assert owner.seqs[P.STREAM_CAMERA] == list(range(finished["next_seq"]["3"]))


@pytest.mark.parametrize("request_", [
    {"cmd": "dance"},
    {"cmd": "resume", "trial_id": "x", "from": {"1": "abc"}},
    {"cmd": "configure", "trial": {"rig_config": [1], "watchdog_s": "soon"}},
    {"cmd": "configure", "trial": {"watchdog_s": 60}},
    {"cmd": "configure", "trial": {"watchdog_s": 1, "rig_config": {"rates": {}}}},
    {"cmd": ["status"]},
])
def test_a_malformed_request_gets_an_error_reply_and_the_connection_goes_on(
        rig: Rigd, request_: object):
    client = authed(rig.port)
    try:
        client.framer.send(P.frame(P.KIND_CONTROL, orjson.dumps(request_)))
        reply = client.next_control()
        assert reply["type"] == "reply" and reply["ok"] is False
        assert reply["error"]["type"] in ("bad-request", "invalid-trial", "unknown-trial")
        assert client.request({"cmd": "status"})["ok"] is True
    finally:
        client.close()


def test_a_trial_belongs_to_the_connection_that_configured_it(rig: Rigd):
    owner = authed(rig.port)
    other = authed(rig.port)
    try:
        conf = owner.request({"cmd": "configure", "trial": {
            **_spec(1.0, 2.0)}})
        assert conf["ok"] and len(conf["secret"]) == 32
        assert other.request({"cmd": "arm"})["error"]["type"] == "not-owner"
        assert other.request({"cmd": "status"})["state"] == "configured"
        # with the secret the other connection takes the trial over
        assert other.request({"cmd": "arm", "secret": conf["secret"]})["ok"]
        assert owner.request({"cmd": "start"})["error"]["type"] == "not-owner"
        assert other.request({"cmd": "stop"})["ok"]
        after = other.request({"cmd": "status"})
        assert after["state"] == "finished" and after["reason"] == "stopped"
    finally:
        owner.close()
        other.close()


def _spec(duration_s: float, watchdog_s: float) -> dict[str, object]:
    from tests.riglink.rigtools import trial_spec

    return {"trial": trial_spec(duration_s, watchdog_s)}["trial"]  # type: ignore[return-value]


def test_the_watchdog_ends_the_trial_with_zero_torque_when_heartbeats_stop(rig: Rigd):
    owner = authed(rig.port)
    check_the_watchdog_ends_the_trial(owner, lambda: status(rig.port),
                                      lambda: finish(rig.port, owner), slack_s=1.5)


def test_a_slow_reader_gets_every_sample_from_the_buffer(rig: Rigd):
    """A client that reads nothing for 3 s (but heartbeats) costs the rig nothing: the trial
    runs at its pace and every sample waits in the resume buffer."""
    owner = authed(rig.port, rcvbuf=4096)
    try:
        owner.start_trial(duration_s=1.5, watchdog_s=2.0)
        for _ in range(12):
            owner.send({"cmd": "heartbeat"})
            time.sleep(0.25)
        assert status(rig.port)["state"] == "finished"
        finished = owner.read_until_finished(30, heartbeat_s=0.25)
    finally:
        finish(rig.port, owner)
    assert finished["reason"] == "complete" and finished["dropped"] == 0
    assert owner.seqs[P.STREAM_ENCODER] == list(range(1500))


def test_connections_beyond_the_cap_are_refused_and_idle_ones_closed(rig: Rigd):
    check_connections_beyond_the_cap_are_refused(rig.port, cap=8)
    idle = authed(rig.port)
    started = time.monotonic()
    assert closed(idle)
    assert 1.9 <= time.monotonic() - started < 6  # --idle-timeout 2, plus load


def test_without_a_token_the_daemon_serves_loopback_only(rigd_binary: Path):
    done = subprocess.run([str(rigd_binary), "--sim-hal", "--host", "0.0.0.0", "--port", "0"],
                          capture_output=True, text=True, timeout=10)
    assert done.returncode == 2
    assert "non-loopback address needs a token" in done.stderr


def test_a_client_too_slow_for_the_buffer_loses_the_oldest_samples_counted_never_a_tick(
        rigd_binary: Path):
    """With a 0.3 s resume buffer and a client that reads nothing for 3.5 s, the 3 s trial
    still ends on time and complete; the client gets the newest samples and the count of the
    rest (what it could not hold: 1 MiB in the daemon's send buffer, the kernel's 256 KiB)."""
    with rigd(rigd_binary, "--buffer-s", "0.3") as small:
        client = RawClient(small.port, rcvbuf=4096)
        watcher = RawClient(small.port)
        try:
            client.start_trial(duration_s=3.0, watchdog_s=2.0)
            started = time.monotonic()
            ended_after = None
            for _ in range(14):  # the client heartbeats but reads nothing; another watches
                client.send({"cmd": "heartbeat"})
                time.sleep(0.25)
                if ended_after is None and watcher.request({"cmd": "status"})["state"] \
                        == "finished":
                    ended_after = time.monotonic() - started
            after = watcher.request({"cmd": "status"})
            finished = client.read_until_finished(30, heartbeat_s=0.25)
        finally:
            client.close()
            watcher.close()
    assert after["state"] == "finished" and after["reason"] == "complete"
    assert ended_after is not None and ended_after < 3.0 + 1.5  # on time, not held up
    assert finished["reason"] == "complete" and finished["next_seq"]["1"] == 3000
    encoder = client.seqs[P.STREAM_ENCODER]
    assert encoder[-1] == 2999 and len(encoder) < 3000  # the newest arrived, the oldest lost
    assert encoder == sorted(set(encoder))
    received = sum(len(v) for v in client.seqs.values())
    produced = sum(finished["next_seq"].values())
    assert finished["dropped"] == produced - received > 0
