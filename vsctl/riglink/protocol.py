"""vsctl-rig/2: the wire protocol between ``vsctl record`` and a rig's acquisition daemon
(docs/rig-protocol.md; this module is the reference). A frame is ``length u32 BE | kind u8 |
payload``: kind 1 a control message (JSON), 2 a binary sample, 3 a JSON sample."""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import math
import secrets
import socket
import struct
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import orjson
from numpy.typing import NDArray

from vsctl.errors import VsctlError
from vsctl.logio import schemas as S
from vsctl.samples import EncoderSample, PixelSample, Sample, TickBlock, TorqueSample

if TYPE_CHECKING:
    from vsctl.logio.bulk import Irregular, TickEncoder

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
# the same as numpy records (a block's frames at once): a frame's head, then a sample
_HEAD_RECORD = np.dtype([("length", ">u4"), ("kind", "u1"), ("stream", "u1"), ("seq", "<u4")])
_ENCODER_RECORD = np.dtype([("tick", "<u4"), ("t", "<f8"), ("counts", "<i4", 2),
                            ("q", "<f8", 2), ("qd", "<f8", 2)])
_TORQUE_RECORD = np.dtype([("tick", "<u4"), ("t", "<f8"), ("tau", "<f8", 2),
                           ("tau_demand", "<f8", 2), ("dac", "<i4", 2)])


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


def _payload(s: Sample) -> bytes:
    """A sample's frame payload after the (stream, sequence) head: binary, or JSON."""
    if isinstance(s, EncoderSample):
        return _ENCODER.pack(s.tick, s.t, *s.counts, *s.q, *s.qd)
    if isinstance(s, TorqueSample):
        return _TORQUE.pack(s.tick, s.t, *s.tau, *s.tau_demand, *s.dac)
    if isinstance(s, PixelSample):
        return _CAMERA.pack(s.frame, s.t, s.tick, *s.xs, int(s.valid))
    return orjson.dumps(s._asdict())


# --- a block's frames at once (the simulated rig) ------------------------------------------

# each stream's vsctl-log/1 channel
TOPIC_OF = {STREAM_ENCODER: S.TOPIC_ENCODER, STREAM_TORQUE: S.TOPIC_TORQUE,
           STREAM_CAMERA: S.TOPIC_CAMERA, STREAM_STATE: S.TOPIC_STATE,
           STREAM_EVENTS: S.TOPIC_EVENTS, STREAM_TRUTH: S.TOPIC_TRUTH}
_CHANNELS = {topic: stream for stream, topic in TOPIC_OF.items()}
_I32 = 2**31 - 1
_BINARY_STREAMS = (STREAM_ENCODER, STREAM_TORQUE, STREAM_CAMERA)


@dataclass(frozen=True)
class Frames:
    """A block's frames back to back in ``data``; per frame, where it ends in ``data``, its
    stream, its sequence and its sample's rig time ``t`` (s)."""

    data: bytes
    end: NDArray[np.int64]
    stream: NDArray[np.int64]
    seq: NDArray[np.int64]
    t: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.end)

    def head(self, n: int) -> Frames:
        """The first ``n`` frames."""
        size = int(self.end[n - 1]) if n else 0
        return Frames(self.data[:size], self.end[:n], self.stream[:n], self.seq[:n],
                      self.t[:n])


