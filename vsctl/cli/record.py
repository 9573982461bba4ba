"""``vsctl record``."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

import click

from vsctl.cli.choices import EXPERIMENTS
from vsctl.cli.common import build_config, config_options, read_token, user_toml
from vsctl.errors import ConfigError

if TYPE_CHECKING:
    from vsctl.record import Progress


def parse_rig(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"--rig {text!r}: expected HOST:PORT, e.g. 127.0.0.1:7411")
    return host.strip("[]"), int(port)


def _terminal_progress(p: Progress) -> None:
    err = f"{p.pixel_error_px:5.2f} px" if p.pixel_error_px is not None else "  —  "
    line = (f"\r  {p.elapsed_s:7.2f} / {p.planned_s:.2f} s   samples {p.samples:8d}   "
            f"lost {p.lost:5d}   pixel error {err}")
    sys.stderr.write(line + ("\n" if p.state == "done" else ""))
    sys.stderr.flush()


@click.command()
@click.option("--rig", "rig", metavar="HOST:PORT",
              help="The rig daemon (default: the built-in simulated rig, in-process).")
@config_options
@click.option("--experiment", type=click.Choice(EXPERIMENTS), default="visual-servo",
              show_default=True)
@click.option("--duration", type=float, help="Length of the recorded trial in s (default: "
              "the experiment's).")
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True)
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
@click.option("--arm", is_flag=True, help="Allow starting a non-simulated rig.")
@click.option("--token-file", type=click.Path(path_type=Path, dir_okay=False),
              help="Shared secret for a rig beyond loopback (challenge-response).")
@click.option("--speed", type=click.Choice(["1", "max"]), default="1", show_default=True,
              help="Built-in simulated rig only: real time, or as fast as possible.")
def record(rig: str | None, config_files: tuple[Path, ...], overrides: tuple[str, ...],
           experiment: str, duration: float | None, output: Path, force: bool, arm: bool,
           token_file: Path | None, speed: str) -> None:
    """Run a trial on the rig and record it as vsctl-log/1 (exit 3: samples were lost)."""
    from vsctl.record import Recorder

    config = build_config(config_files, overrides)
    target = parse_rig(rig) if rig else None
    token = read_token(token_file) if token_file else None
    interactive = sys.stdin.isatty() and sys.stderr.isatty()
    recorder = Recorder(config, experiment, duration, output, rig=target, token=token,
                        arm=arm, confirm=(lambda q: click.confirm(q, err=True)) if interactive
                        else None, speed=speed,
                        progress=_terminal_progress if sys.stderr.isatty() else None,
                        rig_toml=user_toml(config_files), force=force)
    result = recorder.run()
    by_stream = ", ".join(f"{k} {v}" for k, v in result.lost_by_stream.items())
    lost = "no samples lost" if not result.lost else f"{result.lost} samples LOST ({by_stream})"
    counts = ", ".join(f"{t} {n}" for t, n in result.counts.items())
    click.echo(f"recorded {output} ({result.reason}, {result.wall_s:.1f} s, "
               f"{result.reconnects} reconnects, {lost}): {counts}")
    sys.exit(result.exit_code)
