"""``vsctl`` entry point: the command group and the one place errors are caught."""

from __future__ import annotations

import importlib
import sys

import click

from vsctl import __version__
from vsctl.errors import VsctlError

# command name → module in vsctl.cli defining a click command of that name. Imported on first
# use, so `vsctl info` does not pay for scipy.signal or matplotlib.
COMMANDS = {
    "batch": "sweep",
    "calibrate-camera": "sliding",
    "check-sliding": "sliding",
    "demo": "demo",
    "export": "export",
    "identify-friction": "identify_friction",
    "info": "info",
    "record": "record",
    "recover": "recover",
    "replay": "replay",
    "report": "report",
    "rig": "rig",
    "simulate": "simulate",
    "sweep": "sweep",
    "velocity": "velocity",
}


class LazyGroup(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        module = COMMANDS.get(cmd_name)
        if module is None:
            return None
        command = getattr(importlib.import_module(f"vsctl.cli.{module}"),
                          cmd_name.replace("-", "_"))  # the function is named like the command
        assert isinstance(command, click.Command)
        return command


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="vsctl")
def cli() -> None:
    """Record, replay and analyse visual-servoing trials (vsctl-log/1 MCAP logs)."""


def main(argv: list[str] | None = None) -> None:
    """Run the CLI; a VsctlError becomes one line on stderr and its exit code."""
    try:
        cli.main(args=argv, prog_name="vsctl", standalone_mode=False)
    except VsctlError as err:
        click.echo(f"vsctl: error: {err}", err=True)
        sys.exit(err.exit_code)
    except click.exceptions.Abort:
        click.echo("vsctl: aborted", err=True)
        sys.exit(130)
    except click.ClickException as err:
        err.show()
        sys.exit(err.exit_code)
    except KeyboardInterrupt:
        click.echo("vsctl: interrupted", err=True)
        sys.exit(130)
    except BrokenPipeError:
        sys.exit(0)
    sys.exit(0)
