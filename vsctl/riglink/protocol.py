"""vsctl-rig/2: the wire protocol between ``vsctl record`` and a rig's acquisition daemon.

Documented for implementers in docs/rig-protocol.md; this module is the reference. TCP; every
frame is ``length u32 BE | kind u8 | payload`` (length counts kind + payload). Kind 1 is a
control message (UTF-8 JSON object), kind 2 a binary sample of the encoder, torque or camera
stream, kind 3 a JSON sample of the state, event or truth stream.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
import socket
import struct
from dataclasses import dataclass
from typing import Any

import orjson

from vsctl.errors import VsctlError
from vsctl.samples import (
    ControllerStateSample,
    EncoderSample,
    Event,
    PixelSample,
    Sample,
    TorqueSample,
    TruthSample,
)

PROTOCOL = "vsctl-rig"
VERSION = 2  # 2: a trial belongs to the connection that configured it (its secret), watchdog_s
MAX_FRAME = 1 << 20
WATCHDOG_RANGE_S = (0.5, 10.0)  # accepted watchdog_s; why these bounds: docs/rig-protocol.md

KIND_CONTROL = 1
KIND_BINARY = 2
KIND_JSON = 3

STREAM_ENCODER = 1
STREAM_TORQUE = 2
STREAM_CAMERA = 3
STREAM_STATE = 4
STREAM_EVENTS = 5
STREAM_TRUTH = 6
STREAM_NAMES = {STREAM_ENCODER: "encoder", STREAM_TORQUE: "torque", STREAM_CAMERA: "camera",
                STREAM_STATE: "state", STREAM_EVENTS: "events", STREAM_TRUTH: "truth"}

_HEAD = struct.Struct(">IB")
_SAMPLE_HEAD = struct.Struct("<BI")  # stream, sequence
_ENCODER = struct.Struct("<Id2i2d2d")  # tick, t, counts, q, qd
_TORQUE = struct.Struct("<Id2d2d2i")  # tick, t, tau, tau_demand, dac
_CAMERA = struct.Struct("<IdI2dB")  # frame, t, tick, xs, valid


class ProtocolError(VsctlError):
    """The peer broke the protocol or replied with an error."""


class ConnectionLost(VsctlError):
    """The connection closed or timed out."""


def frame(kind: int, payload: bytes) -> bytes:
    if len(payload) + 1 > MAX_FRAME:
        raise ProtocolError(f"frame of {len(payload)} bytes exceeds the {MAX_FRAME} limit")
    return _HEAD.pack(len(payload) + 1, kind) + payload


def control(msg: dict[str, Any]) -> bytes:
    return frame(KIND_CONTROL, orjson.dumps(msg))


def stream_of(sample: Sample) -> int:
    if isinstance(sample, EncoderSample):
        return STREAM_ENCODER
    if isinstance(sample, TorqueSample):
        return STREAM_TORQUE
    if isinstance(sample, PixelSample):
        return STREAM_CAMERA
    if isinstance(sample, ControllerStateSample):
        return STREAM_STATE
    if isinstance(sample, Event):
        return STREAM_EVENTS
    if isinstance(sample, TruthSample):
        return STREAM_TRUTH
    raise TypeError(f"not a sample: {sample!r}")


def encode_sample(stream: int, seq: int, s: Sample) -> bytes:
    head = _SAMPLE_HEAD.pack(stream, seq)
    if isinstance(s, EncoderSample):
        return frame(KIND_BINARY, head + _ENCODER.pack(s.tick, s.t, *s.counts, *s.q, *s.qd))
    if isinstance(s, TorqueSample):
        return frame(KIND_BINARY, head + _TORQUE.pack(s.tick, s.t, *s.tau, *s.tau_demand,
                                                      *s.dac))
    if isinstance(s, PixelSample):
        return frame(KIND_BINARY, head + _CAMERA.pack(s.frame, s.t, s.tick, *s.xs,
                                                      int(s.valid)))
    body: dict[str, Any] = s._asdict()
    return frame(KIND_JSON, head + orjson.dumps(body))


def decode_record(kind: int, payload: bytes) -> tuple[int, int, float, dict[str, Any],
                                                      bytes | None]:
    """The recorder's fast path: (stream, seq, rig time, JSON object, its JSON bytes when the
    frame already carried JSON — written to the log as they are)."""
    try:
        stream, seq = _SAMPLE_HEAD.unpack_from(payload)
        if kind == KIND_JSON:
            raw = payload[_SAMPLE_HEAD.size:]
            obj = orjson.loads(raw)
            return stream, seq, float(obj["t"]), obj, raw
        if kind == KIND_BINARY:
            if stream == STREAM_ENCODER:
                k, t, c1, c2, q1, q2, w1, w2 = _ENCODER.unpack_from(payload, _SAMPLE_HEAD.size)
                return stream, seq, t, {"tick": k, "t": t, "counts": [c1, c2], "q": [q1, q2],
                                        "qd": [w1, w2]}, None
            if stream == STREAM_TORQUE:
                k, t, a1, a2, d1, d2, e1, e2 = _TORQUE.unpack_from(payload, _SAMPLE_HEAD.size)
                return stream, seq, t, {"tick": k, "t": t, "tau": [a1, a2],
                                        "tau_demand": [d1, d2], "dac": [e1, e2]}, None
            if stream == STREAM_CAMERA:
                f, t, k, u, v, valid = _CAMERA.unpack_from(payload, _SAMPLE_HEAD.size)
                return stream, seq, t, {"frame": f, "t": t, "tick": k, "xs": [u, v],
                                        "valid": bool(valid)}, None
    except (struct.error, orjson.JSONDecodeError, KeyError, TypeError, ValueError) as err:
        raise ProtocolError(f"malformed data frame ({type(err).__name__})") from None
    raise ProtocolError(f"unknown data stream {stream} in a kind-{kind} frame")


# --- authentication: HMAC-SHA256 challenge-response, the token never crosses the wire ------

def new_nonce() -> str:
    return secrets.token_hex(16)


def auth_proof(token: bytes, server_nonce: str, client_nonce: str, role: str) -> str:
    """``role`` is "client" (proves the client knows the token) or "server" (proves the
    daemon does)."""
    msg = f"{PROTOCOL}/{VERSION}|{role}|{server_nonce}|{client_nonce}".encode()
    return hmac.new(token, msg, hashlib.sha256).hexdigest()


def proofs_match(a: str, b: str) -> bool:
    return hmac.compare_digest(a.encode(), b.encode())


def is_loopback(host: str) -> bool:
    try:
        infos = socket.getaddrinfo(host, None)
    except socket.gaierror:
        return False
    import ipaddress

    return all(ipaddress.ip_address(info[4][0]).is_loopback for info in infos)


# --- blocking frame IO (the recorder) ----------------------------------------------------

@dataclass
class BlockingFramer:
    sock: socket.socket
    buffer: bytearray
    pos: int = 0  # start of the unread bytes in ``buffer``

    @staticmethod
    def over(sock: socket.socket) -> BlockingFramer:
        return BlockingFramer(sock, bytearray())

    @property
    def buffered(self) -> int:
        return len(self.buffer) - self.pos

    def send(self, data: bytes) -> None:
        try:
            self.sock.sendall(data)
        except OSError as err:
            raise ConnectionLost(f"connection lost while sending ({err.strerror or err})"
                                 ) from None

    def recv(self) -> tuple[int, bytes] | None:
        """One frame, or None if the socket timed out before a whole frame arrived."""
        while True:
            if len(self.buffer) - self.pos >= _HEAD.size:
                length, kind = _HEAD.unpack_from(self.buffer, self.pos)
                if not 1 <= length <= MAX_FRAME:
                    raise ProtocolError(f"bad frame length {length}")
                end = self.pos + 4 + length
                if len(self.buffer) >= end:
                    payload = bytes(self.buffer[self.pos + _HEAD.size:end])
                    self.pos = end
                    return kind, payload
            if self.pos:
                del self.buffer[:self.pos]  # compact only when more bytes are needed
                self.pos = 0
            try:
                chunk = self.sock.recv(1 << 16)
            except TimeoutError:
                return None
            except OSError as err:
                raise ConnectionLost(f"connection lost ({err.strerror or err})") from None
            if not chunk:
                raise ConnectionLost("the rig closed the connection")
            self.buffer += chunk
