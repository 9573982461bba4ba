"""vsctl-rig/2 conformance: one suite, run against both daemons (``vsctl rig serve --sim`` and
the C ``vsctl-rigd --sim-hal``), as docs/rig-protocol.md states the protocol: authentication,
ownership, the watchdog, a slow reader, hostile frames, and the ``configure`` contract
(docs/rig-trial.schema.json and the rules between keys) refused identically.

Each daemon serves its module's tests with a token, a 2 s idle timeout and 8 connections. CI
runs the ``rigd`` half again against the AddressSanitizer build (``-k rigd``, VSCTL_RIGD)."""

from __future__ import annotations

import contextlib
import copy
import socket
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Protocol

import orjson
import pytest

from tests.rigd.conftest import rigd, rigd_binary  # noqa: F401 - rigd_binary is a fixture
from tests.riglink.rigtools import (
    RawClient,
    check_connections_beyond_the_cap_are_refused,
    check_the_watchdog_ends_the_trial,
    daemon,
    trial_spec,
)
from vsctl.riglink import protocol as P
from vsctl.riglink.client import RigClient

TOKEN = b"correct horse battery staple"
WATCHDOG_SLACK_S = 1.5  # the daemon's reaction to a silent owner under load, either daemon


class Rig(Protocol):
    port: int

    @property
    def log(self) -> str: ...


@pytest.fixture(scope="module")
def token_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rig-token") / "token"
    path.write_bytes(TOKEN + b"\n")
    return path


@pytest.fixture(scope="module", params=["python", "rigd"])
def rig(request: pytest.FixtureRequest, token_file: Path) -> Iterator[Rig]:
    options = ("--token-file", str(token_file), "--idle-timeout", "2", "--max-connections", "8")
    if request.param == "python":
        with daemon(*options) as d:
            yield d
    else:
        with rigd(request.getfixturevalue("rigd_binary"), *options) as c:
            yield c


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


def status(port: int) -> dict[str, Any]:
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


# --- the handshake ------------------------------------------------------------------------

def test_the_handshake_refuses_a_wrong_token_and_another_version(rig: Rig):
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


def test_vsctls_rig_client_and_the_daemon_prove_the_token_to_each_other(rig: Rig):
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


@pytest.mark.parametrize("hello", [[1], "hello", {"cmd": "hello", "version": "2"},
                                   {"cmd": "status"}])
def test_a_malformed_hello_gets_an_error_reply_and_the_door(rig: Rig, hello: object):
    client = RawClient(rig.port, hello=False)
    try:
        client.framer.send(P.frame(P.KIND_CONTROL, orjson.dumps(hello)))
        reply = client.next_control()
        assert reply["ok"] is False
        assert closed(client)
    finally:
        client.close()
    assert "Traceback" not in rig.log


# --- hostile frames and requests ----------------------------------------------------------

def test_hostile_frames_close_their_connection_and_the_trial_runs_on(rig: Rig):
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
        # after the handshake garbage JSON gets an error reply and the connection goes on;
        # a takeover without the secret is refused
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
    [1, 2], "configure", 5, None,
    {"cmd": "dance"},
    {"cmd": ["status"]},
    {"cmd": "resume", "trial_id": "x", "from": {"1": "abc"}},
    {"cmd": "resume", "trial_id": "x", "from": [1]},
    {"cmd": "configure"},
    {"cmd": "configure", "trial": [1]},
    {"cmd": "configure", "trial": {"rig_config": [1], "watchdog_s": "soon"}},
    {"cmd": "configure", "trial": {"watchdog_s": 60}},
    {"cmd": "configure", "trial": {"watchdog_s": 1, "rig_config": {"rates": {}}}},
])
def test_a_malformed_request_gets_an_error_reply_and_the_connection_goes_on(
        rig: Rig, request_: object):
    client = authed(rig.port)
    try:
        client.framer.send(P.frame(P.KIND_CONTROL, orjson.dumps(request_)))
        reply = client.next_control()
        assert reply["type"] == "reply" and reply["ok"] is False
        assert reply["error"]["type"] in ("bad-request", "invalid-trial", "unknown-trial"), reply
        assert client.request({"cmd": "status"})["ok"] is True
    finally:
        client.close()
    assert "Traceback" not in rig.log


# --- the configure contract ---------------------------------------------------------------

def _set(dotted: str, value: object) -> Callable[[dict[str, Any]], None]:
    def apply(spec: dict[str, Any]) -> None:
        *path, name = dotted.split(".")
        node = spec
        for part in path:
            node = node[part]
        node[name] = value
    return apply


