"""``vsctl info``."""

from __future__ import annotations

from pathlib import Path

import click

from vsctl.cli.common import echo_json
from vsctl.cli.render import render_info


@click.command()
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def info(log: Path, as_json: bool) -> None:
    """Format, experiment, channels, gaps, events and tracking summary of a log."""
    from vsctl.analysis.info import log_info
    from vsctl.logio.reader import read_log

    result = log_info(read_log(log))
    if as_json:
        echo_json(result.as_dict())
    else:
        click.echo(render_info(result))
