"""``vsctl rig serve``: the simulated acquisition daemon."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import click

from vsctl.cli.common import read_token
from vsctl.errors import ConfigError


@click.group()
def rig() -> None:
    """The rig side of vsctl-rig/2."""


def _log(text: str) -> None:
    click.echo(f"{dt.datetime.now():%H:%M:%S} {text}", err=True)


@rig.command()
@click.option("--sim", is_flag=True, help="Serve the built-in simulated rig (required: vsctl "
              "has no hardware daemon).")
@click.option("--host", default="127.0.0.1", show_default=True,
              help="Address to listen on; beyond loopback only with --token-file.")
@click.option("--port", type=click.IntRange(0, 65535), default=7411, show_default=True)
@click.option("--speed", type=click.Choice(["1", "max"]), default="1", show_default=True,
              help="Real-time pacing, or as fast as the client reads.")
@click.option("--token-file", type=click.Path(path_type=Path, dir_okay=False),
              help="Shared secret: clients must prove they know it (challenge-response).")
@click.option("--idle-timeout", "idle_s", type=click.FloatRange(0.1, 86400), default=60.0,
              show_default=True, help="Close a connection that sends no request for this "
              "many seconds.")
@click.option("--max-connections", type=click.IntRange(1, 1024), default=32,
              show_default=True, help="Connections served at once; more are refused.")
def serve(sim: bool, host: str, port: int, speed: str, token_file: Path | None,
          idle_s: float, max_connections: int) -> None:
    """Run the simulated rig daemon until stopped (Ctrl-C); one trial after another."""
    from vsctl.riglink.server import SimRigDaemon

    if not sim:
        raise ConfigError("vsctl rig serve needs --sim: the real rig runs its own daemon")
    token = read_token(token_file) if token_file else None
    daemon = SimRigDaemon(host, port, speed, token, log=_log, idle_s=idle_s,
                          max_connections=max_connections)
    import asyncio

    try:
        asyncio.run(daemon.serve_forever())
    except KeyboardInterrupt:
        _log("stopped")
