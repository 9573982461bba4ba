"""``vsctl calibrate-camera`` and ``vsctl check-sliding``."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

import click

from vsctl.cli.common import (
    config_options,
    echo_json,
    progress_options,
    select_options,
    with_config,
)
from vsctl.cli.render import render_camera, render_sliding
from vsctl.errors import ConfigError

if TYPE_CHECKING:
    from vsctl.logio.reader import TrialLog
    from vsctl.logio.select import Selection


def _read(log: Path, config_files: tuple[Path, ...] = (),
          overrides: tuple[str, ...] = (), select: Selection | None = None) -> TrialLog:
    """The channels the camera fit and the sliding check use, with -c/--set (when given)
    applied over the log's configuration."""
    from vsctl.logio import schemas as S
    from vsctl.logio.reader import read_log

    trial = read_log(log, topics=(S.TOPIC_ENCODER, S.TOPIC_CAMERA, S.TOPIC_STATE,
                                  S.TOPIC_EVENTS, S.TOPIC_TORQUE), select=select)
    return with_config(trial, config_files, overrides)


@click.command("calibrate-camera")
@click.argument("log", type=click.Path(path_type=Path))
@config_options
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
@progress_options
def calibrate_camera(log: Path, config_files: tuple[Path, ...], overrides: tuple[str, ...],
                     as_json: bool) -> None:
    """Fit α, θ, β and the camera latency from a log's frames and encoder angles."""
    from vsctl.analysis.camera_fit import fit_camera

    fit = fit_camera(_read(log, config_files, overrides))
    echo_json(fit.as_dict()) if as_json else click.echo(render_camera(fit))


def parse_gamma(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    from vsctl.config.load import parse_override

    _, value = parse_override(f"gamma_s2={text}")
    values = value if isinstance(value, list) else [value, value]
    if (len(values) != 2 or not all(isinstance(v, int | float) and not isinstance(v, bool)
                                    and v >= 0 for v in values)):
        raise ConfigError(f"--static-check {text}: expected a number ≥ 0 or [G1, G2] (px/s²)")
    return float(values[0]), float(values[1])


@click.command("check-sliding")
@click.argument("log", type=click.Path(path_type=Path))
@config_options
@click.option("--no-predict", is_flag=True,
              help="Only the verdict on the trial; skip the what-if trials.")
@click.option("--trial-s", type=float, default=4.0, show_default=True,
              help="Seconds of circle per search trial, after the log's PD initialisation "
                   "(short, so that the default prediction is about ten trials).")
@click.option("--grid", type=click.IntRange(2, 50), default=3, show_default=True,
              help="Log-spaced γs2 values of the first search round, G_max/64 … G_max.")
@click.option("--rounds", type=click.IntRange(0, 20), default=2, show_default=True,
              help="Log-scale bisection rounds after the grid (one trial per worker each).")
@click.option("--confirm-s", type=float,
              help="Seconds of circle of the confirmation trials at the search's γs2 and "
                   "√2 steps above (default: as long as the log's servoing, at most 30; 0: "
                   "none, the short trials' answer stands).")
@click.option("--g-max", "g_max", type=float,
              help="Upper end of the search, px/s² (default: the torque-limited ceiling).")
@click.option("--search-limits", is_flag=True,
              help="Search γs2 for every what-if toggle too (about 5× the trials) instead "
                   "of one trial each at the log's γs2.")
@click.option("--no-limits", is_flag=True,
              help="Skip the what-if toggles (the limiting factors); only the γs2 search.")
@click.option("--workers", type=click.IntRange(1, 512),
              help="Worker processes (default: every core; 1 runs in this process).")
@click.option("--scheduler", metavar="tcp://HOST:8786",
              help="Run the what-if trials on this Dask scheduler, as vsctl sweep does.")
@click.option("--static-check", "static", metavar="G|[G1,G2]",
              help="Also compare THIS trial's ε4 with another γs2, px/s². Not a prediction: "
                   "ε4 changes with γs2, so a trial run with G has a different ε4; the "
                   "prediction is what the what-if trials say.")
@click.option("--plant", type=click.Path(path_type=Path, dir_okay=False),
              help="Run the what-if trials on this plant file (calibrate-rig -o) with the "
                   "log's firmware, instead of the log's plant with the fitted camera.")
@click.option("--json", "as_json", is_flag=True,
              help="Print JSON (also when the condition does not hold).")
@select_options
@progress_options
def check_sliding(log: Path, config_files: tuple[Path, ...], overrides: tuple[str, ...],
                  no_predict: bool, trial_s: float, grid: int, rounds: int,
                  confirm_s: float | None, g_max: float | None, search_limits: bool,
                  no_limits: bool, workers: int | None, scheduler: str | None,
                  static: str | None, plant: Path | None, as_json: bool,
                  select: Selection | None) -> None:
    """The sliding condition γs2 > sup |ε4| of Theorems 1 and 2 on a logged trial, and the
    γs2 that would make it hold, predicted by what-if closed-loop trials on the simulated rig
    built from the log (-c/--set: a better plant for those trials, over the log's
    configuration and the camera fitted from it). Progress on stderr (-v: a line per what-if
    trial off a terminal).

    With --from/--to the verdict is on that window of the trial (camera fitted from it, ε4
    within it); the prediction's what-if trials are whole trials built from the whole log,
    so a window needs --no-predict.

    Exit status 0 when the condition held on the trial, 1 when it did not (the text or
    --json is written either way), 2 for bad input."""
    from vsctl.sweep.sliding_predict import PredictOptions, check_and_predict

    opts = None if no_predict else PredictOptions(trial_s, grid, rounds, g_max, search_limits,
                                                  confirm_s, not no_limits, workers,
                                                  scheduler)
    trial = _read(log, select=select)
    result = check_and_predict(trial, static_gamma_s2=parse_gamma(static),
                               predict_opts=opts, config_files=config_files,
                               overrides=overrides, plant=plant)
    if as_json:
        echo_json({**result.as_dict(),
                   "window": trial.window.as_dict() if trial.window else None})
    else:
        w = trial.window
        late = None if w is None else w.from_s - trial.config.trajectory.pd_init_s
        click.echo(render_sliding(result, late if late is not None and late > 0 else None,
                                  "sliding condition on the trial" if w is None else
                                  f"sliding condition on the window {w.label()}"))
    sys.exit(0 if result.holds else 1)
