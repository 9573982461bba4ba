"""The live view: a real WebSocket client receives what the log file gets, tick for tick."""

from __future__ import annotations

import asyncio
import struct
import threading
from pathlib import Path
from typing import Any

import orjson
import pytest

pytest.importorskip("foxglove", reason="the live view is the optional extra vsctl[live]")
websockets = pytest.importorskip("websockets")

from vsctl.config import load_config  # noqa: E402
from vsctl.errors import ConfigError  # noqa: E402
from vsctl.live.server import LiveView, parse_address  # noqa: E402
from vsctl.logio import read_log  # noqa: E402
from vsctl.logio import schemas as S  # noqa: E402
from vsctl.sim.trial import SIM_TOPICS, simulate_to_file  # noqa: E402

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


async def _watch(url: str, start: threading.Event, done: threading.Event
                 ) -> tuple[dict[int, dict[str, Any]], list[tuple[int, int, bytes]]]:
    """Connect, take the advertised channels, subscribe to all, then collect messages until
    the trial is over (``done``) and the stream has gone quiet."""
    channels: dict[int, dict[str, Any]] = {}
    got: list[tuple[int, int, bytes]] = []
    async with websockets.connect(url, subprotocols=SUBPROTOCOLS, max_size=None) as ws:
        while len(channels) < len(SIM_TOPICS):
            msg = orjson.loads(await asyncio.wait_for(ws.recv(), 10))
            if msg.get("op") == "advertise":
                channels.update({c["id"]: c for c in msg["channels"]})
        await ws.send(orjson.dumps({"op": "subscribe", "subscriptions": [
            {"id": cid, "channelId": cid} for cid in channels]}).decode())
        await asyncio.sleep(0.3)  # the subscription reaches the server before data flows
        start.set()
        while True:
            try:
                frame = await asyncio.wait_for(ws.recv(), 1.0)
            except TimeoutError:
                if done.is_set():
                    break
                continue
            if isinstance(frame, bytes) and frame[0] == 0x01:
                sub, log_time = struct.unpack_from("<IQ", frame, 1)
                got.append((sub, log_time, frame[13:]))
    return channels, got


def test_a_live_client_receives_the_messages_the_file_gets(tmp_path: Path):
    config = load_config(overrides=["trajectory.pd_init_s=0.3"])
    out = tmp_path / "live.mcap"
    start, done = threading.Event(), threading.Event()
    with LiveView("127.0.0.1:0", SIM_TOPICS) as view:
        def trial() -> None:
            start.wait(30)
            try:
                simulate_to_file(config, out, duration_s=0.6, live=view, speed=1.0)
            finally:
                done.set()

        runner = threading.Thread(target=trial)
        runner.start()
        channels, got = asyncio.run(_watch(view.url, start, done))
        runner.join()
    topics = {c["topic"]: c for c in channels.values()}
    assert set(topics) == set(SIM_TOPICS)
    # the log's own schemas, under the same names
    for topic, c in topics.items():
        assert c["encoding"] == "json" and c["schemaEncoding"] == "jsonschema"
        assert c["schemaName"] == S.SCHEMAS[topic][0]
        assert orjson.loads(c["schema"]) == S.SCHEMAS[topic][1]
    log = read_log(out)
    by_topic: dict[str, list[tuple[int, Any]]] = {t: [] for t in SIM_TOPICS}
    for sub, log_time, payload in got:
        by_topic[channels[sub]["topic"]].append((log_time, orjson.loads(payload)))
    for topic in (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_CAMERA, S.TOPIC_STATE):
        ch = log.channel(topic)
        assert len(by_topic[topic]) == len(ch), topic  # nothing dropped at real-time pace
        live_times = [t for t, _ in by_topic[topic]]
        assert live_times == [int(t) for t in ch.log_time], topic
        assert [m for _, m in by_topic[topic]] == list(ch.messages), topic


def test_only_loopback_addresses_are_served():
    assert parse_address("8765") == ("127.0.0.1", 8765)
    assert parse_address("localhost:9000") == ("127.0.0.1", 9000)
    assert parse_address("[::1]:9000") == ("::1", 9000)
    for bad in ("0.0.0.0:8765", "192.168.1.5:8765", "example.org:1", "x", "127.0.0.1:70000"):
        with pytest.raises(ConfigError):
            parse_address(bad)


def test_the_shipped_layout_is_the_reference_rigs_and_shows_the_papers_figures():
    from vsctl.live.layout import LIMITS_TOPIC, build_layout, shipped_layout_text

    shipped = orjson.loads(shipped_layout_text())
    assert shipped == build_layout(load_config())  # regenerate: vsctl layout -o FILE
    text = shipped_layout_text()
    for path in ("/rig/camera.xs[0]", "/controller/state.xsd[1]", "/vsctl/pixel_error.norm",
                 "/rig/encoder.q[0]", "/rig/torque.tau[1]", f"{LIMITS_TOPIC}.upper[0]",
                 "/controller/state.sq_hat[0]", "/controller/state.s_sdelta[1]"):
        assert path in text, path
    assert "[7.16, 3.82]" in text  # the reference rig's torque limits


def test_vsctl_layout_writes_the_file_and_bakes_in_another_rigs_limits(tmp_path, capsys):
    from tests.helpers import run

    out = tmp_path / "layout.json"
    code, _, _ = run(["layout", "-o", str(out)], capsys)
    assert code == 0 and orjson.loads(out.read_text()) == orjson.loads(
        __import__("vsctl.live.layout", fromlist=["x"]).shipped_layout_text())
    code, _, err = run(["layout", "-o", str(out)], capsys)
    assert code == 2 and "exists" in err
    code, out_text, _ = run(["layout", "--set", "robot.tau_max=[5.0, 2.5]", "-o", "-"], capsys)
    assert code == 0 and "[5.0, 2.5]" in out_text
