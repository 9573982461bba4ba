"""``vsctl validate-twin``."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from vsctl.cli.common import config_options, echo_json, progress_options


@click.command("validate-twin")
@click.argument("plant", type=click.Path(path_type=Path, dir_okay=False))
@click.argument("logs", nargs=-1, required=True, type=click.Path(path_type=Path))
@config_options
@click.option("--seeds", type=click.IntRange(2, 100), default=3, show_default=True,
              help="Runs of the twin per log, each with other sensor noise: the first is the "
                   "prediction, the others give the noise floor.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON (also when the twin fails).")
@progress_options
def validate_twin(plant: Path, logs: tuple[Path, ...], config_files: tuple[Path, ...],
                  overrides: tuple[str, ...], seeds: int, as_json: bool) -> None:
    """Does the plant file predict these visual-servo logs? Each log is re-run closed loop on
    the plant with its own firmware; its joint-angle, torque and pixel gaps are set against
    the noise floor (docs/twin.md). -c/--set: what-ifs over each log's configuration.

    Exit status 0 when the twin predicts every log, 1 when it does not, 2 for bad input."""
    from vsctl.calibration.twin_gate import validate_twin as gate
    from vsctl.cli.render_twin import render_gate

    result = gate(plant, logs, seeds=seeds, config_files=config_files, overrides=overrides)
    echo_json(result.as_dict()) if as_json else click.echo(render_gate(result))
    sys.exit(0 if result.predicts else 1)
