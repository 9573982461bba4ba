"""A trial's channels served live over the Foxglove WebSocket protocol (docs/live.md).

The Foxglove SDK's server (the extra ``vsctl[live]``) runs in a context of its own; each channel
carries the log's JSON Schema (:mod:`vsctl.logio.schemas`), each message the log's JSON at its
log time. The SDK cannot authenticate clients: loopback addresses only.
"""

from __future__ import annotations

import ipaddress
import time
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

from vsctl.errors import ConfigError, VsctlError
from vsctl.logio import schemas as S
from vsctl.logio.bulk_kernels import HEAD

if TYPE_CHECKING:
    from vsctl.logio.bulk import Packed

NS = 1_000_000_000


def parse_address(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` → (host, port); HOST defaults to 127.0.0.1 and must be loopback."""
    host, _, port_text = text.rpartition(":")  # no colon: all of it is the port
    host = host.strip("[]") or "127.0.0.1"
    try:
        port = int(port_text)
    except ValueError:
        raise ConfigError(f"--live {text}: expected [HOST:]PORT, e.g. 8765 or "
                          "127.0.0.1:8765") from None
    if not 0 <= port <= 65535:
        raise ConfigError(f"--live {text}: port {port} is not in 0–65535")
    if host != "localhost":
        try:
            loopback = ipaddress.ip_address(host).is_loopback
        except ValueError:
            raise ConfigError(f"--live {text}: {host!r} is not an IP address") from None
        if not loopback:
            raise ConfigError(f"--live {text}: the Foxglove SDK's server cannot authenticate "
                              "clients, so vsctl serves live views on loopback only (reach it "
                              "from another machine through an SSH tunnel)")
    return ("127.0.0.1" if host == "localhost" else host), port


class LiveView:
    """A Foxglove WebSocket server publishing vsctl-log/1 channels."""

    def __init__(self, address: str, topics: Iterable[str], *, name: str = "vsctl") -> None:
        host, port = parse_address(address)
        try:
            import foxglove
        except ImportError:
            raise VsctlError("the live view needs the Foxglove SDK: pip install "
                             "'vsctl[live]'") from None
        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(name=name, host=host, port=port,
                                                 context=self._context)
        except Exception as err:  # the SDK raises its own RuntimeError on a busy port
            raise VsctlError(f"--live {address}: cannot serve there ({err})") from None
        self.host = host
        self._channels: dict[str, Any] = {}
        for topic in topics:
            schema = foxglove.Schema(name=S.SCHEMAS[topic][0], encoding="jsonschema",
                                     data=S.schema_bytes(topic))
            self._channels[topic] = foxglove.Channel(topic, schema=schema,
                                                     message_encoding="json",
                                                     context=self._context)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{int(self._server.port)}"

    def publish(self, topic: str, log_time_ns: int, message: bytes) -> None:
        """Send one message (its JSON) on ``topic`` (a topic not served: nothing)."""
        channel = self._channels.get(topic)
        if channel is not None:
            channel.log(message, log_time=log_time_ns)

    def close(self) -> None:
        for channel in self._channels.values():
            channel.close()
        self._server.stop()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class LiveTap:
    """Serves a trial as its writer packs it (a :class:`vsctl.logio.writer.RecordTap`): each
    Message record's JSON on ``view`` at its log time, paced at ``speed`` × real time from the
    trial's start ``t0_ns`` (``speed`` None: not paced) — the messages and log times the file
    gets."""

    def __init__(self, view: LiveView, t0_ns: int, speed: float | None) -> None:
        self.view, self.t0_ns, self.speed = view, t0_ns, speed
        self._start = time.perf_counter()

    def records(self, packed: Packed, topics: dict[int, str]) -> None:
        data = packed.data[:packed.size].tobytes()
        offsets = [*packed.offset[:packed.count].tolist(), packed.size]
        for i, (cid, log_time) in enumerate(zip(packed.channel[:packed.count].tolist(),
                                                packed.time[:packed.count].tolist(),
                                                strict=True)):
            if self.speed is not None:  # hold the stream until its rig time is due
                due = self._start + (log_time - self.t0_ns) / NS / self.speed
                if due > (now := time.perf_counter()):
                    time.sleep(due - now)
            self.view.publish(topics[cid], log_time, data[offsets[i] + HEAD:offsets[i + 1]])
