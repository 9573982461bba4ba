"""A trial on the simulated rig, run in its own thread, apart from the network.

Each of the simulated rig's blocks is encoded into frames at once and published ``PACE_S`` of
rig time at a time (paced in real time, or as fast as a progressing client reads) into a ring of
at least the last ``buffer_s`` s, which each connection reads at its own pace (:class:`Cursor`).
:meth:`TrialRun.request_end` ends the trial from any thread: zero torque, then the end events.
"""

from __future__ import annotations

import bisect
import contextlib
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vsctl.riglink import protocol as P
from vsctl.samples import Event, TickBlock
from vsctl.sim.log_blocks import trial_blocks

Notify = Callable[[], None]
Log = Callable[[str], None]
PACE_S = 0.002  # real-time pacing granularity: the runner publishes at least this often
MAX_AHEAD = 4000  # --speed max: entries the runner may be ahead of a progressing client


@dataclass
class Cursor:
    """One connection's reading position in the ring: ``index`` is the next global entry;
    entries of a stream with ``seq < skip_below[stream]`` are not sent (the client has them)."""

    index: int
    skip_below: dict[int, int] = field(default_factory=dict)
    dropped: int = 0  # entries that left the ring before this connection read them

    def keeps(self, frames: P.Frames) -> np.ndarray[Any, np.dtype[np.bool_]]:
        """Which of ``frames`` this connection is sent."""
        below = np.zeros(len(P.STREAM_NAMES) + 1, dtype=np.int64)
        for stream, seq in self.skip_below.items():
            below[stream] = min(seq, 1 << 62)
        return frames.seq >= below[frames.stream]


