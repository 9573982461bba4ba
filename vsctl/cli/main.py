"""``vsctl`` entry point: the command group and the one place errors are caught."""

from __future__ import annotations

import sys

import click

from vsctl import __version__
from vsctl.cli.demo import demo
from vsctl.cli.info import info
from vsctl.cli.simulate import simulate
from vsctl.cli.velocity import velocity
from vsctl.errors import VsctlError


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="vsctl")
def cli() -> None:
    """Record, replay and analyse visual-servoing trials (vsctl-log/1 MCAP logs)."""


cli.add_command(simulate)
cli.add_command(info)
cli.add_command(demo)
cli.add_command(velocity)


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