DEEP = "nested 400 deep"  # replaced by [[[...0...]]] in the request's text (orjson's own
# writer stops at 254 levels)


def _request_text(msg: dict[str, Any]) -> bytes:
    return orjson.dumps(msg).replace(orjson.dumps(DEEP), b"[" * 400 + b"0" + b"]" * 400)


# every case a campaign found one daemon accepting and the other refusing, and their kin
REFUSED = {
    "unknown key in rig_config": _set("rig_config.zzz", 1),
    "400-deep array under an unknown key": _set("rig_config.zzz", DEEP),
    "unknown key in a section": _set("rig_config.robot.zzz", 1),
    "unknown key in the trial": _set("zzz", 1),
    "experiment null": _set("experiment", None),
    "experiment a number": _set("experiment", 5),
    "experiment unknown": _set("experiment", "dance"),
    "robot.lc zero": _set("rig_config.robot.lc", [0, 0]),
    "robot.lc beyond the link": _set("rig_config.robot.lc", [5.0, 5.0]),
    "robot.inertia zero": _set("rig_config.robot.inertia", [0, 0]),
    "robot.q_min [0,0]: start pose below": _set("rig_config.robot.q_min", [0, 0]),
    "robot.q_max [0,0]: start pose above": _set("rig_config.robot.q_max", [0, 0]),
    "robot.q_max [-1,-1]: start pose above": _set("rig_config.robot.q_max", [-1, -1]),
    "robot.q_min above q_max": _set("rig_config.robot.q_min", [3.0, 3.0]),
    "trajectory.radius zero": _set("rig_config.trajectory.radius", 0),
    "trajectory beyond reach": _set("rig_config.trajectory.radius", 5.0),
    "trajectory.pd_init_s past the trial": _set("rig_config.trajectory.pd_init_s", 1e3),
    "controller.gamma zero": _set("rig_config.controller.gamma", [0]),
    "controller.gamma bare zero": _set("rig_config.controller.gamma", 0),
    "controller.gamma_f zero": _set("rig_config.controller.gamma_f", [0]),
    "controller.gamma_v zero": _set("rig_config.controller.gamma_v", [0]),
    "controller.gamma_v three values": _set("rig_config.controller.gamma_v", [1, 1, 1]),
    "controller.kappa_s zero": _set("rig_config.controller.kappa_s", [0, 0]),
    "controller.pd_kp zero": _set("rig_config.controller.pd_kp", [0, 0]),
    "sim.cogging_cycles zero": _set("rig_config.sim.cogging_cycles", [0, 0]),
    "sim.seed beyond 32 bits": _set("rig_config.sim.seed", 2**40),
    "camera.width fractional": _set("rig_config.camera.width", 1.5),
    "robot.m one value": _set("rig_config.robot.m", [1.0]),
    "robot.m a string": _set("rig_config.robot.m", ["1", "2"]),
    "sim.q0 outside the limits": _set("rig_config.sim.q0", [-3.0, 0.0]),
    "pd_hold pose outside the limits": _set("rig_config.experiments.pd_hold.pose", [0, 3]),
    "friction.fs below fc": _set("rig_config.friction.fs", [1e-4, 1e-4]),
    "duration_s a string": _set("duration_s", "10"),
    "duration_s true": _set("duration_s", True),
    "duration_s null": _set("duration_s", None),
    "duration_s zero": _set("duration_s", 0),
    "duration_s a day": _set("duration_s", 86400),
    "watchdog_s true": _set("watchdog_s", True),
    "watchdog_s too long": _set("watchdog_s", 60),
    "rig_config missing": lambda spec: spec.pop("rig_config"),
    "a section missing": lambda spec: spec["rig_config"].pop("camera"),
    "a key missing": lambda spec: spec["rig_config"]["robot"].pop("inertia"),
}


def _configure(port: int, spec: dict[str, Any]) -> dict[str, Any]:
    client = authed(port)
    try:
        client.framer.send(P.frame(P.KIND_CONTROL, _request_text(
            {"cmd": "configure", "trial": spec, "id": 0})))
        reply = client.next_control()
        assert reply["type"] == "reply" and reply["id"] == 0, reply
        assert client.request({"cmd": "status"})["ok"] is True  # the connection goes on
        return reply
    finally:
        client.close()


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_both_daemons_refuse_a_trial_the_contract_does_not_allow(rig: Rig, case: str):
    spec = trial_spec(1.0, 2.0)
    REFUSED[case](spec)
    reply = _configure(rig.port, spec)
    assert reply["ok"] is False, (case, reply)
    assert reply["error"]["type"] == "invalid-trial", reply
    assert "Traceback" not in rig.log


