"""The simulated acquisition daemon: vsctl's simulated rig behind the vsctl-rig/2 protocol
(docs/rig-protocol.md).

The network runs in one asyncio loop, the trial in its own thread (:mod:`vsctl.riglink.runner`).
Each streaming connection has a sender task reading the trial's ring at the client's pace; the
watchdog is a timer of its own (:meth:`SimRigDaemon._watchdog`).
"""

from __future__ import annotations

import asyncio
import contextlib
import signal
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import orjson

from vsctl import __version__
from vsctl.config.load import config_from_table, config_to_table
from vsctl.control.trial import make_controller
from vsctl.errors import ConfigError, VsctlError
from vsctl.riglink import contract
from vsctl.riglink import protocol as P
from vsctl.riglink.runner import Cursor, TrialRun
from vsctl.sim.rig import true_plant

Log = Callable[[str], None]
SEND_HIGH = 1 << 20  # bytes a sender lets wait in a connection's send buffer
REPLY_CAP = 8 << 20  # a connection whose send buffer passes this does not read: closed
MAX_REQUEST = 1 << 16  # bytes: the largest frame a client may send (a configure is ~5 KiB)
FRAME_S = 10.0  # s: a frame once begun must be complete within this


@dataclass
class Conn:
    writer: asyncio.StreamWriter
    peer: Any
    sender: asyncio.Task[None] | None = None


class RequestError(Exception):
    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


class BadFrame(ConnectionError):
    """A client's frame is malformed beyond reply: the connection closes."""


