"""``vsctl record``: run a trial on a rig (real, or the built-in simulated one) and write it.

The recorder validates the trial before anything moves, configures, arms and starts it, writes
each poll's messages as one block into ``OUT.partial`` (``OUT`` once the trial ends), resumes a
lost link, and stops the trial on the rig on SIGINT/SIGTERM or a file that cannot be written.
What it reports, and its exit codes: docs/rig-protocol.md ("What ``vsctl record`` reports").
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import orjson

from vsctl.config.load import config_to_table
from vsctl.config.schema import RigConfig
from vsctl.control.trajectory import circle_from_config, desired_image
from vsctl.control.trial import make_controller
from vsctl.errors import OutputExistsError, VsctlError
from vsctl.logio import schemas as S
from vsctl.logio.clock import remap_rig_clock
from vsctl.logio.reader import scan
from vsctl.logio.writer import LogWriter, TrialMetadata, sample_message
from vsctl.outputs import check_output
from vsctl.riglink import protocol as P
from vsctl.riglink.client import RigClient
from vsctl.riglink.server import SimRigDaemon
from vsctl.samples import Event, Received, TickBlock

if TYPE_CHECKING:
    from vsctl.live.server import LiveView
    from vsctl.progress import Task

HEARTBEAT_S = 0.25
RECONNECT_S = 5.0  # beyond the watchdog time: how long the recorder tries to reconnect
WATCHDOG_S = 2.0
INACTIVITY_S = 3.0  # nothing for max(this, 2 × watchdog_s), not even a reply: link lost
CONNECT_TIMEOUT_S = 3.0  # for the rig to accept a connection and answer its handshake
REPLY_TIMEOUT_S = 5.0  # for the rig's reply to a command (configure, arm, start, resume, stop)
TIMEOUT_RANGE_S = (0.1, 600.0)  # what --connect-timeout and --reply-timeout accept

WHY = {"watchdog": "the rig's watchdog ended the trial (no request from this recorder for "
                   "{watchdog_s:g} s; torque zeroed)",
       "stopped": "the trial was stopped on the rig (not by this recorder)",
       "interrupted": "interrupted by {signal}: the trial was stopped on the rig",
       "stop-unconfirmed": "interrupted by {signal}, but the rig did not confirm the stop "
                           "within {reply_s:g} s (its watchdog ends the trial)",
       "link-lost": "the link to the rig was lost and not regained within {reconnect_s:g} s",
       "joint-limit": "the rig's limit stop (a joint's angle or speed limit) ended the trial "
                      "(torque zeroed)",
       "shutdown": "the rig daemon shut down during the trial",
       "error": "the rig reported a failure and ended the trial (torque zeroed)",
       "write-failed": "{write}: the trial was stopped on the rig",
       "write-failed-unconfirmed": "{write}: the trial was stopped on the rig, but the rig "
                                   "did not confirm the stop within {reply_s:g} s (its "
                                   "watchdog ends the trial)",
       "write-failed-late": "{write}; the trial had ended ({ended})"}
WRITE_FAILED = ("write-failed", "write-failed-unconfirmed", "write-failed-late")


@dataclass
class RecordResult:
    path: Path
    counts: dict[str, int]
    lost: int  # produced by the rig, never received
    reason: str  # complete, or a key of WHY (or a reason the rig named)
    reconnects: int
    wall_s: float
    lost_by_stream: dict[str, int] = field(default_factory=dict)
    planned_ticks: int = 0
    produced_ticks: int | None = None  # None: the rig never said (it never finished the trial)
    received_ticks: int = 0
    rig_time: float = 0.0
    planned_s: float = 0.0
    detail: dict[str, Any] = field(default_factory=dict)
    program: str = "vsctl"  # the command as the user typed it, for the hint they copy

    @property
    def exit_code(self) -> int:
        if self.reason != "complete":
            return 1
        return 3 if self.lost else 0

    def outcome(self) -> str:
        """One line on what happened to the trial when it did not complete ('' if it did)."""
        if self.reason == "complete":
            return ""
        why = WHY.get(self.reason, f"the trial ended: {self.reason}").format(**self.detail)
        if self.produced_ticks is None:
            made = (f"the rig did not say how many of the {self.planned_ticks} planned ticks it "
                    "produced")
        else:
            made = (f"{self.planned_ticks - self.produced_ticks} of {self.planned_ticks} "
                    "planned ticks never produced")
        lost = f", {self.lost} samples lost in transit" if self.lost else ""
        said = f"{why} at rig time {self.rig_time:.2f} s of {self.planned_s:g} s: {made}{lost}"
        if self.reason in WRITE_FAILED:
            return (f"{said}; {self.path} keeps {self.received_ticks} ticks (salvage them with "
                    f"`{self.program} recover {self.path} -o FILE`)")
        return f"{said}; {self.path} keeps the {self.received_ticks} ticks that arrived"


@contextlib.contextmanager
def _in_process_rig(speed: str) -> Iterator[int]:
    """The simulated daemon on an ephemeral loopback port, served by a thread; yields its port."""
    loop = asyncio.new_event_loop()
    daemon = SimRigDaemon("127.0.0.1", 0, speed)
    thread = threading.Thread(target=loop.run_forever, name="vsctl-sim-rig", daemon=True)
    thread.start()
    port = asyncio.run_coroutine_threadsafe(daemon.start(), loop).result(10)
    try:
        yield port
    finally:
        async def shutdown() -> None:
            await daemon.close()
            loop.stop()

        asyncio.run_coroutine_threadsafe(shutdown(), loop)
        thread.join(5)
        if not loop.is_running():
            loop.close()


class Recorder:
    def __init__(self, config: RigConfig, experiment: str, duration_s: float | None,
                 out: Path, *, rig: tuple[str, int] | None, token: bytes | None, arm: bool,
                 confirm: Callable[[str], bool] | None, speed: str = "1",
                 progress: Task | None = None,
                 rig_toml: str | None = None, force: bool = False,
                 watchdog_s: float = WATCHDOG_S, live: LiveView | None = None,
                 open_output: Callable[[Path], IO[bytes]] | None = None,
                 program: str = "vsctl", connect_timeout_s: float = CONNECT_TIMEOUT_S,
                 reply_timeout_s: float = REPLY_TIMEOUT_S) -> None:
        self.config, self.experiment, self.out = config, experiment, out
        self.program = program  # the command as the user typed it, named in hints
        self.rig, self.token, self.arm, self.confirm = rig, token, arm, confirm
        self.speed, self.rig_toml = speed, rig_toml
        self.progress = progress  # told the rig seconds, samples and losses as they arrive
        self.live = live  # each sample is also served there as it is written (--live)
        # how OUT.partial is opened (a test gives a stream whose disk fills up)
        self.open_output = open_output or (lambda path: open(path, "wb"))  # noqa: SIM115
        self.write_error: OSError | None = None  # the file stopped being writable
        # validate the trial before anything moves: configuration, experiment plan, limits
        controller = make_controller(config, experiment)
        self.duration = controller.duration if duration_s is None else duration_s
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise VsctlError(f"--duration {duration_s}: expected a positive length in s")
        if progress is not None:
            progress.set_total(self.duration)
        for option, value, (low, high), see in (
                ("--watchdog", watchdog_s, P.WATCHDOG_RANGE_S, " (docs/rig-protocol.md, Watchdog)"),
                ("--connect-timeout", connect_timeout_s, TIMEOUT_RANGE_S, ""),
                ("--reply-timeout", reply_timeout_s, TIMEOUT_RANGE_S, "")):
            if not (math.isfinite(value) and low <= value <= high):
                raise VsctlError(f"{option} {value:g}: expected {low:g} to {high:g} s{see}")
        self.watchdog_s = watchdog_s
        self.connect_timeout_s, self.reply_timeout_s = connect_timeout_s, reply_timeout_s
        self.reconnect_s = RECONNECT_S + watchdog_s
        self.inactivity_s = max(INACTIVITY_S, 2 * watchdog_s)
        check_output(out, force)
        self.partial = out.with_name(out.name + ".partial")
        if self.partial.exists() and not force:
            raise OutputExistsError(f"{self.partial}: exists and may hold an interrupted "
                                    f"recording; salvage it with `{program} recover "
                                    f"{self.partial} -o FILE`, or pass --force to overwrite "
                                    "it")
        self.expected: dict[int, int] = {}
        self.lost: dict[int, int] = {}
        self.finished: dict[str, Any] | None = None
        self.writer: LogWriter | None = None
        self.arrived: list[Received] = []  # received, not yet handed to the writer
        self.samples = 0
        self.reported_s = 0.0  # rig seconds told to ``progress``
        self.rig_time = 0.0
        self.last_pixel_error: float | None = None
        self.stop_requested = False
        self.stop_signal = ""
        self.trial_id = ""
        self.secret = ""
        self.planned_ticks = 0
        self.reconnects = 0
        self._circle = circle_from_config(config) if experiment == "visual-servo" else None

    # --- callbacks from the client -------------------------------------------------------

    def _on_data(self, stream: int, seq: int, t: float, obj: dict[str, Any],
                 raw: bytes | None) -> None:
        expected = self.expected.get(stream, 0)
        if seq < expected:
            return  # already written (overlap of a resume)
        if seq > expected:
            gap = seq - expected
            self.lost[stream] = self.lost.get(stream, 0) + gap
            self._recorder_event("warning", "samples-lost", f"{gap} {P.STREAM_NAMES[stream]} "
                                 f"samples lost (sequence {expected}–{seq - 1})",
                                 {"stream": P.STREAM_NAMES[stream], "first": expected,
                                  "last": seq - 1})
        self.expected[stream] = seq + 1
        topic = P.TOPIC_OF[stream]
        data = raw if raw is not None else orjson.dumps(obj)
        received_ns = time.time_ns()
        if self.write_error is None:
            # events are renumbered: the recorder adds its own to the same channel
            self.arrived.append(Received(topic, t, data, received_ns,
                                         None if stream == P.STREAM_EVENTS else seq))
        if self.live is not None:
            self.live.publish(topic, received_ns, data)
        self.samples += 1
        if t > self.rig_time:
            self.rig_time = t
        if stream == P.STREAM_CAMERA and obj["valid"] and self._circle is not None:
            xsd, _, _ = desired_image(self._circle, t)
            xs = obj["xs"]
            self.last_pixel_error = math.hypot(xs[0] - xsd[0], xs[1] - xsd[1])

    def _on_control(self, msg: dict[str, Any]) -> None:
        if msg.get("type") == "trial-finished":
            # what arrived before the message is written before the recorder knows it ended
            self._write_arrived()
            self.finished = msg

    def _recorder_event(self, level: str, code: str, text: str,
                        data: dict[str, Any] | None = None) -> None:
        if self.writer is not None and self.write_error is None:
            _, _, obj = sample_message(Event(self.rig_time, level, code, text, data))
            self.arrived.append(Received(S.TOPIC_EVENTS, self.rig_time, orjson.dumps(obj),
                                         time.time_ns()))

    def _write_arrived(self) -> None:
        """What arrived since the last call, as one block into the writer (in arrival order,
        the recorder's own events among the rig's samples)."""
        block, self.arrived = TickBlock.of(received=self.arrived), []
        if self.writer is None or self.write_error is not None or not block.received:
            return
        try:
            self.writer.take(block)
        except OSError as err:
            self._cannot_write(err)

    def _cannot_write(self, err: OSError) -> None:
        """The file stopped taking data: stop the trial on the rig now (as a signal does)."""
        self.write_error = err
        self.stop_requested = True

    # --- the session ---------------------------------------------------------------------

    def _connect(self, host: str, port: int) -> RigClient:
        return RigClient(host, port, self.token, timeout_s=self.connect_timeout_s,
                         on_data=self._on_data, on_control=self._on_control)

    def run(self) -> RecordResult:
        start = time.perf_counter()
        with contextlib.ExitStack() as stack:
            host, port = self.rig or ("127.0.0.1",
                                      stack.enter_context(_in_process_rig(self.speed)))
            client = self._connect(host, port)
            stack.callback(client.close)
            return self._session(client, host, port, start)

    def _session(self, client: RigClient, host: str, port: int, start: float) -> RecordResult:
        simulated = client.simulated
        if not simulated and not self.arm:
            question = (f"The rig at {host}:{port} ({client.rig_id}) is NOT simulated: "
                        f"start a {self.experiment} trial that moves the arm?")
            if self.confirm is None or not self.confirm(question):
                raise VsctlError(f"refusing to start the real rig at {host}:{port} without "
                                 "--arm (or a confirmation on a terminal)")
        reply = client.request({"cmd": "configure", "trial": {
            "experiment": self.experiment, "duration_s": self.duration,
            "rig_config": config_to_table(self.config), "watchdog_s": self.watchdog_s}},
            self.reply_timeout_s)
        self.trial_id = str(reply["trial_id"])
        self.secret = str(reply.get("secret", ""))
        self.planned_ticks = int(reply.get("ticks") or round(self.duration *
                                                             self.config.rates.control_hz))
        topics = [S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_CAMERA, S.TOPIC_EVENTS]
        if reply.get("publishes_state"):
            topics.append(S.TOPIC_STATE)
        truth = reply.get("truth") if simulated else None
        if truth is not None:
            topics.append(S.TOPIC_TRUTH)
        meta = TrialMetadata(self.experiment, "sim" if simulated else "rig",
                             self.config.rig.id if simulated else client.rig_id or
                             self.config.rig.id, dict(reply.get("rig_config") or
                                                     config_to_table(self.config)),
                             dict(reply.get("experiment_params", {})),
                             started_at_ns=time.time_ns())
        try:
            stream = self.open_output(self.partial)
            self.writer = LogWriter(stream, meta, rig_toml=self.rig_toml, truth=truth,
                                    topics=tuple(topics))
        except OSError as err:
            if "stream" in locals():
                with contextlib.suppress(OSError):
                    stream.close()
            raise VsctlError(f"{self.partial}: cannot be written ({err.strerror or err}): the "
                             "trial was not started") from None
        try:
            client.request({"cmd": "arm"}, self.reply_timeout_s)
            client.request({"cmd": "start"}, self.reply_timeout_s)
            reason = self._stream(client, host, port)
            self._recorder_event("info" if reason == "complete" else "error", "recording-end",
                                 f"recording ended: {reason}", {"reason": reason})
            self._write_arrived()
            if self.write_error is None:
                try:
                    self.writer.finish()
                except OSError as err:
                    self._cannot_write(err)
        finally:
            self._write_arrived()  # what arrived before a failure (nothing after the above)
            with contextlib.suppress(OSError):  # what did not reach the disk is gone anyway
                stream.close()
        if self.write_error is None:
            try:  # the rig clock, from the whole trial's arrivals (the partial kept on failure)
                remap_rig_clock(self.partial)
            except OSError as err:
                self._cannot_write(err)
        detail: dict[str, Any] = {"watchdog_s": self.watchdog_s,
                                  "reconnect_s": self.reconnect_s,
                                  "reply_s": self.reply_timeout_s,
                                  "signal": self.stop_signal or "a signal"}
        if self.write_error is None:
            os.replace(self.partial, self.out)
            path, counts = self.out, dict(self.writer.counts)
        else:  # the partial file keeps its complete chunks: what recover salvages
            path, counts = self.partial, self._kept()
            detail["write"] = (f"{self.partial}: cannot be written "
                               f"({self.write_error.strerror or self.write_error})")
            if reason not in WRITE_FAILED:  # the trial had ended when the writing failed
                reason, detail["ended"] = "write-failed-late", WHY.get(reason, reason).format(
                    **detail) if reason != "complete" else "complete"
        produced = None if self.finished is None else int(
            self.finished.get("next_seq", {}).get(str(P.STREAM_ENCODER), 0))
        return RecordResult(path, counts, sum(self.lost.values()), reason, self.reconnects,
                            time.perf_counter() - start,
                            {P.STREAM_NAMES[k]: v for k, v in self.lost.items() if v},
                            self.planned_ticks, produced, counts.get(S.TOPIC_ENCODER, 0),
                            self.rig_time, self.duration, detail, self.program)

    def _kept(self) -> dict[str, int]:
        """The messages of each channel in the partial file's complete chunks."""
        try:
            raw = scan(self.partial)
        except VsctlError:
            return {}
        return {ch.topic: len(ch) for ch in raw.channels.values()}

    def _stream(self, client: RigClient, host: str, port: int) -> str:
        """The trial streamed until it ends; SIGINT and SIGTERM stop it on the rig."""

        def on_signal(signum: int, frame: Any) -> None:
            self.stop_requested = True
            self.stop_signal = self.stop_signal or signal.Signals(signum).name

        previous = ({sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
                    if threading.current_thread() is threading.main_thread() else {})
        try:
            return self._loop(client, host, port)
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)

    def _loop(self, client: RigClient, host: str, port: int) -> str:
        last_beat = last_progress = time.monotonic()
        stop_sent = False
        stop_deadline = math.inf
        while self.finished is None:
            self._write_arrived()  # what the last poll (or the requests before) brought
            now = time.monotonic()
            try:
                if self.stop_requested and not stop_sent:
                    client.send({"cmd": "stop"})
                    stop_sent = True
                    stop_deadline = now + self.reply_timeout_s
                if now - last_beat >= HEARTBEAT_S:
                    client.send({"cmd": "heartbeat"})
                    last_beat = now
                client.pump()
                if time.monotonic() - client.last_rx > self.inactivity_s:
                    raise P.ConnectionLost(f"nothing from the rig for {self.inactivity_s:g} s")
            except P.ConnectionLost as err:
                if self.finished is not None:
                    break
                client.close()
                got = self._reconnect(host, port, str(err))
                if got is None:
                    self._count_unreceived()
                    return "link-lost"
                client = got
                continue
            if now > stop_deadline:
                self._recorder_event("error", "stop-timeout", "the rig did not confirm the "
                                     f"stop within {self.reply_timeout_s:g} s")
                return ("write-failed-unconfirmed" if self.write_error is not None
                        else "stop-unconfirmed")
            if now - last_progress >= 0.25:
                self._report()
                last_progress = now
        assert self.finished is not None
        self._count_unreceived()
        self._report()
        reason = str(self.finished.get("reason", "complete"))
        if self.write_error is not None and stop_sent and reason == "stopped":
            return "write-failed"
        return "interrupted" if stop_sent and reason == "stopped" else reason

    def _count_unreceived(self) -> None:
        """Samples the rig produced (its trial-finished ``next_seq``) that never arrived."""
        if self.finished is None:
            return
        for key, total in self.finished.get("next_seq", {}).items():
            stream = int(key)
            missing = int(total) - self.expected.get(stream, 0)
            if missing > 0 and stream != P.STREAM_EVENTS:
                self.lost[stream] = self.lost.get(stream, 0) + missing
                self._recorder_event("warning", "samples-lost", f"{missing} "
                                     f"{P.STREAM_NAMES[stream]} samples lost at the end",
                                     {"stream": P.STREAM_NAMES[stream]})

    def _reconnect(self, host: str, port: int, why: str) -> RigClient | None:
        """A new session resuming the trial, or None when the rig stays out of reach for
        ``reconnect_s`` (what arrived is kept; the rig's watchdog has zeroed the torque)."""
        self._recorder_event("warning", "connection-lost", f"connection to the rig lost: {why}")
        deadline = time.monotonic() + self.reconnect_s
        last_err = why
        while time.monotonic() < deadline:
            client = None
            try:
                client = self._connect(host, port)
                reply = client.request({"cmd": "resume", "trial_id": self.trial_id,
                                        "secret": self.secret,
                                        "from": {str(k): v for k, v in self.expected.items()}},
                                       self.reply_timeout_s)
            except (P.ConnectionLost, OSError) as err:
                if client is not None:
                    client.close()
                last_err = str(err)
                time.sleep(0.1)
                continue
            except P.ProtocolError as err:  # the rig refused: this trial cannot be resumed
                if client is None:  # the handshake was refused: not the resume
                    raise
                client.close()
                last_err = str(err)
                break
            self.reconnects += 1
            self._recorder_event("info", "resumed", f"resumed after reconnecting "
                                 f"({reply.get('resent', 0)} buffered samples re-sent)")
            return client
        self._recorder_event("error", "link-lost", f"the rig stayed out of reach for "
                             f"{self.reconnect_s:g} s ({last_err}): recording ended with what "
                             "arrived")
        return None

    def _report(self) -> None:
        if self.progress is None:
            return
        err = "—" if self.last_pixel_error is None else f"{self.last_pixel_error:.2f} px"
        self.progress.describe(f"{self.samples} samples, {sum(self.lost.values())} lost, "
                               f"pixel error {err}")
        self.progress.advance(max(0.0, self.rig_time - self.reported_s))
        self.reported_s = max(self.reported_s, self.rig_time)
