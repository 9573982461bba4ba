"""What a command reads of a log: topics (``--topics``) and a rig-time window (``--from/--to``,
their syntax in docs/cli.md, *Reading part of a log*).

A :class:`Selection` is what the user asked for, before the log is opened; the reader turns it
into a :class:`Window` once it knows the trial (its events, its end, its PD initialisation).
Times are rig time in seconds from the trial start; the window is closed, ``from ≤ t ≤ to``,
and must lie inside the trial.
"""

from __future__ import annotations

import fnmatch
import math
import re
from collections.abc import Container, Iterable, Sequence
from dataclasses import dataclass

from vsctl.errors import ConfigError, LogError

NAMED = ("start", "end", "pd-end")
_OFFSET = re.compile(r"^(?P<name>[A-Za-z][A-Za-z0-9_.-]*?)(?P<off>[+-](?:\d+\.?\d*|\.\d+))?$")


@dataclass(frozen=True)
class TimeSpec:
    """One end of the window as given: ``anchor`` None means seconds from the trial start."""

    option: str  # "--from" or "--to", named in errors
    text: str
    anchor: str | None
    offset_s: float

    def shown(self) -> str:
        return f"{self.option} {self.text}"


def parse_time(option: str, text: str) -> TimeSpec:
    """``12.5``, ``end``, ``end-10``, ``pd-end+2`` or an event code; ConfigError otherwise."""
    value = text.strip()
    try:
        seconds = float(value)
    except ValueError:
        pass
    else:
        if not math.isfinite(seconds):
            raise ConfigError(f"{option} {text}: expected a finite number of seconds")
        return TimeSpec(option, text, None, seconds)
    m = _OFFSET.match(value)
    if m is None:
        raise ConfigError(f"{option} {text}: expected seconds from the trial start, or start, "
                          "end, pd-end or an event code, with an optional +S/-S offset")
    return TimeSpec(option, text, m["name"], float(m["off"]) if m["off"] else 0.0)


def split_globs(values: Iterable[str]) -> tuple[str, ...]:
    """``--topics`` values: repeatable, each a comma-separated list of globs."""
    out: list[str] = []
    for value in values:
        for part in value.split(","):
            part = part.strip()
            if not part:
                raise ConfigError(f"--topics {value!r}: an empty topic pattern")
            out.append(part)
    return tuple(dict.fromkeys(out))


@dataclass(frozen=True)
class Selection:
    """Topic globs (empty: every topic) and the window's two ends (None: the trial's)."""

    topics: tuple[str, ...] = ()
    start: TimeSpec | None = None
    end: TimeSpec | None = None

    @property
    def windowed(self) -> bool:
        return self.start is not None or self.end is not None

    @property
    def everything(self) -> bool:
        return not self.topics and not self.windowed

    def matching(self, available: Sequence[str], path: str,
                 among: Container[str] | None = None) -> set[str]:
        """The topics of the log the globs select (those ``among`` only, when given);
        LogError for a glob that selects none."""
        chosen: set[str] = set() if self.topics else set(available)
        for glob in self.topics:
            hits = fnmatch.filter(available, glob)
            if not hits:
                raise LogError(f"{path}: --topics {glob}: matches no topic of the log (it has "
                               f"{', '.join(sorted(available))})")
            chosen.update(hits)
        return chosen if among is None else {t for t in chosen if t in among}


def selection(topics: Iterable[str] = (), start: str | None = None,
              end: str | None = None) -> Selection:
    """A Selection from the command line's strings (ConfigError for a malformed one)."""
    return Selection(split_globs(topics), None if start is None else parse_time("--from", start),
                     None if end is None else parse_time("--to", end))


@dataclass(frozen=True)
class Window:
    """The resolved window, rig time in seconds from the trial start (closed at both ends)."""

    from_s: float
    to_s: float
    trial_end_s: float
    from_text: str = "start"
    to_text: str = "end"

    @property
    def from_start(self) -> bool:
        """The window begins at the trial's first tick."""
        return self.from_s <= 0.0

    @property
    def to_end(self) -> bool:
        return self.to_s >= self.trial_end_s

    @property
    def whole(self) -> bool:
        return self.from_start and self.to_end

    @property
    def duration_s(self) -> float:
        return self.to_s - self.from_s

    def label(self) -> str:
        return (f"{self.from_s:.3f}–{self.to_s:.3f} s of a {self.trial_end_s:.3f} s trial "
                f"(--from {self.from_text} --to {self.to_text})")

    def as_dict(self) -> dict[str, object]:
        return {"from_s": self.from_s, "to_s": self.to_s, "trial_end_s": self.trial_end_s,
                "from": self.from_text, "to": self.to_text}


@dataclass(frozen=True)
class TrialTimes:
    """What a window is resolved against: the trial's end, its events, its PD phase."""

    end_s: float
    events: tuple[tuple[float, str], ...]  # (t, code) in time order
    pd_end_s: float | None  # None: not a visual-servo trial
    experiment: str


def resolve(sel: Selection, times: TrialTimes, path: str) -> Window:
    """The window of ``sel`` on this trial; LogError for a name the log does not have, an
    empty window or one reaching outside the trial."""
    a = 0.0 if sel.start is None else _at(sel.start, times, path)
    b = times.end_s if sel.end is None else _at(sel.end, times, path)
    shown_a = sel.start.shown() if sel.start else "the trial start"
    shown_b = sel.end.shown() if sel.end else "the trial end"
    if a < 0.0:
        raise LogError(f"{path}: {shown_a} is {a:.3f} s, before the trial start (0 s)")
    if a >= times.end_s:
        raise LogError(f"{path}: {shown_a} is {a:.3f} s, not before the trial's end "
                       f"({times.end_s:.3f} s)")
    if b > times.end_s + 1e-9:
        raise LogError(f"{path}: {shown_b} is {b:.3f} s, after the trial's end "
                       f"({times.end_s:.3f} s)")
    if a >= b:
        raise LogError(f"{path}: the window is empty: {shown_a} ({a:.3f} s) is not before "
                       f"{shown_b} ({b:.3f} s)")
    return Window(a, min(b, times.end_s), times.end_s,
                  sel.start.text if sel.start else "start", sel.end.text if sel.end else "end")


def _at(spec: TimeSpec, times: TrialTimes, path: str) -> float:
    if spec.anchor is None:
        return spec.offset_s
    name = spec.anchor
    if name in ("start", "end"):
        base = 0.0 if name == "start" else times.end_s
    elif name == "pd-end":
        if times.pd_end_s is None:
            raise LogError(f"{path}: {spec.shown()}: a {times.experiment} trial has no PD "
                           "initialisation (pd-end is for visual-servo trials)")
        base = times.pd_end_s
    else:
        hits = [t for t, code in times.events if code == name]
        if not hits:
            codes = sorted({code for _, code in times.events})
            raise LogError(f"{path}: {spec.shown()}: no event {name!r} in the log (names: "
                           f"{', '.join([*NAMED, *codes])})")
        base = hits[0]
    return base + spec.offset_s