@pytest.mark.parametrize("case", ["as sent", "robot.q_min [-1,-1]", "gamma one bare value",
                                  "duration_s an integer", "no duration_s", "no experiment",
                                  "sim.seed an integral float"])
def test_both_daemons_accept_a_trial_within_the_contract(rig: Rig, case: str):
    spec = trial_spec(1.0, 2.0)
    change = {"as sent": lambda s: None,
              "robot.q_min [-1,-1]": _set("rig_config.robot.q_min", [-1, -1]),
              "gamma one bare value": _set("rig_config.controller.gamma", 2.0),
              "duration_s an integer": _set("duration_s", 2),
              "no duration_s": lambda s: s.pop("duration_s"),
              "no experiment": lambda s: s.pop("experiment"),
              "sim.seed an integral float": _set("rig_config.sim.seed", 0.0)}[case]
    change(spec)
    reply = _configure(rig.port, copy.deepcopy(spec))
    assert reply["ok"] is True, reply
    want = round(spec.get("duration_s", spec["rig_config"]["trajectory"]["duration_s"]) * 1000)
    assert reply["ticks"] == want


# --- the rig's limit stops ----------------------------------------------------------------

@pytest.mark.parametrize("limit", ["angle", "speed"])
def test_both_daemons_stop_the_trial_at_a_joint_limit_with_zero_torque(rig: Rig, limit: str):
    """Joint 2 starts at 1.0 rad, passes 0.1 rad/s in the PD initialisation's first 0.1 s and
    rises through 1.2 rad on the circle at 2.6 s: a speed limit of 0.1 rad/s, or an upper limit
    of 1.2 rad, must end the trial there (torque zeroed, reason "joint-limit", the stop's event
    saying which limit and where)."""
    spec = trial_spec(3.0, 5.0)
    robot = spec["rig_config"]["robot"]
    if limit == "angle":
        robot["q_max"] = [3.0, 1.2]
    else:
        robot["qd_max"] = [3.0, 0.1]
    owner = authed(rig.port)
    try:
        assert owner.request({"cmd": "configure", "trial": spec})["ok"]
        assert owner.request({"cmd": "arm"})["ok"] and owner.request({"cmd": "start"})["ok"]
        finished = owner.read_until_finished(30, heartbeat_s=0.25)
        after = status(rig.port)
    finally:
        finish(rig.port, owner)
    assert finished["reason"] == "joint-limit", finished
    assert after["torque"] == [0.0, 0.0]
    stops = [e for e in owner.events if e["code"] == "joint-limit"]
    assert len(stops) == 1, owner.events
    stop = stops[0]
    assert stop["level"] == "error" and "torque zeroed" in stop["text"]
    assert 0.0 < owner.rig_time < 3.0  # it ended early
    if limit == "angle":
        assert "speed" not in stop["text"] and stop["data"]["q"][1] > 1.2
    else:
        assert "joint speed limit" in stop["text"]
        assert stop["data"]["qd_max"] == [3.0, 0.1]
        assert abs(stop["data"]["qd"][1]) > 0.1 and abs(stop["data"]["qd"][0]) <= 3.0
        assert stop["data"]["q"][1] < 1.2  # long before the angle limit


@pytest.mark.parametrize("experiment", ["friction-sweep", "presliding", "pd-hold"])
def test_both_daemons_refuse_a_move_faster_than_the_speed_limit(rig: Rig, experiment: str):
    """A joint-space experiment's first move from the start to its pose peaks at
    2·|span|/move_s: past robot.qd_max it is refused before the trial, with the same words
    on both daemons, naming the move time that would do."""
    spec = trial_spec(1.0, 2.0)
    spec["experiment"] = experiment
    spec["rig_config"]["experiments"]["move_s"] = 0.3
    spec["rig_config"]["robot"]["qd_max"] = [3.0, 2.0]
    spec["rig_config"]["experiments"]["pd_hold"]["pose"] = [0.0, 0.0]  # as the sweep's
    reply = _configure(rig.port, spec)
    assert reply["ok"] is False and reply["error"]["type"] == "invalid-trial", reply
    assert reply["error"]["message"] == (  # the measured start: 0.999 rad, quantised
        "experiments.move_s = 0.3 s: joint 2's move of 0.999 rad would reach 6.66 rad/s, above "
        "robot.qd_max = 2 rad/s (the rig's speed stop would end the trial); lengthen "
        "experiments.move_s to at least 1.00 s")
    spec["rig_config"]["experiments"]["move_s"] = 1.0
    assert _configure(rig.port, spec)["ok"] is True


# --- ownership ----------------------------------------------------------------------------