class BlockEncoder:
    """A trial's blocks (:class:`vsctl.samples.TickBlock`) as frames, one per sample in the
    writer's order (per tick its truth, its irregular samples, encoder, torque and state; then
    the irregular samples after the last tick). ``seq`` is each stream's next sequence number,
    across blocks.

    The log writer's packer (:class:`vsctl.logio.bulk.TickEncoder`) packs the block once, the
    stream numbers as channel ids (so a JSON frame carries the log's JSON, which the recorder
    writes as it is); each frame is then gathered from a head and its record's JSON (or an
    irregular sample's payload), or is one binary record laid out from the block's arrays (an
    encoder or torque frame)."""

    def __init__(self) -> None:
        self.seq: dict[int, int] = dict.fromkeys(STREAM_NAMES, 0)
        self._packer: tuple[tuple[Any, ...], TickEncoder] | None = None

    def encode(self, block: TickBlock) -> Frames:
        from vsctl.logio import bulk_kernels as BK
        from vsctl.logio.bulk import TickEncoder, state_theta
        from vsctl.logio.writer import sample_message

        if block.received:
            raise ValueError("a block's received messages are a rig link's: not re-encoded")
        rows, full, truth = block.rows, block.full, block.truth is not None
        if rows > full + 1:
            raise ValueError(f"a block of {rows} ticks of which {full} full: at most one tick "
                             "(the last) without encoder and torque")
        if full and max(int(np.abs(block.counts).max()), int(np.abs(block.dac).max())) > _I32:
            raise ProtocolError("encoder counts or DAC codes beyond 32 bits")
        key = (state_theta(block), block.modes, rows > 0, truth)
        if self._packer is None or self._packer[0] != key:
            self._packer = key, TickEncoder(_CHANNELS, key[0], block.modes, ticks=rows > 0,
                                            truth=truth)
        packer = self._packer[1]
        irregular: list[Irregular] = [(row, sample_message(s)[0], s.t, _payload(s), None,
                                       None) for row, s in block.irregular]
        seqs = np.zeros(len(STREAM_NAMES) + 1, dtype=np.int64)
        seqs[list(self.seq)] = list(self.seq.values())
        packed, _ = packer.pack(block, irregular, _CHANNELS, seqs, 0, math.inf, math.inf)
        self.seq.update((stream, int(seqs[stream])) for stream in self.seq)
        n = packed.count
        start = packed.offset[:n]
        end = np.append(start, packed.size)[1:]
        stream = packed.channel[:n]
        # each frame's sequence: its Message record's (u32 after opcode, length and channel id)
        seq = packed.data[start[:, None] + np.arange(11, 15)].view("<u4")[:, 0].astype(np.int64)

        # where the irregular samples' records are: per row (rows: after the last tick) its
        # one-per-tick records (truth first, unless there is none) and its irregular ones
        irr_row = np.minimum(np.array([r for r, _ in block.irregular], dtype=np.int64), rows)
        per_row = np.zeros(rows + 1, dtype=np.int64)
        per_row[:full] = len(packer.channels)
        per_row[full:rows] = 1
        per_row += np.bincount(irr_row, minlength=rows + 1)
        first = np.cumsum(per_row) - per_row
        rank = np.arange(len(irr_row)) - np.searchsorted(irr_row, irr_row)
        at = first[irr_row] + rank + (truth & (irr_row < rows))
        if int(per_row.sum()) != n:
            raise AssertionError(f"packed {n} records for {int(per_row.sum())} samples")
        t = np.append(block.t, 0.0)[np.repeat(np.arange(rows + 1), per_row)]
        t[at] = [s.t for _, s in block.irregular]

        # each frame is a head and a body: the record's JSON (or the irregular sample's
        # payload), or an encoder or torque tick's binary sample laid out from the arrays
        ticked = np.ones(n, dtype=np.bool_)
        ticked[at] = False
        pieces, size = [packed.data[:packed.size]], packed.size
        body_start, body_end = start + BK.HEAD, end.copy()
        for sid, dtype in ((STREAM_ENCODER, _ENCODER_RECORD), (STREAM_TORQUE, _TORQUE_RECORD)):
            where = np.flatnonzero(ticked & (stream == sid))
            if len(where) != full:
                raise AssertionError(f"{len(where)} stream-{sid} records for {full} ticks")
            rec = np.zeros(full, dtype=dtype)
            rec["tick"] = block.k0 + np.arange(full)
            rec["t"] = block.t[:full]
            if sid == STREAM_ENCODER:
                rec["counts"], rec["q"], rec["qd"] = (block.counts, block.encoder[:full, :2],
                                                      block.encoder[:full, 2:])
            else:
                rec["tau"], rec["tau_demand"], rec["dac"] = (block.torque[:, :2],
                                                             block.torque[:, 2:], block.dac)
            body_start[where] = size + dtype.itemsize * np.arange(full)
            body_end[where] = body_start[where] + dtype.itemsize
            pieces.append(rec.view(np.uint8))
            size += rec.nbytes
        sizes = body_end - body_start + _HEAD_RECORD.itemsize
        if np.any(sizes - 4 > MAX_FRAME):
            raise ProtocolError(f"a frame of more than {MAX_FRAME} bytes")
        head = np.zeros(n, dtype=_HEAD_RECORD)
        head["length"], head["stream"], head["seq"] = sizes - 4, stream, seq
        head["kind"] = np.where(np.isin(stream, _BINARY_STREAMS), KIND_BINARY, KIND_JSON)
        pieces.append(head.view(np.uint8))
        head_start = size + _HEAD_RECORD.itemsize * np.arange(n)
        starts = np.column_stack([head_start, body_start]).ravel()
        ends = np.column_stack([head_start + _HEAD_RECORD.itemsize, body_end]).ravel()
        out = np.empty(int(sizes.sum()), dtype=np.uint8)
        BK.gather(np.concatenate(pieces), starts, ends, out)
        return Frames(out.tobytes(), np.cumsum(sizes), stream.astype(np.int64), seq, t)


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
    return all(ipaddress.ip_address(info[4][0]).is_loopback for info in infos)


# --- blocking frame IO (the recorder) ----------------------------------------------------

@dataclass
class BlockingFramer:
    sock: socket.socket
    buffer: bytearray = field(default_factory=bytearray)
    pos: int = 0  # start of the unread bytes in ``buffer``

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
