"""The recorder's side of vsctl-rig/2: connect, authenticate, send requests, receive samples."""

from __future__ import annotations

import contextlib
import itertools
import socket
import time
from collections.abc import Callable
from typing import Any

import orjson

from vsctl import __version__
from vsctl.riglink import protocol as P

OnData = Callable[[int, int, float, dict[str, Any], bytes | None], None]
# stream, seq, rig time, the sample as a JSON object, its JSON bytes if the frame carried JSON
OnControl = Callable[[dict[str, Any]], None]


class RigClient:
    """A connected, authenticated session with a rig daemon."""

    def __init__(self, host: str, port: int, token: bytes | None, *, timeout_s: float = 3.0,
                 on_data: OnData, on_control: OnControl) -> None:
        if token is None and not P.is_loopback(host):
            raise P.ProtocolError(f"{host} is not a loopback address: connecting to a rig "
                                  "over the network needs --token-file")
        self.host, self.port = host, port
        try:
            self.sock = socket.create_connection((host, port), timeout=timeout_s)
        except TimeoutError:
            raise P.ConnectionLost(f"rig {host}:{port} did not answer within {timeout_s:g} s"
                                   ) from None
        except OSError as err:
            raise P.ConnectionLost(f"cannot connect to the rig at {host}:{port} "
                                   f"({err.strerror or err})") from None
        self.sock.settimeout(timeout_s)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.framer = P.BlockingFramer(self.sock)
        self.on_data, self.on_control = on_data, on_control
        self._ids = itertools.count(1)
        self.last_rx = time.monotonic()  # when the last frame arrived: the link's liveness
        self.simulated, self.rig_id = self._handshake(token, timeout_s)  # as the hello said
        self.sock.settimeout(0.2)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.sock.close()

    def _take(self, got: tuple[int, bytes]) -> dict[str, Any] | None:
        """A frame that arrived: its control message, or None (a sample, handed to
        ``on_data``)."""
        self.last_rx = time.monotonic()
        kind, payload = got
        if kind == P.KIND_CONTROL:
            return dict(orjson.loads(payload))
        self.on_data(*P.decode_record(kind, payload))
        return None

    def _next_control(self, timeout_s: float) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            got = self.framer.recv()
            if got is not None and (msg := self._take(got)) is not None:
                return msg
        raise P.ConnectionLost(f"the rig at {self.host}:{self.port} did not reply within "
                               f"{timeout_s:g} s")

    def _handshake(self, token: bytes | None, timeout_s: float) -> tuple[bool, str]:
        hello = self._next_control(timeout_s)
        if hello.get("type") == "reply" and hello.get("ok") is False:  # e.g. busy
            err = hello.get("error") or {}
            raise P.ProtocolError(f"the rig at {self.host}:{self.port} refused the connection: "
                                  f"{err.get('message', '?')} ({err.get('type', '?')})")
        if hello.get("type") != "hello" or hello.get("protocol") != P.PROTOCOL:
            raise P.ProtocolError(f"{self.host}:{self.port} is not a vsctl-rig daemon")
        if P.VERSION not in hello.get("versions", []):
            raise P.ProtocolError(f"the rig speaks {P.PROTOCOL} versions "
                                  f"{hello.get('versions')}, this vsctl speaks {P.VERSION}")
        msg: dict[str, Any] = {"cmd": "hello", "version": P.VERSION,
                               "client": f"vsctl {__version__}"}
        cnonce = P.new_nonce()
        if hello.get("auth") == "hmac-sha256":
            if token is None:
                raise P.ProtocolError("the rig requires authentication: pass --token-file")
            msg.update(nonce=cnonce, proof=P.auth_proof(token, str(hello["nonce"]), cnonce,
                                                         "client"))
        reply = self.request(msg)
        if token is not None and hello.get("auth") == "hmac-sha256":
            want = P.auth_proof(token, str(hello["nonce"]), cnonce, "server")
            if not P.proofs_match(str(reply.get("proof", "")), want):
                raise P.ProtocolError("the rig failed to prove it knows the token")
        return bool(hello.get("simulated")), str(hello.get("rig_id", ""))

    def request(self, msg: dict[str, Any], timeout_s: float = 5.0) -> dict[str, Any]:
        """Send a command and wait for its reply; data and other messages meanwhile are
        delivered to the callbacks. A refused command raises ProtocolError with the rig's
        error type and message."""
        rid = next(self._ids)
        self.framer.send(P.control({**msg, "id": rid}))
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            reply = self._next_control(max(0.05, deadline - time.monotonic()))
            if reply.get("type") == "reply" and reply.get("id") == rid:
                if not reply.get("ok"):
                    err = reply.get("error", {})
                    raise P.ProtocolError(f"the rig refused {msg.get('cmd')}: "
                                          f"{err.get('message', '?')} ({err.get('type', '?')})")
                return reply
            self.on_control(reply)
        raise P.ConnectionLost(f"no reply to {msg.get('cmd')} within {timeout_s:g} s")

    def send(self, msg: dict[str, Any]) -> None:
        """Send a command without waiting (heartbeats); its reply arrives via on_control."""
        self.framer.send(P.control({**msg, "id": next(self._ids)}))

    def pump(self, budget_s: float = 0.05) -> None:
        """Receive whatever arrived (up to one socket timeout) and dispatch it; return after
        about ``budget_s`` even while data keeps coming, so the caller's heartbeats go out."""
        deadline = time.monotonic() + budget_s
        got = self.framer.recv()
        while got is not None:
            msg = self._take(got)
            if msg is not None:
                self.on_control(msg)
            if self.framer.buffered < 5 or time.monotonic() > deadline:
                break
            got = self.framer.recv()
