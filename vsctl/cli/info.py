"""``vsctl info``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import click

from vsctl.cli.common import echo_json, select_options
from vsctl.cli.render import render_info

if TYPE_CHECKING:
    from vsctl.logio.select import Selection


@click.command()
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
@select_options
def info(log: Path, as_json: bool, select: Selection | None) -> None:
    """Format, experiment, channels, gaps, events and tracking summary of a log (or of the
    selected topics and window: how many chunks were read is shown)."""
    from vsctl.analysis.info import log_info
    from vsctl.logio.reader import read_log
    from vsctl.replay import torque_terms

    result = log_info(read_log(log, select=select), torque_terms=torque_terms)
    if as_json:
        echo_json(result.as_dict())
    else:
        click.echo(render_info(result))
