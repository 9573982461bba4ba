"""``vsctl identify-friction``."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from vsctl.cli.common import (
    config_options,
    echo_json,
    is_stdout,
    output_option,
    progress_options,
    with_config,
)
from vsctl.cli.render import render_friction
from vsctl.errors import ConfigError


@click.command("identify-friction")
@click.argument("logs", nargs=-1, required=True, type=click.Path(path_type=Path))
@config_options
@click.option("--joint", type=click.IntRange(1, 2), help="Identify one joint only.")
@click.option("--direction", type=click.Choice(["both", "positive", "negative"]),
              default="both", show_default=True, help="Fit one direction of motion only.")
@output_option("Write a [friction] TOML fragment that -c accepts.", stream=True,
               suffixes=(".toml",))
@click.option("--fill-assumed", is_flag=True,
              help="Give parameters the data leave open assumed values (σ1 inside the "
              "passivity region, the rest from the log's configuration), marked as such.")
@click.option("--allow-nonpassive", is_flag=True,
              help="Write the fragment even if its LuGre set is not passive.")
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
@progress_options
def identify_friction(logs: tuple[Path, ...], config_files: tuple[Path, ...],
                      overrides: tuple[str, ...], joint: int | None, direction: str,
                      output: Path | None, fill_assumed: bool, allow_nonpassive: bool,
                      force: bool, as_json: bool) -> None:
    """Identify LuGre friction parameters from friction-sweep, presliding and bristle logs (or
    any log with encoder and torque channels); -c/--set change the logs' configuration."""
    from vsctl import progress
    from vsctl.analysis.friction import friction_fragment, identify
    from vsctl.logio import schemas as S
    from vsctl.logio.reader import read_log
    from vsctl.outputs import atomic_output, check_output

    if is_stdout(output) and as_json:
        raise ConfigError("-o - writes the TOML to stdout: it cannot share it with --json")
    if output is not None and not is_stdout(output):
        check_output(output, force)  # before the work, not after
    topics = (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_EVENTS)
    trials = [with_config(read_log(p, topics=topics), config_files, overrides)
              for p in progress.tracked(logs, "reading", len(logs), "log")]
    joints = (joint - 1,) if joint else (0, 1)
    result = identify(trials, joints, direction, fill_assumed)
    if output is not None:
        text = friction_fragment(result, trials[0], [str(p) for p in logs],
                                 allow_nonpassive)
        if is_stdout(output):
            sys.stdout.write(text)
            return
        with atomic_output(output, force) as tmp:
            tmp.write_text(text, "utf-8")
    if as_json:
        echo_json(result.as_dict())
    else:
        click.echo(render_friction(result))
        if output is not None:
            click.echo(f"wrote {output} (use it with -c {output})")
