"""A trial on the simulated rig, run in its own thread, apart from the network.

The runner steps :func:`vsctl.sim.log_blocks.run_trial` (set-up included: imports, filter design),
paces it in real time (``speed="1"``) or as fast as the client reads (``speed="max"``), encodes
every sample once and appends it to a ring holding the last ``buffer_s`` seconds of rig time.
Connections read that ring at their own pace (:class:`Cursor`); the runner never waits on a
connection at real-time pace, and at ``--speed max`` waits for a client only while that client
makes progress (no progress for ``watchdog_s``: it carries on). A client more than ``buffer_s``
behind loses the samples that left the ring; they are counted (``dropped``).

The trial ends when the plant's run ends ("complete", or "joint-limit" when the rig's limit
stop fired), or at once when :meth:`TrialRun.request_end` is called from any thread
("watchdog", "stopped", "shutdown"): the runner checks before every sample, closes the trial
(the simulated drives get no torque from then on: ``torque`` reads zero) and appends the
``watchdog``/``stopped`` and ``trial-end`` events.
"""

from __future__ import annotations

import contextlib
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from vsctl.riglink import protocol as P
from vsctl.samples import Event, TorqueSample
from vsctl.sim.log_blocks import run_trial

Notify = Callable[[], None]
Log = Callable[[str], None]
PACE_S = 0.002  # real-time pacing granularity: the runner publishes at least this often
MAX_AHEAD = 4000  # --speed max: entries the runner may be ahead of a progressing client
END_REASONS = ("complete", "joint-limit", "watchdog", "stopped", "shutdown", "error")


@dataclass
class Cursor:
    """One connection's reading position in the ring: ``index`` is the next global entry;
    entries of a stream with ``seq < skip_below[stream]`` are not sent (the client has them)."""

    index: int
    skip_below: dict[int, int] = field(default_factory=dict)
    dropped: int = 0  # entries that left the ring before this connection read them


