"""``vsctl info``: what a log holds, how complete it is, and how well the trial tracked."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from vsctl.analysis.torque_terms import TorqueTerms
from vsctl.analysis.tracking import TrackingSummary, tracking_summary
from vsctl.errors import VsctlError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog, group_events
from vsctl.logio.select import Window

NS = 1_000_000_000


@dataclass(frozen=True)
class TopicInfo:
    topic: str
    schema: str
    count: int
    rate_hz: float | None
    gaps: int  # missing sequence numbers
    first_s: float | None
    last_s: float | None


@dataclass(frozen=True)
class LogInfo:
    path: str
    format: str
    library: str
    experiment: str
    source: str
    rig_id: str
    started_at: str
    duration_s: float
    complete: bool
    damage: str | None
    topics: list[TopicInfo]
    events_by_level: dict[str, int]
    tracking: TrackingSummary | None
    tracking_unavailable: str | None
    torque_terms: TorqueTerms | None
    torque_terms_unavailable: str | None
    # every event in time order: (rig time in s, level, code, text)
    events: tuple[tuple[float, str, str, str], ...] = ()
    window: Window | None = None  # the rig-time window read (None: the whole trial)
    selected: tuple[str, ...] | None = None  # the topics read (None: every topic)
    chunks_read: int = 0  # decompressed and checked
    chunks_total: int | None = None  # in the file, from its summary (None: unknown)
    chunks_skipped: int = 0  # not decompressed: outside the selection
    read_note: str | None = None  # why a selective read read more than it needed

    def as_dict(self) -> dict[str, Any]:
        return {
            "path": self.path, "format": self.format, "library": self.library,
            "experiment": self.experiment, "source": self.source, "rig_id": self.rig_id,
            "started_at": self.started_at, "duration_s": self.duration_s,
            "complete": self.complete, "damage": self.damage,
            "topics": {t.topic: {"schema": t.schema, "count": t.count, "rate_hz": t.rate_hz,
                                 "gaps": t.gaps, "first_s": t.first_s, "last_s": t.last_s}
                       for t in self.topics},
            "events": self.events_by_level,
            "event_list": [{"t": t, "level": level, "code": code, "text": text}
                           for t, level, code, text in self.events],
            "tracking": self.tracking.as_dict() if self.tracking else None,
            "tracking_unavailable": self.tracking_unavailable,
            "torque_terms": (self.torque_terms.as_dict() if self.torque_terms is not None
                             else {"determined": False, "why": self.torque_terms_unavailable}),
            "read": {"window": self.window.as_dict() if self.window else None,
                     "topics": list(self.selected) if self.selected is not None else None,
                     "chunks_read": self.chunks_read, "chunks_total": self.chunks_total,
                     "chunks_skipped": self.chunks_skipped, "note": self.read_note},
        }


def _topic_info(log: TrialLog, topic: str) -> TopicInfo:
    ch = log.channels[topic]
    n = len(ch)
    if n == 0:
        return TopicInfo(topic, ch.schema_name, 0, None, 0, None, None)
    t0 = log.t0_ns
    first = (int(ch.publish_time[0]) - t0) / NS
    last = (int(ch.publish_time[-1]) - t0) / NS
    span = last - first
    rate = (n - 1) / span if n > 1 and span > 0 else None
    seq = ch.sequence
    gaps = int(seq[-1] - seq[0] + 1 - len(np.unique(seq)))
    return TopicInfo(topic, ch.schema_name, n, rate, gaps, first, last)


def log_info(log: TrialLog, *,
             torque_terms: TorqueTerms | Callable[[TrialLog], TorqueTerms]) -> LogInfo:
    """What ``log`` holds. ``torque_terms``: the terms of its open-loop replay with its own
    configuration when the caller has them (:attr:`vsctl.replay.OpenLoopResult.terms`, so
    that the replay does not run twice), or the function that replays a log for them
    (:func:`vsctl.replay.torque_terms`), called for a visual-servo log read from its start; a
    :class:`VsctlError` it raises is why the terms are not determined."""
    topics = [_topic_info(log, t) for t in sorted(log.channels)]
    enc = log.channels.get(S.TOPIC_ENCODER)
    if enc is not None and len(enc):
        fs = float(log.rig_config_table.get("rates", {}).get("control_hz", 1000.0))
        duration = len(enc) / fs
    else:
        duration = max((t.last_s or 0.0 for t in topics), default=0.0)
    if log.window is not None:
        duration = log.window.duration_s
    tracking: TrackingSummary | None = None
    terms: TorqueTerms | None = torque_terms if isinstance(torque_terms, TorqueTerms) else None
    why: str | None = None
    terms_why: str | None = None
    if log.experiment == "visual-servo":
        try:
            tracking = tracking_summary(log)
        except VsctlError as err:
            why = str(err)
        if terms is None and not log.from_start:
            assert log.window is not None
            terms_why = (f"the open-loop replay runs the controller from the trial's first "
                         f"tick, and the window starts at {log.window.from_s:.3f} s")
        elif terms is None:  # else the caller's replay of this log, not run twice
            assert callable(torque_terms)
            try:
                terms = torque_terms(log)  # runs the controller
            except VsctlError as err:
                terms_why = str(err)
    else:
        why = f"experiment {log.experiment!r} is not a visual-servo trial"
        terms_why = why
    m = log.metadata
    q = log.quality
    return LogInfo(str(log.path), m.get("format", ""), log.library, log.experiment, log.source,
                   m.get("rig_id", ""), m.get("started_at", ""), duration, log.complete,
                   log.damage, topics, group_events(log.events()), tracking, why, terms,
                   terms_why, events=tuple(
                       (float(e.get("t", 0.0)), str(e.get("level", "?")), str(e.get("code", "")),
                        str(e.get("text", ""))) for e in log.events()),
                   window=log.window,
                   selected=None if log.selected is None else tuple(sorted(log.selected)),
                   chunks_read=q.chunks_read, chunks_total=q.chunks_expected,
                   chunks_skipped=q.chunks_skipped, read_note=q.selection_note)