class TrialRun:
    def __init__(self, trial_id: str, controller: Any, config: Any, duration_s: float,
                 watchdog_s: float, *, speed: str, buffer_s: float, notify: Notify,
                 log: Log) -> None:
        self.trial_id, self.controller, self.config = trial_id, controller, config
        self.duration_s, self.watchdog_s = duration_s, watchdog_s
        self.speed, self.buffer_s = speed, buffer_s
        self.notify, self.log = notify, log
        self.state = "configured"  # configured, armed, running, finished
        self.finished_reason: str | None = None
        self.rig_time = 0.0
        self.torque: tuple[float, float] = (0.0, 0.0)  # the command the drives hold now
        self._encoder = P.BlockEncoder()
        self.seq: dict[int, int] = self._encoder.seq  # each stream's next sequence number
        self.dropped = 0
        self._lock = threading.Lock()
        self._blocks: list[P.Frames] = []  # the ring, block by block
        self._firsts: list[int] = []  # global index of each block's first entry
        self._latest: list[float] = []  # each block's latest rig time
        self._total = 0  # entries published: global indexes below this
        self._end_request: str | None = None
        self._next_pace = PACE_S  # the rig time at which the runner publishes next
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

    # --- reading, from the network side --------------------------------------------------

    def cursor_from(self, wanted: dict[int, int]) -> tuple[Cursor, int]:
        """A cursor re-sending every buffered sample with ``seq >= wanted[stream]`` (``{}``:
        every one, a new stream), and how many entries that is."""
        with self._lock:
            cursor = Cursor(self._firsts[0] if self._firsts else self._total, dict(wanted))
            resent = sum(int(np.count_nonzero(cursor.keeps(frames)[:self._total - first]))
                         for first, frames in zip(self._firsts, self._blocks, strict=True))
            return cursor, resent

    def take(self, cursor: Cursor, max_bytes: int) -> bytes:
        """The frames after ``cursor`` (at most about ``max_bytes``: the frame that reaches it
        is the last), advancing it."""
        out: list[bytes] = []
        size = 0
        with self._lock:
            base = self._firsts[0] if self._firsts else self._total
            if cursor.index < base:
                cursor.dropped += base - cursor.index
                self.dropped += base - cursor.index
                cursor.index = base
            k = bisect.bisect_right(self._firsts, cursor.index) - 1
            while 0 <= k < len(self._blocks) and cursor.index < self._total and size < max_bytes:
                first, frames = self._firsts[k], self._blocks[k]
                i, stop = cursor.index - first, min(len(frames), self._total - first)
                begin = int(frames.end[i - 1]) if i else 0
                if cursor.skip_below:
                    keep = cursor.keeps(frames)[i:stop]
                    lengths = np.diff(frames.end[i:stop], prepend=begin)
                    j = i + min(int(np.searchsorted(np.cumsum(lengths * keep), max_bytes - size)),
                                stop - i - 1)
                    n = j + 1 - i
                    data = np.frombuffer(frames.data, dtype=np.uint8,
                                         count=int(frames.end[j]) - begin, offset=begin)
                    piece = data[np.repeat(keep[:n], lengths[:n])].tobytes()
                else:
                    j = min(int(np.searchsorted(frames.end, begin + max_bytes - size, "left")),
                            stop - 1)
                    piece = frames.data[begin:int(frames.end[j])]
                out.append(piece)
                size += len(piece)
                cursor.index = first + j + 1
                k += 1
            if cursor.index > self._consumed:
                self._consumed = cursor.index
                self._progress.set()
        return b"".join(out)

    def at_end(self, cursor: Cursor) -> bool:
        return self.state == "finished" and cursor.index >= self._total

    # --- the trial thread ----------------------------------------------------------------

    def _add(self, frames: P.Frames) -> int:
        """Put a block's frames in the ring, unpublished (every frame before them is
        published, or dropped by :meth:`_unpublished`); returns the first one's index."""
        if len(frames):
            with self._lock:
                self._firsts.append(self._total)
                self._blocks.append(frames)
                self._latest.append(float(frames.t.max()))
        return self._total

    def _publish(self, upto: int) -> None:
        """Publish the ring's entries below global index ``upto``; drop the blocks wholly
        older than ``buffer_s`` of rig time."""
        with self._lock:
            self._total = upto
            horizon = self.rig_time - self.buffer_s
            while (len(self._blocks) > 1 and self._firsts[1] <= upto
                   and self._latest[0] < horizon):
                del self._blocks[0], self._firsts[0], self._latest[0]
        self.notify()

    def _unpublished(self, reason: str) -> None:
        """Drop the last block's entries that were not published: their sequence numbers go
        back to their streams."""
        with self._lock:
            if not self._blocks or self._firsts[-1] + len(self._blocks[-1]) <= self._total:
                return
            frames, kept = self._blocks[-1], self._total - self._firsts[-1]
            for stream, seq in zip(frames.stream[kept:].tolist(), frames.seq[kept:].tolist(),
                                   strict=True):
                self.seq[stream] = min(self.seq[stream], seq)
            if kept:
                self._blocks[-1] = frames.head(kept)
            else:
                del self._blocks[-1], self._firsts[-1], self._latest[-1]
        self.log(f"{self.trial_id}: {len(frames) - kept} computed samples not sent ({reason})")

    def _wait_for_client(self) -> None:
        """--speed max: wait while a client that makes progress is far behind; one that has
        made none for ``watchdog_s`` is not waited for."""
        while self._end_request is None and self._total - self._consumed > MAX_AHEAD:
            now = time.monotonic()
            if self._consumed != self._seen:
                self._seen, self._since = self._consumed, now
            elif now - self._since > self.watchdog_s:
                return
            self._progress.wait(0.05)
            self._progress.clear()

    def _play(self, frames: P.Frames, block: TickBlock, first: int, wall0: float) -> bool:
        """Publish a block's ``frames`` (global indexes from ``first``) every ``PACE_S`` of
        rig time, paced; False when an end request stopped it."""
        t = np.maximum.accumulate(np.maximum(frames.t, self.rig_time)).tolist()
        torque_at = np.flatnonzero(frames.stream == P.STREAM_TORQUE).tolist()
        tau = block.torque[:, :2].tolist()  # row r: the block's torque frame r
        i, n = 0, len(t)
        while i < n:
            if self._end_request is not None:
                return False
            j = bisect.bisect_left(t, self._next_pace, i)
            paced = j < n
            if paced:
                self._next_pace = t[j] + PACE_S
            else:  # the block ends before the next pace time: its rest is published now
                j = n - 1
            self.rig_time = t[j]
            sent = bisect.bisect_right(torque_at, j)
            if sent:
                self.torque = (tau[sent - 1][0], tau[sent - 1][1])
            self._publish(first + j + 1)
            i = j + 1
            if not paced:
                break
            if self.speed == "1":
                lag = self.rig_time - (time.monotonic() - wall0)
                if lag > PACE_S:
                    self._wake.wait(lag)
            else:
                self._wait_for_client()
        return True

    def _run(self) -> None:
        reason = "complete"
        blocks = None
        ran_out = False
        try:
            began = time.monotonic()
            blocks = trial_blocks(self.config, self.duration_s, self.controller)
            wall0: float | None = None
            for block in blocks:  # the first step sets the trial up
                if self._end_request is not None:
                    break
                frames = self._encoder.encode(block)
                first = self._add(frames)
                if wall0 is None:
                    wall0 = time.monotonic()  # rig time 0: the trial is set up
                    self.log(f"{self.trial_id}: set up in {wall0 - began:.2f} s")
                if not self._play(frames, block, first, wall0):
                    break
                if any(isinstance(s, Event) and s.code == "joint-limit"
                       for _, s in block.irregular):
                    reason = "joint-limit"
            else:
                ran_out = True  # the plant's run ended by itself, with its trial-end event
        except Exception:  # a bug in the simulation: end the trial, say so, keep serving
            reason = "error"
            self.log(f"{self.trial_id}: the simulation failed:\n{traceback.format_exc()}")
        finally:
            if blocks is not None:
                with contextlib.suppress(Exception):
                    blocks.close()  # the simulated drives get zero torque from here on
            self.torque = (0.0, 0.0)
            if not ran_out and reason != "error":
                reason = self._end_request or reason
            self._finish(reason, ran_out)

    def _finish(self, reason: str, ran_out: bool) -> None:
        self._unpublished(reason)
        t = self.rig_time
        events = []
        if reason == "watchdog":
            events.append(Event(t, "error", "watchdog", f"no request from the client for "
                                f"{self.watchdog_s:g} s: trial ended, torque zeroed",
                                {"watchdog_s": self.watchdog_s}))
        elif reason in ("stopped", "shutdown"):
            events.append(Event(t, "warning", "stopped", f"{reason} on request: torque zeroed"))
        elif reason == "error":
            events.append(Event(t, "error", "rig-error", "the simulation failed: trial ended, "
                                "torque zeroed"))
        if not ran_out:
            events.append(Event(t, "info", "trial-end", f"trial {reason}",
                                {"reason": reason, "tau": [0.0, 0.0]}))
        frames = self._encoder.encode(TickBlock.of(events))
        first = self._add(frames)
        self.finished_reason = reason
        self._publish(first + len(frames))
        self.state = "finished"
        self.log(f"{self.trial_id} finished ({reason}) at rig time {t:.3f} s")
        self.notify()