class SimRigDaemon:
    def __init__(self, host: str = "127.0.0.1", port: int = 0, speed: str = "1",
                 token: bytes | None = None, buffer_s: float = 10.0,
                 log: Log = lambda s: None, idle_s: float = 60.0,
                 max_connections: int = 32) -> None:
        if token is None and not P.is_loopback(host):
            raise ConfigError(f"refusing to serve on {host}: a non-loopback address needs "
                             "--token-file (clients authenticate by challenge-response)")
        if speed not in ("1", "max"):
            raise ConfigError(f"--speed {speed!r}: expected 1 (real time) or max")
        self.host, self.port, self.speed = host, port, speed
        self.token = token
        self.buffer_s = buffer_s
        self.log = log
        self.idle_s, self.max_connections = idle_s, max_connections
        self._connections = 0
        self.trial: TrialRun | None = None
        self._sink: Conn | None = None
        self._owner: Conn | None = None  # the connection the trial belongs to
        self._secret = ""  # the trial's secret, returned by configure, required by resume
        self._counter = 0
        self._last_request = time.monotonic()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._data_ready = asyncio.Event()  # set when the trial has appended samples
        self._kick_pending = False
        self.server: asyncio.base_events.Server | None = None

    # --- lifecycle ---------------------------------------------------------------------

    async def start(self) -> int:
        self._loop = asyncio.get_running_loop()
        self.server = await asyncio.start_server(self._session, self.host, self.port)
        self.port = int(self.server.sockets[0].getsockname()[1])
        auth = "with token authentication" if self.token else "loopback, no authentication"
        self.log(f"simulated rig daemon listening on {self.host}:{self.port} ({auth}, speed "
                 f"{self.speed})")
        return self.port

    async def close(self) -> None:
        """Stop listening, end any trial (zero torque) and drop every connection."""
        if self.server is not None:
            self.server.close()
        if self.trial is not None:
            self.trial.request_end("shutdown")
            await asyncio.to_thread(self.trial.join, 5.0)
        current = asyncio.current_task()
        tasks = [t for t in asyncio.all_tasks() if t is not current]
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)

    async def serve_forever(self) -> None:
        """Serve until SIGINT or SIGTERM, then end any trial and close cleanly. The signals are
        caught before the daemon says it listens: one sent as soon as it says so stops it."""
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        await self.start()
        await stop.wait()
        self.log("stopping")
        await self.close()

    # --- connection ----------------------------------------------------------------------

    async def _session(self, reader: asyncio.StreamReader,
                       writer: asyncio.StreamWriter) -> None:
        conn = Conn(writer, writer.get_extra_info("peername"))
        writer.transport.set_write_buffer_limits(high=SEND_HIGH)
        if self._connections >= self.max_connections:
            self._reply(conn, None, error=("busy", f"this rig serves at most "
                                                   f"{self.max_connections} connections"))
            self.log(f"refused {conn.peer}: {self.max_connections} connections already")
            with contextlib.suppress(Exception):
                writer.close()
            return
        self._connections += 1
        nonce = P.new_nonce()
        writer.write(P.control({"type": "hello", "protocol": P.PROTOCOL,
                                "versions": [P.VERSION], "server": f"vsctl {__version__}",
                                "rig_id": "simulated", "simulated": True,
                                "auth": "hmac-sha256" if self.token else "none",
                                "nonce": nonce}))
        try:
            if not await self._handshake(reader, conn, nonce):
                return
            self.log(f"client {conn.peer} connected")
            while True:
                try:
                    got = await asyncio.wait_for(self._read_frame(reader), self.idle_s)
                except TimeoutError:
                    self.log(f"client {conn.peer} idle for {self.idle_s:g} s: closed")
                    break
                if got is None:
                    break
                kind, payload = got
                if kind != P.KIND_CONTROL:
                    self._reply(conn, None, error=("bad-request",
                                                   "clients send control frames only"))
                    continue
                self._dispatch(conn, payload)
        except (ConnectionError, asyncio.IncompleteReadError, TimeoutError) as err:
            if isinstance(err, BadFrame):
                self._reply(conn, None, error=("bad-request", str(err)))
                self.log(f"client {conn.peer}: {err}: closed")
        except asyncio.CancelledError:
            pass  # the daemon is shutting down (returning keeps asyncio's stream callback quiet)
        finally:
            self._connections -= 1
            if self._sink is conn:
                self._sink = None
            if self._owner is conn:
                self._owner = None  # the trial waits for a resume with its secret
            if conn.sender is not None:
                conn.sender.cancel()
            self.log(f"client {conn.peer} disconnected")
            with contextlib.suppress(Exception):
                writer.close()

    async def _read_frame(self, reader: asyncio.StreamReader) -> tuple[int, bytes] | None:
        try:
            head = await reader.readexactly(5)
        except asyncio.IncompleteReadError:
            return None
        length, kind = int.from_bytes(head[:4], "big"), head[4]
        if not 1 <= length <= MAX_REQUEST:
            raise BadFrame(f"frame length {length}: expected 1 to {MAX_REQUEST} from a "
                           "client")
        return kind, await asyncio.wait_for(reader.readexactly(length - 1), FRAME_S)

    def _reply(self, conn: Conn, rid: Any, *, error: tuple[str, str] | None = None,
               **fields: Any) -> None:
        """Replies never wait on the client: a connection that lets more than REPLY_CAP
        bytes pile up unread is closed."""
        msg: dict[str, Any] = {"type": "reply", "id": rid, "ok": error is None, **fields}
        if error is not None:
            msg["error"] = {"type": error[0], "message": error[1]}
        transport = conn.writer.transport
        if transport.is_closing():
            return
        if transport.get_write_buffer_size() > REPLY_CAP:
            self.log(f"client {conn.peer} does not read its replies: connection closed")
            transport.abort()
            return
        conn.writer.write(P.control(msg))

    async def _handshake(self, reader: asyncio.StreamReader, conn: Conn, nonce: str) -> bool:
        got = await asyncio.wait_for(self._read_frame(reader), timeout=10)
        if got is None:
            return False
        try:
            msg = orjson.loads(got[1])
        except orjson.JSONDecodeError:
            msg = None
        if not isinstance(msg, dict):
            self._reply(conn, None, error=("bad-request", "expected hello first (a JSON "
                                                          "object)"))
            return False
        rid = msg.get("id")
        if msg.get("cmd") != "hello":
            self._reply(conn, rid, error=("bad-request", "expected hello first"))
            return False
        if msg.get("version") != P.VERSION:
            self._reply(conn, rid, error=(
                "unsupported-version", f"protocol version {msg.get('version')!r} is not "
                f"supported; this daemon speaks {P.PROTOCOL}/{P.VERSION}"))
            self.log(f"refused a client speaking version {msg.get('version')!r}")
            return False
        extra: dict[str, Any] = {}
        if self.token is not None:
            cnonce = str(msg.get("nonce", ""))
            proof = str(msg.get("proof", ""))
            want = P.auth_proof(self.token, nonce, cnonce, "client")
            if not cnonce or not P.proofs_match(proof, want):
                self._reply(conn, rid, error=("auth-failed", "authentication failed: wrong or "
                                                             "missing token"))
                self.log("refused a client: authentication failed")
                return False
            extra["proof"] = P.auth_proof(self.token, nonce, cnonce, "server")
        self._reply(conn, rid, protocol=P.PROTOCOL, version=P.VERSION, **extra)
        return True

    def _dispatch(self, conn: Conn, payload: bytes) -> None:
        if conn is self._owner:  # only the owner's requests feed the watchdog
            self._last_request = time.monotonic()
        rid: Any = None
        try:
            try:
                msg = orjson.loads(payload)
            except orjson.JSONDecodeError:
                raise RequestError("bad-request", "not JSON") from None
            if not isinstance(msg, dict):
                raise RequestError("bad-request", "a control message is a JSON object")
            rid = msg.get("id")
            cmd = msg.get("cmd")
            handler = {"configure": self._configure, "arm": self._arm, "start": self._start,
                       "stop": self._stop, "status": self._status,
                       "heartbeat": self._heartbeat, "resume": self._resume}.get(str(cmd))
            if handler is None:
                raise RequestError("bad-request", f"unknown command {cmd!r}")
            fields = handler(conn, msg)
            self._reply(conn, rid, **fields)
        except RequestError as err:
            self._reply(conn, rid, error=(err.kind, str(err)))
        except Exception as err:  # a bug: this request fails, the daemon and the trial go on
            self.log(f"bug: request from {conn.peer} failed:\n{traceback.format_exc()}")
            self._reply(conn, rid, error=("internal-error", f"{type(err).__name__}: {err}"))

    # --- commands --------------------------------------------------------------------------

    def _need(self, states: tuple[str, ...], conn: Conn, msg: dict[str, Any]) -> TrialRun:
        """The trial, in one of ``states``; refused to a connection that does not own it
        (unless it proves it knows the trial's secret, and then it becomes the owner)."""
        if self.trial is None or self.trial.state not in states:
            now = self.trial.state if self.trial else "idle"
            raise RequestError("wrong-state", f"the rig is {now}; this needs "
                               f"{' or '.join(states)}")
        if conn is not self._owner:
            secret = msg.get("secret")
            if not (isinstance(secret, str) and self._secret
                    and P.proofs_match(secret, self._secret)):
                raise RequestError("not-owner", "this trial belongs to another connection: "
                                   "requests about it need the secret its configure returned")
            self._owner = conn
            self._last_request = time.monotonic()
        return self.trial

    def _configure(self, conn: Conn, msg: dict[str, Any]) -> dict[str, Any]:
        if self.trial is not None and self.trial.state in ("armed", "running"):
            raise RequestError("wrong-state", f"a trial is {self.trial.state}; stop it first")
        spec = msg.get("trial")
        if not isinstance(spec, dict):
            raise RequestError("bad-request", "configure needs a trial object")
        experiment = str(spec.get("experiment", "visual-servo"))
        try:  # the contract first (docs/rig-trial.schema.json), then the cross-key rules
            contract.check(spec)
            config = config_from_table(spec["rig_config"])
            controller = make_controller(config, experiment)
        except (contract.ContractError, VsctlError) as err:
            raise RequestError("invalid-trial", str(err)) from None
        duration = float(spec.get("duration_s", controller.duration))
        watchdog = float(spec.get("watchdog_s", 1.0))
        self._counter += 1
        trial_id = f"sim-{self._counter}-{P.new_nonce()[:8]}"
        self.trial = TrialRun(trial_id, controller, config, duration, watchdog,
                              speed=self.speed, buffer_s=self.buffer_s, notify=self._notify,
                              log=self.log)
        self._owner, self._secret = conn, P.new_nonce()
        ticks = round(duration * config.rates.control_hz)
        self.log(f"configured {trial_id}: {experiment}, {duration:g} s")
        return {"trial_id": trial_id, "secret": self._secret, "ticks": ticks,
                "watchdog_s": watchdog,
                "experiment_params": {**controller.params_record(), "duration_s": duration},
                "truth": true_plant(config), "rig_config": config_to_table(config),
                "publishes_state": controller.publishes_state}

    def _arm(self, conn: Conn, msg: dict[str, Any]) -> dict[str, Any]:
        trial = self._need(("configured",), conn, msg)
        trial.state = "armed"
        return {"trial_id": trial.trial_id}

    def _start(self, conn: Conn, msg: dict[str, Any]) -> dict[str, Any]:
        trial = self._need(("armed",), conn, msg)
        self._last_request = time.monotonic()
        trial.start()
        self._stream_to(conn, trial, trial.cursor_from({})[0])
        asyncio.get_running_loop().create_task(self._watchdog(trial))
        self.log(f"started {trial.trial_id}")
        return {"trial_id": trial.trial_id, "started_at_ns": time.time_ns()}

    def _stop(self, conn: Conn, msg: dict[str, Any]) -> dict[str, Any]:
        trial = self._need(("configured", "armed", "running", "finished"), conn, msg)
        trial.request_end("stopped")
        return {"trial_id": trial.trial_id}

    def _status(self, conn: Conn, msg: dict[str, Any]) -> dict[str, Any]:
        t = self.trial
        if t is None:
            return {"state": "idle"}
        return {"state": t.state, "trial_id": t.trial_id, "rig_time": t.rig_time,
                "next_seq": {str(k): v for k, v in t.seq.items()}, "torque": list(t.torque),
                "reason": t.finished_reason, "dropped": t.dropped}

    def _heartbeat(self, conn: Conn, msg: dict[str, Any]) -> dict[str, Any]:
        return {}

    def _resume(self, conn: Conn, msg: dict[str, Any]) -> dict[str, Any]:
        trial = self.trial
        if trial is None or trial.trial_id != msg.get("trial_id"):
            raise RequestError("unknown-trial", f"no trial {msg.get('trial_id')!r} on this rig")
        if trial.state in ("configured", "armed"):
            raise RequestError("wrong-state", f"trial {trial.trial_id} is {trial.state}, not "
                               "started")
        secret = msg.get("secret")
        if not (isinstance(secret, str) and P.proofs_match(secret, self._secret)):
            raise RequestError("not-owner", f"resume of {trial.trial_id} needs the secret its "
                               "configure returned")
        wanted = msg.get("from", {})
        if not isinstance(wanted, dict):
            raise RequestError("bad-request", "resume: from is an object {stream: first_seq}")
        first: dict[int, int] = {}
        for key, value in wanted.items():  # checked before the trial changes hands
            if (not key.isdigit() or int(key) not in P.STREAM_NAMES
                    or not isinstance(value, int) or isinstance(value, bool) or value < 0):
                raise RequestError("bad-request", f"resume: from[{key!r}] = {value!r}: "
                                   "expected a stream number and a sequence number ≥ 0")
            first[int(key)] = value
        self._owner = conn
        self._last_request = time.monotonic()
        cursor, resent = trial.cursor_from(first)
        self._stream_to(conn, trial, cursor)
        self.log(f"client resumed {trial.trial_id}: {resent} buffered samples re-sent")
        return {"trial_id": trial.trial_id, "resent": resent, "state": trial.state}

    # --- streaming and the watchdog ----------------------------------------------------------

    def _notify(self) -> None:
        """Called by the trial thread after it appended samples."""
        if self._kick_pending or self._loop is None:
            return
        self._kick_pending = True
        with contextlib.suppress(RuntimeError):  # the loop has closed
            self._loop.call_soon_threadsafe(self._kick)

    def _kick(self) -> None:
        self._kick_pending = False
        self._data_ready.set()

    def _stream_to(self, conn: Conn, trial: TrialRun, cursor: Cursor) -> None:
        for old in (self._sink, conn):  # one sender streams the trial
            if old is not None and old.sender is not None:
                old.sender.cancel()
        self._sink = conn
        conn.sender = asyncio.get_running_loop().create_task(self._send(conn, trial, cursor))

    async def _send(self, conn: Conn, trial: TrialRun, cursor: Cursor) -> None:
        writer = conn.writer
        reported = 0
        try:
            while self._sink is conn:
                self._data_ready.clear()
                chunk = trial.take(cursor, 1 << 18)
                if cursor.dropped > reported:
                    self.log(f"client {conn.peer} is too slow: {cursor.dropped - reported} "
                             "samples left the buffer before it read them")
                    reported = cursor.dropped
                if chunk:
                    writer.write(chunk)
                    if writer.transport.get_write_buffer_size() > SEND_HIGH:
                        await writer.drain()
                    else:
                        await asyncio.sleep(0)
                    continue
                if trial.at_end(cursor):
                    writer.write(P.control({"type": "trial-finished", "trial_id": trial.trial_id,
                                            "reason": trial.finished_reason or "complete",
                                            "next_seq": {str(k): v for k, v in trial.seq.items()},
                                            "dropped": trial.dropped}))
                    return
                await self._data_ready.wait()
        except (ConnectionError, RuntimeError):
            if self._sink is conn:
                self._sink = None

    async def _watchdog(self, trial: TrialRun) -> None:
        """End the trial (zero torque) when the owner has been silent for ``watchdog_s``,
        counting silence only while the daemon itself can listen: a late tick of this timer
        (the daemon's own stall) counts as two periods, and before firing the requests waiting
        in the sockets are read. It fires at the latest 2 × ``watchdog_s`` after the owner's
        last request."""
        period = min(0.05, trial.watchdog_s / 10)
        last_tick = heard = self._last_request
        silence = stalled = 0.0
        while trial.state == "running":
            await asyncio.sleep(period)
            now = time.monotonic()
            dt, last_tick = now - last_tick, now
            if self._last_request != heard:
                heard = self._last_request
                silence, stalled = now - heard, 0.0
                continue
            counted = min(dt, 2 * period)
            silence += counted
            stalled += dt - counted
            if silence <= trial.watchdog_s and now - heard <= 2 * trial.watchdog_s:
                continue
            for _ in range(5):  # read what waits in the sockets first
                await asyncio.sleep(0)
            if self._last_request == heard and trial.state == "running":
                self.log(f"{trial.trial_id}: watchdog, no request for "
                         f"{time.monotonic() - heard:.2f} s ({stalled:.2f} s of it the daemon "
                         "itself was stalled, not counted)")
                trial.request_end("watchdog")
                return