class TrialRun:
    def __init__(self, trial_id: str, controller: Any, config: Any, duration_s: float,
                 watchdog_s: float, *, speed: str, buffer_s: float, notify: Notify,
                 log: Log, setup_stall_s: float = 0.0) -> None:
        self.trial_id, self.controller, self.config = trial_id, controller, config
        self.duration_s, self.watchdog_s = duration_s, watchdog_s
        self.speed, self.buffer_s = speed, buffer_s
        self.notify, self.log = notify, log
        self.setup_stall_s = setup_stall_s  # test hook: a slow trial set-up
        self.state = "configured"  # configured, armed, running, finished
        self.finished_reason: str | None = None
        self.rig_time = 0.0
        self.torque: tuple[float, float] = (0.0, 0.0)  # the command the drives hold now
        self.seq: dict[int, int] = {s: 0 for s in P.STREAM_NAMES}
        self.dropped = 0
        self._lock = threading.Lock()
        self._entries: list[tuple[int, int, bytes]] = []  # (stream, seq, frame)
        self._base = 0  # global index of _entries[0]
        self._marks: list[tuple[float, int]] = []  # (rig time, global end index) per batch
        self._end_request: str | None = None
        self._wake = threading.Event()
        self._consumed = 0  # furthest global index any connection has read
        self._progress = threading.Event()
        self._seen, self._since = 0, time.monotonic()  # the client's progress, for max speed
        self._thread: threading.Thread | None = None

    # --- control, from any thread --------------------------------------------------------

    def start(self) -> None:
        self.state = "running"
        self._thread = threading.Thread(target=self._run, name=f"vsctl-trial-{self.trial_id}",
                                        daemon=True)
        self._thread.start()

    def request_end(self, reason: str) -> None:
        """End the trial now (torque to zero). A later request does not change the reason."""
        if self._end_request is None:
            self._end_request = reason
        if self.state in ("configured", "armed"):
            self.state = "finished"
            self.finished_reason = reason
        self._wake.set()

    def join(self, timeout: float) -> None:
        if self._thread is not None:
            self._thread.join(timeout)

    @property
    def total(self) -> int:
        return self._base + len(self._entries)

    # --- reading, from the network side --------------------------------------------------

    def cursor_from(self, wanted: dict[int, int]) -> tuple[Cursor, int]:
        """A cursor re-sending every buffered sample with ``seq >= wanted[stream]``, and how
        many entries that is."""
        with self._lock:
            resent = sum(1 for stream, seq, _ in self._entries if seq >= wanted.get(stream, 0))
            return Cursor(self._base, dict(wanted)), resent

    def cursor_live(self) -> Cursor:
        with self._lock:
            return Cursor(self._base)

    def take(self, cursor: Cursor, max_bytes: int) -> bytes:
        """The frames after ``cursor`` (at most about ``max_bytes``), advancing it."""
        out: list[bytes] = []
        size = 0
        with self._lock:
            if cursor.index < self._base:
                cursor.dropped += self._base - cursor.index
                self.dropped += self._base - cursor.index
                cursor.index = self._base
            i = cursor.index - self._base
            n = len(self._entries)
            skip = cursor.skip_below
            while i < n and size < max_bytes:
                stream, seq, data = self._entries[i]
                i += 1
                if skip and seq < skip.get(stream, 0):
                    continue
                out.append(data)
                size += len(data)
            cursor.index = self._base + i
            if cursor.index > self._consumed:
                self._consumed = cursor.index
                self._progress.set()
        return b"".join(out)

    def at_end(self, cursor: Cursor) -> bool:
        return self.state == "finished" and cursor.index >= self.total

    # --- the trial thread ----------------------------------------------------------------

    def _append(self, batch: list[tuple[int, int, bytes]]) -> None:
        with self._lock:
            self._entries.extend(batch)
            self._marks.append((self.rig_time, self._base + len(self._entries)))
            horizon = self.rig_time - self.buffer_s
            if self._marks[0][0] < horizon - 1.0:  # trim about once a second of rig time
                cut = 0
                while cut < len(self._marks) and self._marks[cut][0] < horizon:
                    cut += 1
                end = self._marks[cut - 1][1]
                del self._entries[:end - self._base]
                del self._marks[:cut]
                self._base = end
        self.notify()

    def _encode(self, sample: Any) -> tuple[int, int, bytes]:
        stream = P.stream_of(sample)
        seq = self.seq[stream]
        self.seq[stream] = seq + 1
        return stream, seq, P.encode_sample(stream, seq, sample)

    def _wait_for_client(self) -> None:
        """--speed max: wait while a client that makes progress is far behind; one that has
        made none for ``watchdog_s`` is not waited for."""
        while self._end_request is None and self.total - self._consumed > MAX_AHEAD:
            now = time.monotonic()
            if self._consumed != self._seen:
                self._seen, self._since = self._consumed, now
            elif now - self._since > self.watchdog_s:
                return
            self._progress.wait(0.05)
            self._progress.clear()

    def _run(self) -> None:
        batch: list[tuple[int, int, bytes]] = []
        reason = "complete"
        samples = None
        ran_out = False
        try:
            began = time.monotonic()
            if self.setup_stall_s > 0:
                self._wake.wait(self.setup_stall_s)
            samples = run_trial(self.config, self.duration_s, self.controller)
            wall0: float | None = None
            next_pace = PACE_S
            for sample in samples:  # the first step sets the trial up
                if self._end_request is not None:
                    break
                t = float(sample.t)
                if t > self.rig_time:
                    self.rig_time = t
                if isinstance(sample, TorqueSample):
                    self.torque = sample.tau
                elif isinstance(sample, Event) and sample.code == "joint-limit":
                    reason = "joint-limit"
                batch.append(self._encode(sample))
                if wall0 is None:
                    wall0 = time.monotonic()  # rig time 0: the trial is set up
                    self.log(f"{self.trial_id}: set up in {wall0 - began:.2f} s")
                if self.rig_time >= next_pace:
                    next_pace = self.rig_time + PACE_S
                    self._append(batch)
                    batch = []
                    if self.speed == "1":
                        lag = self.rig_time - (time.monotonic() - wall0)
                        if lag > PACE_S:
                            self._wake.wait(lag)
                    else:
                        self._wait_for_client()
            else:
                ran_out = True  # the plant's run ended by itself, with its trial-end event
        except Exception:  # a bug in the simulation: end the trial, say so, keep serving
            reason = "error"
            self.log(f"{self.trial_id}: the simulation failed:\n{traceback.format_exc()}")
        finally:
            if samples is not None:
                with contextlib.suppress(Exception):
                    samples.close()  # the simulated drives get zero torque from here on
            self.torque = (0.0, 0.0)
            if not ran_out and reason != "error":
                reason = self._end_request or reason
            self._finish(batch, reason, ran_out)

    def _finish(self, batch: list[tuple[int, int, bytes]], reason: str, ran_out: bool) -> None:
        t = self.rig_time
        if reason == "watchdog":
            batch.append(self._encode(Event(t, "error", "watchdog", f"no request from the "
                                            f"client for {self.watchdog_s:g} s: trial ended, "
                                            "torque zeroed", {"watchdog_s": self.watchdog_s})))
        elif reason in ("stopped", "shutdown"):
            batch.append(self._encode(Event(t, "warning", "stopped", f"{reason} on request: "
                                            "torque zeroed")))
        elif reason == "error":
            batch.append(self._encode(Event(t, "error", "rig-error", "the simulation failed: "
                                            "trial ended, torque zeroed")))
        if not ran_out:
            batch.append(self._encode(Event(t, "info", "trial-end", f"trial {reason}",
                                            {"reason": reason, "tau": [0.0, 0.0]})))
        self.finished_reason = reason
        self._append(batch)
        self.state = "finished"
        self.log(f"{self.trial_id} finished ({reason}) at rig time {t:.3f} s")
        self.notify()
