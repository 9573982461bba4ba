"""``vsctl calibrate-camera`` and ``vsctl check-sliding``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import click

from vsctl.cli.common import echo_json
from vsctl.cli.render import render_camera, render_sliding
from vsctl.errors import ConfigError

if TYPE_CHECKING:
    from vsctl.logio.reader import TrialLog


def _read(log: Path) -> TrialLog:
    """The channels the camera fit and the sliding check use."""
    from vsctl.logio import schemas as S
    from vsctl.logio.reader import read_log

    return read_log(log, topics=(S.TOPIC_ENCODER, S.TOPIC_CAMERA, S.TOPIC_STATE,
                                 S.TOPIC_EVENTS))


@click.command("calibrate-camera")
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def calibrate_camera(log: Path, as_json: bool) -> None:
    """Fit α, θ, β and the camera latency from a log's frames and encoder angles."""
    from vsctl.analysis.camera_fit import fit_camera

    fit = fit_camera(_read(log))
    echo_json(fit.as_dict()) if as_json else click.echo(render_camera(fit))


def parse_gamma(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    from vsctl.config.load import parse_override

    _, value = parse_override(f"gamma_s2={text}")
    values = value if isinstance(value, list) else [value, value]
    if (len(values) != 2 or not all(isinstance(v, int | float) and not isinstance(v, bool)
                                    and v >= 0 for v in values)):
        raise ConfigError(f"--gamma-s2 {text}: expected a number ≥ 0 or [G1, G2] (px/s²)")
    return float(values[0]), float(values[1])


@click.command("check-sliding")
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--gamma-s2", "gamma", metavar="G|[G1,G2]",
              help="A hypothetical γs2 to check (default: the trial's), px/s².")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def check_sliding(log: Path, gamma: str | None, as_json: bool) -> None:
    """The sliding condition γs2 > ε4 of Theorems 1 and 2, measured on a logged trial."""
    from vsctl.analysis.sliding import check_sliding as run_check

    result = run_check(_read(log), parse_gamma(gamma))
    echo_json(result.as_dict()) if as_json else click.echo(render_sliding(result))
