"""Options and helpers shared by the commands.

Imported by every command module when ``vsctl --help`` lists them, so nothing heavy at the top:
the configuration loader, orjson and the library come in inside the functions that use them.
"""

from __future__ import annotations

import contextlib
import functools
import math
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import click

from vsctl.errors import ConfigError  # small, and cli.main imports vsctl.errors anyway

if TYPE_CHECKING:
    from vsctl.live.server import LiveView
    from vsctl.logio.reader import TrialLog

F = TypeVar("F", bound=Callable[..., Any])

# the fixed choices the command line offers, here so that ``--help`` does not import the
# library that defines them (tests/cli/test_choices.py holds each equal to its source):
# vsctl.control.trial.EXPERIMENTS, vsctl.analysis.velocity.METHODS, vsctl.sweep.batch.COMMANDS
EXPERIMENTS = ("visual-servo", "friction-sweep", "presliding", "bristle", "pd-hold")
VELOCITY_METHODS = ("rig", "zero-phase", "kalman", "savgol")
BATCH_COMMANDS = ("info", "identify-friction", "check-sliding", "replay")


def config_options(func: F) -> F:
    """``-c/--config FILE`` (repeatable, merged in order) and ``--set key=value``."""
    func = click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
                        help="Override a configuration value (TOML), e.g. "
                             "--set controller.kd=[10,1]. Repeatable.")(func)
    func = click.option("-c", "--config", "config_files", multiple=True,
                        type=click.Path(path_type=Path, dir_okay=False),
                        help="Rig configuration file (TOML), merged over the shipped reference "
                             "rig. Repeatable.")(func)
    return func


def progress_options(func: F) -> F:
    """``-q/--quiet`` and ``-v/--verbose``: how the library's progress is shown while the
    command runs (vsctl.progress: a bar on a terminal, plain lines otherwise)."""

    @functools.wraps(func)
    def run(*args: Any, quiet: bool, verbose: bool, **kwargs: Any) -> Any:
        from vsctl.progress import reporter_for, reporting

        if quiet and verbose:
            raise ConfigError("-q and -v: give one of them")
        with reporting(reporter_for(quiet=quiet, verbose=verbose)):
            return func(*args, **kwargs)

    run = click.option("-v", "--verbose", is_flag=True,
                       help="Progress as plain lines at every phase and 10 % (off a "
                            "terminal).")(run)
    run = click.option("-q", "--quiet", is_flag=True, help="No progress.")(run)
    return run  # type: ignore[return-value]


def user_toml(config_files: tuple[Path, ...]) -> str | None:
    """The configuration text as the user wrote it (for the log's rig.toml attachment)."""
    if not config_files:
        return None
    from vsctl.config.load import read_toml

    parts = []
    for path in config_files:
        read_toml(path)  # validates
        parts.append(f"# from {path}\n" + path.read_text("utf-8"))
    return "\n".join(parts)


def echo_json(obj: Any) -> None:
    import orjson

    click.echo(orjson.dumps(obj, option=orjson.OPT_INDENT_2 | orjson.OPT_SERIALIZE_NUMPY)
               .decode())


def read_token(path: Path) -> bytes:
    """The shared secret of a token file (surrounding whitespace ignored)."""
    from vsctl.inputs import NotRegularFile, open_regular

    try:
        with open_regular(path) as stream:
            token = stream.read(1 << 16).strip()
    except NotRegularFile as err:
        raise ConfigError(f"--token-file {path}: not a regular file ({err.kind})") from None
    except OSError as err:
        raise ConfigError(f"--token-file {path}: cannot be read ({err.strerror})") from None
    if len(token) < 16:
        raise ConfigError(f"--token-file {path}: the token is {len(token)} bytes; use at "
                          "least 16 random bytes")
    return token


