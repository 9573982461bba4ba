"""The simulated acquisition daemon: vsctl's simulated rig behind the vsctl-rig/1 protocol.

One asyncio loop: a connection handler for control messages, and a producer task that runs the
trial (:func:`vsctl.sim.rig.run_trial`), paced in real time or as fast as the client reads,
keeps the last ``buffer_s`` seconds of every stream for resuming clients, and ends the trial
with zero torque when heartbeats stop (watchdog).
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections import deque
from collections.abc import Callable, Generator
from dataclasses import dataclass, field
from typing import Any

import orjson

from vsctl import __version__
from vsctl.config.load import config_from_table, config_to_table
from vsctl.control.trial import EXPERIMENTS, TrialController, make_controller
from vsctl.errors import VsctlError
from vsctl.riglink import protocol as P
from vsctl.samples import Event, Sample
from vsctl.sim.rig import run_trial, true_plant

Log = Callable[[str], None]


@dataclass
class Trial:
    trial_id: str
    controller: TrialController
    config: Any
    duration_s: float
    watchdog_s: float
    state: str = "configured"  # configured, armed, running, finished
    seq: dict[int, int] = field(default_factory=dict)
    buffers: dict[int, deque[tuple[int, bytes]]] = field(default_factory=dict)
    rig_time: float = 0.0
    last_heartbeat: float = field(default_factory=time.monotonic)
    finished_reason: str | None = None
    samples: Generator[Sample, None, None] | None = None


class RequestError(Exception):
    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


class SimRigDaemon:
    def __init__(self, host: str = "127.0.0.1", port: int = 0, speed: str = "1",
                 token: bytes | None = None, buffer_s: float = 10.0,
                 log: Log = lambda s: None) -> None:
        if token is None and not P.is_loopback(host):
            raise VsctlError(f"refusing to serve on {host}: a non-loopback address needs "
                             "--token-file (clients authenticate by challenge-response)")
        if speed not in ("1", "max"):
            raise VsctlError(f"--speed {speed!r}: expected 1 (real time) or max")
        self.host, self.port, self.speed = host, port, speed
        self.token = token
        self.buffer_s = buffer_s
        self.log = log
        self.trial: Trial | None = None
        self._sink: asyncio.StreamWriter | None = None
        self._producer: asyncio.Task[None] | None = None
        self._counter = 0
        self.server: asyncio.base_events.Server | None = None

    # --- lifecycle ---------------------------------------------------------------------

    async def start(self) -> int:
        self.server = await asyncio.start_server(self._handle, self.host, self.port)
        sock = self.server.sockets[0]
        self.port = int(sock.getsockname()[1])
        auth = "with token authentication" if self.token else "loopback, no authentication"
        self.log(f"simulated rig daemon listening on {self.host}:{self.port} ({auth}, speed "
                 f"{self.speed})")
        return self.port

    async def close(self) -> None:
        """Stop listening, end any trial (zero torque) and drop every connection."""
        if self.server is not None:
            self.server.close()
        current = asyncio.current_task()
        tasks = [t for t in asyncio.all_tasks() if t is not current]
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)

    async def serve_forever(self) -> None:
        """Serve until SIGINT or SIGTERM, then end any trial and close cleanly."""
        import signal

        await self.start()
        assert self.server is not None
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        await stop.wait()
        self.log("stopping")
        await self.close()

    # --- connection ----------------------------------------------------------------------

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        peer = writer.get_extra_info("peername")
        nonce = P.new_nonce()
        writer.write(P.control({"type": "hello", "protocol": P.PROTOCOL,
                                "versions": [P.VERSION], "server": f"vsctl {__version__}",
                                "rig_id": "simulated", "simulated": True,
                                "auth": "hmac-sha256" if self.token else "none",
                                "nonce": nonce}))
        try:
            if not await self._handshake(reader, writer, nonce):
                return
            self.log(f"client {peer} connected")
            while True:
                got = await self._read_frame(reader)
                if got is None:
                    break
                kind, payload = got
                if kind != P.KIND_CONTROL:
                    await self._reply(writer, None, error=("bad-request",
                                                           "clients send control frames only"))
                    continue
                await self._dispatch(writer, payload)
        except (ConnectionError, asyncio.IncompleteReadError, TimeoutError):
            pass
        except asyncio.CancelledError:
            pass  # the daemon is shutting down (returning keeps asyncio's stream callback quiet)
        finally:
            if self._sink is writer:
                self._sink = None
            self.log(f"client {peer} disconnected")
            with contextlib.suppress(Exception):
                writer.close()

    async def _read_frame(self, reader: asyncio.StreamReader) -> tuple[int, bytes] | None:
        try:
            head = await reader.readexactly(5)
        except asyncio.IncompleteReadError:
            return None
        length, kind = int.from_bytes(head[:4], "big"), head[4]
        if not 1 <= length <= P.MAX_FRAME:
            raise ConnectionError("bad frame length")
        return kind, await reader.readexactly(length - 1)

    async def _reply(self, writer: asyncio.StreamWriter, rid: Any, *,
                     error: tuple[str, str] | None = None, **fields: Any) -> None:
        msg: dict[str, Any] = {"type": "reply", "id": rid, "ok": error is None, **fields}
        if error is not None:
            msg["error"] = {"type": error[0], "message": error[1]}
        writer.write(P.control(msg))
        await writer.drain()

    async def _handshake(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter,
                         nonce: str) -> bool:
        got = await asyncio.wait_for(self._read_frame(reader), timeout=10)
        if got is None:
            return False
        try:
            msg = orjson.loads(got[1])
        except orjson.JSONDecodeError:
            msg = {}
        rid = msg.get("id")
        if msg.get("cmd") != "hello":
            await self._reply(writer, rid, error=("bad-request", "expected hello first"))
            return False
        if msg.get("version") != P.VERSION:
            await self._reply(writer, rid, error=(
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
                await self._reply(writer, rid, error=("auth-failed", "authentication failed: "
                                                      "wrong or missing token"))
                self.log("refused a client: authentication failed")
                return False
            extra["proof"] = P.auth_proof(self.token, nonce, cnonce, "server")
        await self._reply(writer, rid, protocol=P.PROTOCOL, version=P.VERSION, **extra)
        return True

    async def _dispatch(self, writer: asyncio.StreamWriter, payload: bytes) -> None:
        try:
            msg = orjson.loads(payload)
            if not isinstance(msg, dict):
                raise RequestError("bad-request", "a control message is a JSON object")
        except orjson.JSONDecodeError:
            await self._reply(writer, None, error=("bad-request", "not JSON"))
            return
        rid = msg.get("id")
        cmd = msg.get("cmd")
        try:
            handler = {"configure": self._configure, "arm": self._arm, "start": self._start,
                       "stop": self._stop, "status": self._status,
                       "heartbeat": self._heartbeat, "resume": self._resume}.get(str(cmd))
            if handler is None:
                raise RequestError("bad-request", f"unknown command {cmd!r}")
            fields = await handler(writer, msg)
            await self._reply(writer, rid, **fields)
        except RequestError as err:
            await self._reply(writer, rid, error=(err.kind, str(err)))
        if self.trial is not None:
            self.trial.last_heartbeat = time.monotonic()

    # --- commands --------------------------------------------------------------------------

    def _need(self, states: tuple[str, ...]) -> Trial:
        if self.trial is None or self.trial.state not in states:
            now = self.trial.state if self.trial else "idle"
            raise RequestError("wrong-state", f"the rig is {now}; this needs "
                               f"{' or '.join(states)}")
        return self.trial

    async def _configure(self, writer: asyncio.StreamWriter, msg: dict[str, Any]
                         ) -> dict[str, Any]:
        if self.trial is not None and self.trial.state in ("armed", "running"):
            raise RequestError("wrong-state", f"a trial is {self.trial.state}; stop it first")
        spec = msg.get("trial")
        if not isinstance(spec, dict):
            raise RequestError("bad-request", "configure needs a trial object")
        experiment = spec.get("experiment", "visual-servo")
        if experiment not in EXPERIMENTS:
            raise RequestError("invalid-trial", f"experiment {experiment!r}: expected one of "
                               f"{', '.join(EXPERIMENTS)}")
        try:
            config = config_from_table(spec.get("rig_config", {}))
            controller = make_controller(config, experiment)
        except VsctlError as err:
            raise RequestError("invalid-trial", str(err)) from None
        duration = float(spec.get("duration_s") or controller.duration)
        watchdog = float(spec.get("watchdog_s", 1.0))
        if not (duration > 0 and watchdog > 0):
            raise RequestError("invalid-trial", "duration_s and watchdog_s must be positive")
        self._counter += 1
        trial_id = f"sim-{self._counter}-{P.new_nonce()[:8]}"
        self.trial = Trial(trial_id, controller, config, duration, watchdog)
        ticks = round(duration * config.rates.control_hz)
        self.log(f"configured {trial_id}: {experiment}, {duration:g} s")
        return {"trial_id": trial_id, "ticks": ticks,
                "experiment_params": {**controller.params_record(), "duration_s": duration},
                "truth": true_plant(config), "rig_config": config_to_table(config),
                "publishes_state": controller.publishes_state}

    async def _arm(self, writer: asyncio.StreamWriter, msg: dict[str, Any]) -> dict[str, Any]:
        trial = self._need(("configured",))
        trial.state = "armed"
        return {"trial_id": trial.trial_id}

    async def _start(self, writer: asyncio.StreamWriter, msg: dict[str, Any]) -> dict[str, Any]:
        trial = self._need(("armed",))
        trial.state = "running"
        trial.samples = run_trial(trial.config, trial.duration_s, trial.controller)
        fs = trial.config.rates.control_hz
        keep = int(self.buffer_s * fs) + 10
        for stream in P.STREAM_NAMES:
            trial.buffers[stream] = deque(maxlen=keep if stream != P.STREAM_EVENTS else 100000)
            trial.seq[stream] = 0
        trial.last_heartbeat = time.monotonic()
        self._sink = writer
        self._producer = asyncio.create_task(self._produce(trial))
        self.log(f"started {trial.trial_id}")
        return {"trial_id": trial.trial_id, "started_at_ns": time.time_ns()}

    async def _stop(self, writer: asyncio.StreamWriter, msg: dict[str, Any]) -> dict[str, Any]:
        trial = self._need(("configured", "armed", "running", "finished"))
        if trial.state == "running":
            trial.finished_reason = "stopped"
        elif trial.state != "finished":
            trial.state = "finished"
            trial.finished_reason = "stopped"
        return {"trial_id": trial.trial_id}

    async def _status(self, writer: asyncio.StreamWriter, msg: dict[str, Any]
                      ) -> dict[str, Any]:
        t = self.trial
        if t is None:
            return {"state": "idle"}
        return {"state": t.state, "trial_id": t.trial_id, "rig_time": t.rig_time,
                "next_seq": {str(k): v for k, v in t.seq.items()}}

    async def _heartbeat(self, writer: asyncio.StreamWriter, msg: dict[str, Any]
                         ) -> dict[str, Any]:
        return {}

    async def _resume(self, writer: asyncio.StreamWriter, msg: dict[str, Any]
                      ) -> dict[str, Any]:
        trial = self.trial
        if trial is None or trial.trial_id != msg.get("trial_id"):
            raise RequestError("unknown-trial", f"no trial {msg.get('trial_id')!r} on this rig")
        wanted = msg.get("from", {})
        resent = 0
        for stream, buf in trial.buffers.items():
            first = int(wanted.get(str(stream), 0))
            for seq, data in list(buf):
                if seq >= first:
                    writer.write(data)
                    resent += 1
        await writer.drain()
        self._sink = writer
        if trial.state == "finished":
            writer.write(self._finished_msg(trial))
        self.log(f"client resumed {trial.trial_id}: {resent} buffered samples re-sent")
        return {"trial_id": trial.trial_id, "resent": resent, "state": trial.state}

    # --- the trial -------------------------------------------------------------------------

    def _emit(self, trial: Trial, sample: Sample) -> bytes:
        stream = P.stream_of(sample)
        seq = trial.seq[stream]
        trial.seq[stream] = seq + 1
        data = P.encode_sample(stream, seq, sample)
        trial.buffers[stream].append((seq, data))
        return data

    def _finished_msg(self, trial: Trial) -> bytes:
        return P.control({"type": "trial-finished", "trial_id": trial.trial_id,
                          "reason": trial.finished_reason or "complete",
                          "next_seq": {str(k): v for k, v in trial.seq.items()}})

    async def _produce(self, trial: Trial) -> None:
        assert trial.samples is not None
        wall0 = time.monotonic()
        batch = 20
        try:
            while True:
                out: list[bytes] = []
                ended = False
                for _ in range(batch * 4):
                    try:
                        sample = next(trial.samples)
                    except StopIteration:
                        ended = True
                        break
                    if isinstance(sample, Event):
                        trial.rig_time = max(trial.rig_time, sample.t)
                    elif hasattr(sample, "t"):
                        trial.rig_time = max(trial.rig_time, float(sample.t))
                    out.append(self._emit(trial, sample))
                if time.monotonic() - trial.last_heartbeat > trial.watchdog_s:
                    out.append(self._emit(trial, Event(
                        trial.rig_time, "error", "watchdog", f"no heartbeat for "
                        f"{trial.watchdog_s:g} s: trial ended, torque zeroed")))
                    trial.finished_reason = "watchdog"
                    ended = True
                if trial.finished_reason == "stopped" and not ended:
                    out.append(self._emit(trial, Event(trial.rig_time, "warning", "stopped",
                                                       "stopped on request: torque zeroed")))
                    ended = True
                if ended and trial.finished_reason in ("watchdog", "stopped"):
                    out.append(self._emit(trial, Event(trial.rig_time, "info", "trial-end",
                                                       f"trial {trial.finished_reason}")))
                sink = self._sink
                if sink is not None and out:
                    try:
                        sink.write(b"".join(out))
                        if self.speed == "max" or sink.transport.get_write_buffer_size() > (
                                1 << 20):
                            await sink.drain()
                    except (ConnectionError, RuntimeError):
                        self._sink = None
                if ended:
                    break
                if self.speed == "1":
                    lag = trial.rig_time - (time.monotonic() - wall0)
                    await asyncio.sleep(max(lag, 0.0) if lag > 0.002 else 0)
                else:
                    await asyncio.sleep(0)
        finally:
            if trial.samples is not None:
                trial.samples.close()  # the simulated drives get zero torque from here on
            trial.state = "finished"
            trial.finished_reason = trial.finished_reason or "complete"
            self.log(f"{trial.trial_id} finished ({trial.finished_reason}) at rig time "
                     f"{trial.rig_time:.3f} s")
            sink = self._sink
            if sink is not None:
                with contextlib.suppress(ConnectionError, RuntimeError):
                    sink.write(self._finished_msg(trial))
                    await sink.drain()
