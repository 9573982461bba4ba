"""How much of a log was read: the one damage report every reading command shows.

The reader fills a :class:`ReadQuality` for each file it reads and hands every damaged one to
:func:`notice`; the command line watches (:class:`DamageWatch`), prints one warning line per
damaged input and exits 3 (docs/log-format.md, *Damaged logs*); the library never prints.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

DAMAGED_EXIT = 3  # the ``mcap recover`` convention: the results cover only part of the input


@dataclass
class ReadQuality:
    """What one read of a log file found. ``chunks_expected`` comes from the file's summary and
    is None when the summary is missing or unreadable."""

    path: str
    footer: bool = False  # the file ends with its footer (not cut short)
    chunks_read: int = 0  # decompressed and checked (CRC, framing)
    chunks_expected: int | None = None
    chunks_skipped: int = 0  # not decompressed: no selected message can be in them
    selection_note: str | None = None  # why a selective read read more than it needed
    crc_failures: list[str] = field(default_factory=list)  # what failed, one phrase each
    problems: list[str] = field(default_factory=list)  # other damage: torn records, mismatches
    stopped_at: str | None = None  # why the read ended before the footer
    messages_read: int = 0
    seconds_read: float | None = None  # log-time span of the messages read

    @property
    def complete(self) -> bool:
        """The whole file was read and every check passed; with a selection, every chunk the
        selection needs was read (the others are covered by the data section's CRC only)."""
        return (self.footer and not self.crc_failures and not self.problems
                and self.stopped_at is None
                and (self.chunks_expected is None
                     or self.chunks_read + self.chunks_skipped == self.chunks_expected))

    def damage(self) -> str | None:
        """What is wrong with the file, as one phrase (None when complete)."""
        if self.complete:
            return None
        parts = []
        if self.stopped_at is not None:
            parts.append(f"read stopped at {self.stopped_at}")
        elif not self.footer:
            parts.append("the file ends early (no footer)")
        if self.crc_failures:
            n = len(self.crc_failures)
            listed = "; ".join(self.crc_failures[:3]) + (", …" if n > 3 else "")
            parts.append(f"{n} CRC failure{'s' if n > 1 else ''} ({listed})")
        parts.extend(self.problems[:3])
        if not parts:  # only the chunks found disagree with the summary's count
            found = self.chunks_read + self.chunks_skipped
            parts.append(f"found {found} chunk{'s' if found != 1 else ''}, the summary "
                         f"counts {self.chunks_expected}")
        return "; ".join(parts)

    def chunks_phrase(self) -> str:
        skipped = (f" ({self.chunks_skipped} not read: outside the selection)"
                   if self.chunks_skipped else "")
        if self.chunks_expected is not None:
            return f"recovered {self.chunks_read} of {self.chunks_expected} chunks{skipped}"
        return f"recovered {self.chunks_read} chunks (total unknown){skipped}"

    def warning(self) -> str:
        """The one line a command prints about a damaged input."""
        span = f" ({self.seconds_read:.3f} s)" if self.seconds_read is not None else ""
        return (f"{self.path} is damaged: {self.damage()}; {self.chunks_phrase()}, "
                f"{self.messages_read} messages{span}; results cover only what was read")


_watchers: list[Callable[[ReadQuality], None]] = []


def notice(quality: ReadQuality) -> None:
    """Report a read to whoever watches (the command line); damaged reads only."""
    if not quality.complete:
        for watcher in list(_watchers):
            watcher(quality)


class DamageWatch:
    """Collects the damaged reads made while it is active (``with DamageWatch(echo) as w``)."""

    def __init__(self, on_damage: Callable[[ReadQuality], None] | None = None) -> None:
        self.damaged: list[ReadQuality] = []
        self._echo = on_damage

    def _seen(self, quality: ReadQuality) -> None:
        if any(q.path == quality.path and q.damage() == quality.damage() for q in self.damaged):
            return  # the same file read twice by one command: one warning
        self.damaged.append(quality)
        if self._echo is not None:
            self._echo(quality)

    @contextlib.contextmanager
    def active(self) -> Iterator[DamageWatch]:
        _watchers.append(self._seen)
        try:
            yield self
        finally:
            _watchers.remove(self._seen)
