"""``vsctl simulate``."""

from __future__ import annotations

from pathlib import Path

import click

from vsctl.cli.common import (
    EXPERIMENTS,
    MAX_DURATION_S,
    Duration,
    config_options,
    echo_json,
    live_options,
    live_view,
    output_option,
    parse_speed,
    progress_options,
    user_toml,
)
from vsctl.cli.render import render_tracking
from vsctl.errors import AnalysisError, ConfigError


@click.command()
@config_options
@click.option("--experiment", type=click.Choice(EXPERIMENTS), default="visual-servo",
              show_default=True, help="What the simulated rig runs.")
@click.option("--controller", type=click.Choice(["sosm", "sosm-friction"]),
              help="Controller kind (same as --set controller.kind=...).")
@click.option("--duration", type=Duration(), help="Whole trial length in s, PD "
              f"initialisation included, at most {MAX_DURATION_S:g} (default: the "
              "trajectory's).")
@click.option("--plant", type=click.Path(path_type=Path, dir_okay=False),
              help="Simulate this plant file instead of the configuration's plant; the log's "
                   "rig_config stays the configuration (as a real rig's would).")
@output_option("Output log (.mcap).", stream=False, suffixes=(".mcap",), required=True)
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON summary.")
@live_options
@progress_options
def simulate(config_files: tuple[Path, ...], overrides: tuple[str, ...], experiment: str,
             controller: str | None, duration: float | None, plant: Path | None,
             output: Path, force: bool, as_json: bool, live: str | None,
             live_speed: str | None) -> None:
    """Simulate a trial on the built-in rig and write it as vsctl-log/1."""
    from vsctl.config.plant import build_rig
    from vsctl.sim.trial import SIM_TOPICS, simulate_to_file

    if controller:
        overrides = (*overrides, f"controller.kind={controller}")
    rig = build_rig(None, config_files, overrides, plant, kind="config")
    servo = experiment == "visual-servo"
    least = rig.firmware.trajectory.pd_init_s if servo else 0.0
    if duration is not None and not duration > least:
        raise ConfigError(f"--duration {duration}: expected more than {least:g} s"
                          + (" (the PD initialisation)" if servo else ""))
    speed = parse_speed(live, live_speed)
    with live_view(live, SIM_TOPICS) as view:
        result = simulate_to_file(rig.plant, output, duration_s=duration,
                                  experiment=experiment, force=force,
                                  rig_toml=user_toml(config_files), live=view, speed=speed,
                                  firmware=rig.firmware,
                                  plant_record=rig.source.as_dict() if plant else None)
    # the log is written and complete: a tracking error that cannot be measured (no valid
    # frame after the PD initialisation) is "not determined", not a failure of the command
    summary, not_determined = None, None
    if servo:
        try:
            summary = result.tracking()  # from the blocks as written, not the file
        except AnalysisError as err:
            not_determined = str(err).removeprefix(f"{output}: ")
    if as_json:
        echo_json({"output": str(output), "experiment": experiment,
                   "duration_s": result.duration_s, "wall_s": result.wall_s,
                   "counts": result.counts, "plant": rig.source.as_dict(),
                   "tracking": summary.as_dict() if summary else None,
                   **({"tracking_not_determined": not_determined} if not_determined else {})})
        return
    click.echo(f"wrote {output}: {experiment}, {result.duration_s:g} s simulated in "
               f"{result.wall_s:.2f} s ({result.duration_s / result.wall_s:.0f}× real time)")
    if plant is not None:
        click.echo(rig.source.describe())
    if summary is not None:
        click.echo(render_tracking(summary))
    elif not_determined is not None:
        click.echo(f"tracking: not determined ({not_determined})")
