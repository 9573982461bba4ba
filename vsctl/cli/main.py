"""``vsctl`` entry point: the command group and the one place errors are caught.

Exit codes, the same for every command (docs/cli.md):

* 0 — done;
* 1 — the analysis says no: a condition that does not hold, a replay that diverged, a batch
  with failed items, a recording that ended before its end;
* 2 — an error: usage, configuration, or input that cannot be used; one ``vsctl: error:`` line;
* 3 — damaged input, read only in part (as ``mcap recover``); a warning names what was read.
"""

from __future__ import annotations

import functools
import importlib
import os
import sys
from collections.abc import Callable, Iterable
from typing import Any

import click

from vsctl import __version__
from vsctl.errors import VsctlError

# command name → module in vsctl.cli defining a click command of that name. Command modules
# import only click at their top (the library inside the command functions), so listing them
# for ``vsctl --help`` costs milliseconds (benchmarks/cli_start.py).
COMMANDS = {
    "batch": "sweep",
    "calibrate-rig": "calibrate_rig",
    "calibrate-camera": "sliding",
    "check-sliding": "sliding",
    "demo": "demo",
    "export": "export",
    "identify-friction": "identify_friction",
    "info": "info",
    "layout": "layout",
    "record": "record",
    "recover": "recover",
    "replay": "replay",
    "report": "report",
    "rig": "rig",
    "simulate": "simulate",
    "sweep": "sweep",
    "validate-twin": "validate_twin",
    "velocity": "velocity",
}

EXIT_CODES = {
    0: "done",
    1: "the analysis says no: a condition that does not hold, a replay that\n"
       "     diverged, a twin that does not predict a log, failed batch items,\n"
       "     a recording that ended early",
    2: "error: usage, configuration, or input that cannot be used",
    3: "damaged input, read only in part",
}

# shown under every command's --help ("\b" keeps click from rewrapping the lines)
EXIT_EPILOG = "\b\nExit codes:\n" + "\n".join(f"  {k}  {v}" for k, v in EXIT_CODES.items())


NO_KERNELS = {"help", "layout"}  # commands that never call a compiled kernel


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
            if cmd_name not in NO_KERNELS and each.callback is not None \
                    and not hasattr(each.callback, "compiles_first"):
                each.callback = _compiled_first(each.callback)
        return command

    def resolve_command(self, ctx: click.Context, args: list[str]
                        ) -> tuple[str | None, click.Command | None, list[str]]:
        name = click.utils.make_str(args[0])
        if not name.startswith("-") and self.get_command(ctx, name) is None:
            ctx.fail(f"no such command {name!r}{did_you_mean(name, self.list_commands(ctx))}")
        return super().resolve_command(ctx, args)


_PROGRAM = False  # set by program(): this process is the vsctl program


def _compiled_first(callback: Callable[..., Any]) -> Callable[..., Any]:
    """``callback``, and after it, if it compiled kernels the cache did not have (the first
    command after installing), the rest of them (:func:`vsctl.cli.speedups.finish_compiling`);
    in-process calls of :func:`main` (the tests') leave compiling to numba."""

    @functools.wraps(callback)
    def run(*args: Any, **kwargs: Any) -> Any:
        if not _PROGRAM:
            return callback(*args, **kwargs)
        from vsctl.cli.speedups import finish_compiling

        try:
            result = callback(*args, **kwargs)
        except SystemExit as stop:
            if stop.code in (0, 1, 3, None):  # it did its work (the analysis may say no)
                finish_compiling()
            raise
        finish_compiling()
        return result

    run.compiles_first = True  # type: ignore[attr-defined]
    return run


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
    """The ``vsctl`` console script: this process set up for speed
    (:mod:`vsctl.cli.speedups`, the one place that does so), then :func:`main` on sys.argv."""
    global _PROGRAM
    from vsctl.cli import speedups

    speedups.set_up()
    _PROGRAM = True
    main()


def invoked_as() -> str:
    """The command as the user typed it (``.venv/bin/vsctl``, ``vsctl``), for closing hints the
    user can copy; ``vsctl`` when run otherwise (``python -c``, the tests)."""
    if sys.argv and os.path.basename(sys.argv[0]) == "vsctl":
        return sys.argv[0]
    return "vsctl"


def usage_line(err: click.ClickException) -> str:
    """A click usage error as one line, naming the command and where its help is."""
    message = " ".join(err.format_message().split()).rstrip(".")  # one line, always
    ctx = getattr(err, "ctx", None)
    if isinstance(err, click.UsageError) and ctx is not None:
        return f"{message} (see {ctx.command_path} --help)"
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
    try:
        cli.main(args=argv, prog_name=invoked_as(), standalone_mode=False)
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
    sys.exit(0)
