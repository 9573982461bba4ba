"""``vsctl replay``."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from vsctl.cli.common import (
    config_options,
    echo_json,
    live_options,
    live_view,
    output_option,
    parse_speed,
    progress_options,
)
from vsctl.cli.render import render_closed_loop, render_open_loop
from vsctl.errors import ConfigError


@click.command()
@click.argument("log", type=click.Path(path_type=Path))
@config_options
@click.option("--closed-loop", "closed", is_flag=True,
              help="Re-simulate the trial on the simulated plant instead of replaying the "
                   "logged measurements.")
@click.option("--friction", type=click.Path(path_type=Path, dir_okay=False),
              help="Friction parameters for the closed-loop plant (identify-friction -o).")
@click.option("--plant", "plant", type=click.Path(path_type=Path, dir_okay=False),
              help="Closed loop: simulate this plant file (calibrate-rig -o) instead of the "
                   "log's nominal plant; the firmware stays the log's.")
@click.option("--tolerance", type=float, default=1e-6, show_default=True,
              help="Open loop: torque difference (N·m) that counts as diverging.")
@output_option("Write the replayed trial as vsctl-log/1 (.mcap; required with "
               "--closed-loop).", stream=False, suffixes=(".mcap",))
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
@live_options
@progress_options
def replay(log: Path, config_files: tuple[Path, ...], overrides: tuple[str, ...], closed: bool,
           friction: Path | None, plant: Path | None, tolerance: float, output: Path | None,
           force: bool, as_json: bool, live: str | None, live_speed: str | None) -> None:
    """Re-run the controller on a log: reproduce the firmware, or ask what-if (open loop:
    exit 1 when the replayed torques diverge from the logged ones)."""
    import vsctl.replay as rp  # it imports the log's schemas and the simulated trial too
    from vsctl.logio import schemas as S
    from vsctl.logio.reader import read_log
    from vsctl.outputs import check_output
    from vsctl.sim.trial import SIM_TOPICS

    speed = parse_speed(live, live_speed)
    if output is not None:
        check_output(output, force)  # before the work, not after
    trial = read_log(log, topics=rp.REPLAY_TOPICS)
    if closed:
        if output is None:
            raise ConfigError("--closed-loop writes a new trial: give it -o OUT.mcap")
        with live_view(live, SIM_TOPICS) as view:
            result = rp.closed_loop(trial, config_files, overrides, friction, output,
                                    force=force, live=view, speed=speed, plant=plant)
        echo_json(result.as_dict()) if as_json else click.echo(render_closed_loop(result))
        return
    if friction is not None or plant is not None:
        raise ConfigError(f"{'--friction' if friction is not None else '--plant'} sets the "
                          "simulated plant: it needs --closed-loop")
    if not tolerance > 0:
        raise ConfigError(f"--tolerance {tolerance}: expected a positive torque in N·m")
    config = rp.replay_config(trial, config_files, overrides)
    with live_view(live, (S.TOPIC_ENCODER, S.TOPIC_CAMERA, S.TOPIC_EVENTS, S.TOPIC_TORQUE,
                          S.TOPIC_STATE)) as view:
        res = rp.open_loop(trial, config, tolerance=tolerance, output=output, force=force,
                           live=view, speed=speed)
    echo_json(res.as_dict()) if as_json else click.echo(render_open_loop(res, output))
    sys.exit(0 if res.divergence is None else 1)