def test_a_trial_belongs_to_the_connection_that_configured_it(rig: Rig):
    owner = authed(rig.port)
    other = authed(rig.port)
    try:
        conf = owner.request({"cmd": "configure", "trial": trial_spec(1.0, 2.0)})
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


def test_a_running_trial_is_resumed_only_with_its_secret(rig: Rig):
    owner = authed(rig.port)
    thief = authed(rig.port)
    try:
        conf = owner.start_trial(duration_s=20, watchdog_s=2.0)
        trial_id = conf["trial_id"]
        for attempt in ({}, {"secret": "0" * 32}, {"secret": 7}):
            reply = thief.request({"cmd": "resume", "trial_id": trial_id,
                                   "from": {"1": 0}, **attempt})
            assert reply["ok"] is False and reply["error"]["type"] == "not-owner", reply
        assert thief.request({"cmd": "stop"})["error"]["type"] == "not-owner"
        assert thief.seqs == {}  # nothing was streamed to it
        n = len(owner.seqs.get(P.STREAM_ENCODER, []))
        owner.request({"cmd": "heartbeat"})
        time.sleep(0.3)
        owner.request({"cmd": "heartbeat"})
        assert len(owner.seqs[P.STREAM_ENCODER]) > n  # still streaming to the owner
        heir = authed(rig.port)  # with the secret a new connection takes the trial over
        reply = heir.request({"cmd": "resume", "trial_id": trial_id, "secret": conf["secret"],
                              "from": {"1": 0, "2": 0, "3": 0, "4": 0, "5": 0, "6": 0}})
        assert reply["ok"] is True and reply["resent"] > 0
        assert heir.request({"cmd": "stop"})["ok"] is True
        assert heir.read_until_finished(10)["reason"] == "stopped"
        heir.close()
    finally:
        thief.close()
        finish(rig.port, owner)


# --- the watchdog, slow readers, connection limits -----------------------------------------

def test_the_watchdog_ends_the_trial_with_zero_torque_when_heartbeats_stop(rig: Rig):
    owner = authed(rig.port)
    check_the_watchdog_ends_the_trial(owner, lambda: status(rig.port),
                                      lambda: finish(rig.port, owner),
                                      slack_s=WATCHDOG_SLACK_S)


def test_a_client_that_stops_reading_neither_freezes_the_rig_nor_its_watchdog(rig: Rig):
    owner = authed(rig.port, rcvbuf=4096)
    try:
        owner.start_trial(duration_s=20, watchdog_s=1.0)
        started = time.monotonic()
        times = []
        while time.monotonic() - started < 6:  # the owner reads and sends nothing
            now = status(rig.port)  # another connection: it does not feed the watchdog
            times.append((time.monotonic() - started, now["rig_time"]))
            if now["state"] == "finished":
                break
            time.sleep(0.1)
        after = status(rig.port)
    finally:
        owner.close()
    assert after["state"] == "finished" and after["reason"] == "watchdog", times
    assert after["torque"] == [0.0, 0.0]
    # seen finished within watchdog_s, plus what the daemon's own stalls may add (at most
    # watchdog_s) and the polling
    assert times[-1][0] < 1.0 + 1.0 + 1.0, times
    assert after["rig_time"] > 0.6, times  # the control loop went on while the client stalled


def test_a_slow_reader_gets_every_sample_from_the_buffer(rig: Rig):
    """A client that reads nothing for 3 s (but heartbeats) costs the rig nothing: the trial
    runs at its pace and every sample waits in the resume buffer."""
    owner = authed(rig.port, rcvbuf=4096)
    try:
        conf = owner.start_trial(duration_s=1.5, watchdog_s=2.0)
        for _ in range(12):
            owner.send({"cmd": "heartbeat"})
            time.sleep(0.25)
        assert status(rig.port)["state"] == "finished"
        finished = owner.read_until_finished(30, heartbeat_s=0.25)
    finally:
        finish(rig.port, owner)
    assert finished["reason"] == "complete" and finished["dropped"] == 0
    for stream, total in finished["next_seq"].items():
        assert owner.seqs.get(int(stream), []) == list(range(total)), stream
    assert finished["next_seq"][str(P.STREAM_ENCODER)] == conf["ticks"] == 1500


def test_connections_beyond_the_cap_are_refused_and_idle_ones_closed(rig: Rig):
    check_connections_beyond_the_cap_are_refused(rig.port, cap=8)
    idle = authed(rig.port)
    started = time.monotonic()
    assert closed(idle)
    assert 1.9 <= time.monotonic() - started < 8  # --idle-timeout 2, plus load
