"""``--live [HOST:]PORT`` and ``--speed``: serve a trial to Foxglove while it runs."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterable, Iterator
from typing import TYPE_CHECKING, Any, TypeVar

import click

if TYPE_CHECKING:
    from vsctl.live.server import LiveView

F = TypeVar("F", bound=Callable[..., Any])


def live_options(func: F) -> F:
    func = click.option("--speed", "live_speed", metavar="N|max",
                        help="With --live: pace the trial at N × real time (default 1), or "
                             "'max' for as fast as it runs.")(func)
    func = click.option("--live", "live", metavar="[HOST:]PORT",
                        help="Also serve the trial live over the Foxglove WebSocket protocol "
                             "(loopback only; needs vsctl[live]); open ws://HOST:PORT in "
                             "Foxglove with the layout of 'vsctl layout'.")(func)
    return func


def parse_speed(live: str | None, text: str | None) -> float | None:
    """The pacing factor: 1 by default, None for 'max'; --speed needs --live."""
    from vsctl.errors import ConfigError

    if text is None:
        return 1.0
    if live is None:
        raise ConfigError("--speed paces the live view: it needs --live")
    if text == "max":
        return None
    try:
        speed = float(text)
    except ValueError:
        speed = math.nan
    if not 0 < speed < math.inf:
        raise ConfigError(f"--speed {text}: expected a number > 0 or 'max'")
    return speed


@contextlib.contextmanager
def live_view(live: str | None, topics: Iterable[str]) -> Iterator[LiveView | None]:
    """The live server for ``--live`` (None without it), announced on stderr."""
    if live is None:
        yield None
        return
    from vsctl.cli.main import invoked_as
    from vsctl.live.server import LiveView

    with LiveView(live, topics) as view:
        click.echo(f"live view on {view.url} — open it in Foxglove (Open connection → "
                   f"Foxglove WebSocket), layout: {invoked_as()} layout -o vsctl-layout.json",
                   err=True)
        yield view