def with_config(log: TrialLog, config_files: tuple[Path, ...],
                overrides: tuple[str, ...]) -> TrialLog:
    """``log`` as an analysis sees it, with ``-c`` files and ``--set`` overrides applied over
    the configuration it was recorded with (unchanged when there are none)."""
    if not config_files and not overrides:
        return log
    import dataclasses

    import orjson

    from vsctl.config.load import config_to_table, load_config

    config = load_config(config_files, overrides, base=log.rig_config_table)
    table = orjson.dumps(config_to_table(config)).decode()
    return dataclasses.replace(log, metadata={**log.metadata, "rig_config": table})


def output_option(help: str, *, stream: bool, suffixes: tuple[str, ...] = (),
                  required: bool = False) -> Callable[[F], F]:
    """``-o/--output FILE`` for a command's one output; ``-o -`` means stdout where the
    output is a stream (CSV, JSON, TOML); the file name must end in one of ``suffixes``."""

    def check(ctx: click.Context, param: click.Parameter, value: Path | None) -> Path | None:
        if is_stdout(value) and not stream:
            raise click.BadParameter("'-' (stdout) is only for text outputs; give a file "
                                     "name", ctx, param)
        if (value is not None and not is_stdout(value) and suffixes
                and value.suffix.lower() not in suffixes):
            raise click.BadParameter(f"{value}: expected a {' or '.join(suffixes)} file "
                                     f"name (the format is chosen by it)", ctx, param)
        return value

    extra = " '-' writes to stdout." if stream else ""
    return click.option("-o", "--output", type=click.Path(path_type=Path, allow_dash=stream),
                        required=required, callback=check, help=help + extra)


MAX_DURATION_S = 3600.0  # one hour: ~1.5 GB of log at 1 kHz; longer trials are split


class Duration(click.ParamType[float]):
    """A trial length in seconds: finite, > 0 and at most an hour."""

    name = "SECONDS"

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> float:
        try:
            seconds = float(value)
        except ValueError:
            self.fail(f"{value!r} is not a number of seconds", param, ctx)
        if not math.isfinite(seconds) or not 0 < seconds <= MAX_DURATION_S:
            self.fail(f"{value}: expected a finite length of more than 0 and at most "
                      f"{MAX_DURATION_S:g} s", param, ctx)
        return seconds


def is_stdout(path: Path | None) -> bool:
    return path is not None and str(path) == "-"


def live_options(func: F) -> F:
    """``--live [HOST:]PORT`` and ``--speed``: serve a trial to Foxglove while it runs."""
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


TIME_HELP = ("seconds from the trial start, or start, end, pd-end (end of the PD "
             "initialisation) or an event code of the log (its first occurrence), with an "
             "optional +S/-S offset, e.g. end-10")


def select_options(func: F) -> F:
    """``--topics``, ``--from`` and ``--to`` for the reading commands: the command receives
    ``select``, a :class:`vsctl.logio.select.Selection` (None when none was given). What a TIME
    may be and the window inside the trial: :mod:`vsctl.logio.select`."""

    @functools.wraps(func)
    def run(*args: Any, topics: tuple[str, ...], time_from: str | None, time_to: str | None,
            **kwargs: Any) -> Any:
        select = None
        if topics or time_from is not None or time_to is not None:
            from vsctl.logio.select import selection

            select = selection(topics, time_from, time_to)
        return func(*args, select=select, **kwargs)

    run = click.option("--to", "time_to", metavar="TIME",
                       help=f"Read up to this rig time (inclusive): {TIME_HELP}. "
                            "Default: the trial's end.")(run)
    run = click.option("--from", "time_from", metavar="TIME",
                       help=f"Read from this rig time (inclusive): {TIME_HELP}. Default: the "
                            "trial's start.")(run)
    run = click.option("--topics", "topics", multiple=True, metavar="GLOB[,GLOB…]",
                       help="Read only the channels whose topic matches (shell globs, e.g. "
                            "'/rig/*'); comma-separated or repeated. Default: all.")(run)
    return run  # type: ignore[return-value]
