"""``vsctl`` entry point: the command group and the one place errors are caught; every
command exits with one of the codes of :data:`EXIT_EPILOG` (docs/cli.md)."""

from __future__ import annotations

import contextlib
import importlib
import os
import sys
from collections.abc import Iterable, Iterator

import click

from vsctl import __version__
from vsctl.errors import VsctlError

# command name → the module of vsctl.cli defining a click command of that name: its own name
# (calibrate_rig) but for COMMAND_MODULES. They import only click at their top (the library
# inside the command functions), so that ``vsctl --help`` is fast (benchmarks/cli_start.py).
COMMAND_MODULES = {"batch": "sweep", "calibrate-camera": "sliding", "check-sliding": "sliding"}
COMMANDS = {name: COMMAND_MODULES.get(name, name.replace("-", "_")) for name in (
    "batch", "calibrate-rig", "calibrate-camera", "check-sliding", "demo", "export",
    "identify-friction", "info", "layout", "record", "recover", "replay", "report", "rig",
    "simulate", "sweep", "validate-twin", "velocity")}

# shown under every command's --help ("\b" keeps click from rewrapping the lines)
EXIT_EPILOG = """\b
Exit codes:
  0  done
  1  the analysis says no: a condition that does not hold, a replay that
     diverged, a twin that does not predict a log, failed batch items,
     a recording that ended early
  2  error: usage, configuration, or input that cannot be used
  3  damaged input, read only in part"""


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """`` (did you mean 'X'?)`` for the closest of ``choices`` to ``word``, or ''."""
    import difflib

    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


class LazyGroup(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted([*COMMANDS, "help"])

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name == "help":
            return help_command
        module = COMMANDS.get(cmd_name)
        if module is None:
            return None
        command = getattr(importlib.import_module(f"vsctl.cli.{module}"),
                          cmd_name.replace("-", "_"))  # the function is named like the command
        assert isinstance(command, click.Command)
        for each in [command, *getattr(command, "commands", {}).values()]:  # rig serve too
            if each.epilog is None:
                each.epilog = EXIT_EPILOG
        return command

    def resolve_command(self, ctx: click.Context, args: list[str]
                        ) -> tuple[str | None, click.Command | None, list[str]]:
        name = click.utils.make_str(args[0])
        if not name.startswith("-") and self.get_command(ctx, name) is None:
            ctx.fail(f"no such command {name!r}{did_you_mean(name, self.list_commands(ctx))}")
        return super().resolve_command(ctx, args)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]},
             epilog=EXIT_EPILOG)
@click.version_option(__version__, prog_name="vsctl")
def cli() -> None:
    """Record, replay and analyse visual-servoing trials (vsctl-log/1 MCAP logs)."""


@click.command("help")
@click.argument("command", nargs=-1)
@click.pass_context
def help_command(ctx: click.Context, command: tuple[str, ...]) -> None:
    """Show the help of vsctl, or of COMMAND (e.g. vsctl help rig serve)."""
    assert ctx.parent is not None
    target: click.Command = cli
    target_ctx = ctx.parent
    for name in command:
        if not isinstance(target, click.Group):
            raise click.UsageError(f"{target_ctx.command_path} has no subcommands",
                                   target_ctx)
        found = target.get_command(target_ctx, name)
        if found is None:
            known = target.list_commands(target_ctx)
            raise click.UsageError(f"no such command {name!r}{did_you_mean(name, known)}",
                                   target_ctx)
        target = found
        target_ctx = click.Context(found, info_name=name, parent=target_ctx)
    click.echo(target.get_help(target_ctx))


def program() -> None:
    """The ``vsctl`` console script: this process set up for speed (:mod:`vsctl.cli.speedups`,
    the one place that does so), then :func:`main` on sys.argv; after a command that did its
    work (exit 0, 1 or 3) and compiled kernels the cache did not have (the first command after
    installing), the rest of them (:func:`vsctl.cli.speedups.finish_compiling`)."""
    from vsctl.cli import speedups

    speedups.set_up()
    try:
        main()
    except SystemExit as stop:
        if stop.code in (0, 1, 3):
            with errors_as_lines():  # as while the command ran: Ctrl-C, a full disk
                speedups.finish_compiling()
        raise


def invoked_as() -> str:
    """The command as the user typed it (``.venv/bin/vsctl``, ``vsctl``), for closing hints the
    user can copy; ``vsctl`` when run otherwise (``python -c``, the tests)."""
    if sys.argv and os.path.basename(sys.argv[0]) == "vsctl":
        return sys.argv[0]
    return "vsctl"


def usage_line(err: click.ClickException) -> str:
    """A click usage error as one line, naming the command and where its help is."""
    message = " ".join(err.format_message().split()).rstrip(".")  # one line, always
    if isinstance(err, click.UsageError) and err.ctx is not None:
        return f"{message} (see {err.ctx.command_path} --help)"
    return message


def main(argv: list[str] | None = None) -> None:
    """Run the CLI; a VsctlError or a usage error becomes one line on stderr and its exit
    code. A damaged input log gets one warning line as it is read, and a command that
    otherwise succeeds, or whose analysis says no, exits 3: its answer rests on part of the
    input."""
    from vsctl.logio.quality import DAMAGED_EXIT, DamageWatch

    watch = DamageWatch(lambda q: click.echo(f"vsctl: warning: {q.warning()}", err=True))
    with watch.active():
        try:
            _main(argv)
        except SystemExit as stop:
            if watch.damaged and stop.code in (0, 1, None):
                sys.exit(DAMAGED_EXIT)
            raise


def _main(argv: list[str] | None) -> None:
    with errors_as_lines():
        cli.main(args=argv, prog_name=invoked_as(), standalone_mode=False)
    sys.exit(0)


@contextlib.contextmanager
def errors_as_lines() -> Iterator[None]:
    """What goes wrong inside as one ``vsctl: error:`` line (or ``interrupted``, or help) and
    its exit code; nothing when nothing does."""
    try:
        yield
    except VsctlError as err:
        click.echo(f"vsctl: error: {err}", err=True)
        sys.exit(err.exit_code)
    except click.exceptions.NoArgsIsHelpError as err:
        click.echo(err.ctx.get_help() if err.ctx else "", err=True)
        sys.exit(2)
    except click.exceptions.Abort:
        click.echo("vsctl: aborted", err=True)
        sys.exit(130)
    except click.ClickException as err:
        click.echo(f"vsctl: error: {usage_line(err)}", err=True)
        sys.exit(2 if isinstance(err, click.UsageError) else err.exit_code)
    except KeyboardInterrupt:
        click.echo("vsctl: interrupted", err=True)
        sys.exit(130)
    except BrokenPipeError:
        sys.exit(0)
    except OSError as err:  # the file system said no (full, read-only, permissions): not a bug
        where = f"{err.filename}: " if err.filename else ""
        click.echo(f"vsctl: error: {where}{err.strerror or err}", err=True)
        sys.exit(2)
