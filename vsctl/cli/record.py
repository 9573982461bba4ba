"""``vsctl record``."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from vsctl.cli.common import (
    EXPERIMENTS,
    MAX_DURATION_S,
    Duration,
    config_options,
    echo_json,
    live_view,
    output_option,
    progress_options,
    read_token,
    user_toml,
)
from vsctl.errors import ConfigError


def parse_rig(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"--rig {text!r}: expected HOST:PORT, e.g. 127.0.0.1:7411")
    return host.strip("[]"), int(port)


@click.command()
@click.option("--rig", "rig", metavar="HOST:PORT",
              help="The rig daemon (default: the built-in simulated rig, in-process).")
@config_options
@click.option("--experiment", type=click.Choice(EXPERIMENTS), default="visual-servo",
              show_default=True)
@click.option("--duration", type=Duration(), help="Length of the recorded trial in s, at "
              f"most {MAX_DURATION_S:g} (default: the experiment's).")
@output_option("The log to write (.mcap).", stream=False, suffixes=(".mcap",),
               required=True)
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
@click.option("--arm", is_flag=True, help="Allow starting a non-simulated rig.")
@click.option("--token-file", type=click.Path(path_type=Path, dir_okay=False),
              help="Shared secret for a rig beyond loopback (challenge-response).")
@click.option("--speed", type=click.Choice(["1", "max"]), default="1", show_default=True,
              help="Built-in simulated rig only: real time, or as fast as possible.")
@click.option("--watchdog", "watchdog_s", type=float, help="Seconds without a request from "
              "the recorder after which the rig ends the trial with zero torque, 0.5 to 10 "
              "(default 2).")
@click.option("--connect-timeout", "connect_timeout_s", type=float, help="Seconds the rig may "
              "take to accept a connection and answer the handshake, at the start and at each "
              "reconnection, 0.1 to 600 (default 3).")
@click.option("--reply-timeout", "reply_timeout_s", type=float, help="Seconds the rig may "
              "take to reply to a command (configure, arm, start, resume) and to confirm a "
              "stop, 0.1 to 600 (default 5).")
@click.option("--json", "as_json", is_flag=True, help="Print the outcome as JSON.")
@click.option("--live", "live", metavar="[HOST:]PORT",
              help="Also serve the trial live over the Foxglove WebSocket protocol as it is "
                   "recorded (loopback only; needs vsctl[live]).")
@progress_options
def record(rig: str | None, config_files: tuple[Path, ...], overrides: tuple[str, ...],
           experiment: str, duration: float | None, output: Path, force: bool, arm: bool,
           token_file: Path | None, speed: str, watchdog_s: float | None,
           connect_timeout_s: float | None, reply_timeout_s: float | None, as_json: bool,
           live: str | None) -> None:
    """Run a trial on the rig and record it as vsctl-log/1 (exit 3: samples were lost; exit
    1: the trial did not complete, one line says what happened and the log keeps what
    arrived)."""
    from vsctl import progress
    from vsctl.cli.main import invoked_as
    from vsctl.config.load import load_config
    from vsctl.record import Recorder
    from vsctl.riglink import protocol as P

    if rig and speed != "1":
        raise ConfigError("--speed max is for the built-in simulated rig; a rig daemon sets "
                          f"its own pace ({invoked_as()} rig serve --sim --speed max)")
    config = load_config(config_files, overrides)
    target = parse_rig(rig) if rig else None
    token = read_token(token_file) if token_file else None
    interactive = sys.stdin.isatty() and sys.stderr.isatty()
    given: dict[str, Any] = {  # the options not given: the recorder's defaults
        name: value for name, value in (("watchdog_s", watchdog_s),
                                        ("connect_timeout_s", connect_timeout_s),
                                        ("reply_timeout_s", reply_timeout_s))
        if value is not None}
    with live_view(live, P.TOPIC_OF.values()) as view, \
            progress.task("recording", duration, "s") as bar:
        recorder = Recorder(config, experiment, duration, output, rig=target, token=token,
                            arm=arm, confirm=(lambda q: click.confirm(q, err=True))
                            if interactive else None, speed=speed, progress=bar,
                            rig_toml=user_toml(config_files), force=force, live=view,
                            program=invoked_as(), **given)
        result = recorder.run()
    by_stream = ", ".join(f"{k} {v}" for k, v in result.lost_by_stream.items())
    lost = "no samples lost" if not result.lost else f"{result.lost} samples LOST ({by_stream})"
    if result.reason != "complete":
        lost = f"{result.received_ticks} of {result.planned_ticks} planned ticks, {lost}"
    counts = ", ".join(f"{t} {n}" for t, n in result.counts.items())
    if as_json:
        echo_json({"output": str(result.path), "reason": result.reason, "wall_s": result.wall_s,
                   "reconnects": result.reconnects, "lost": result.lost,
                   "lost_by_stream": result.lost_by_stream, "counts": result.counts,
                   "planned_ticks": result.planned_ticks,
                   "produced_ticks": result.produced_ticks,
                   "received_ticks": result.received_ticks, "outcome": result.outcome()})
    else:
        click.echo(f"recorded {result.path} ({result.reason}, wall time {result.wall_s:.1f} s, "
                   f"{progress.count(result.reconnects, 'reconnect')}, {lost}): {counts}")
    if result.outcome():  # exit 1: the trial ended early; not an error (docs/cli.md)
        click.echo(f"vsctl: incomplete: {result.outcome()}", err=True)
    sys.exit(result.exit_code)
