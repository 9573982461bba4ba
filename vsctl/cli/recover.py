"""``vsctl recover``."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from vsctl.cli.common import echo_json, output_option


@click.command()
@click.argument("broken", type=click.Path(path_type=Path))
@output_option("The salvaged log (.mcap).", stream=False, suffixes=(".mcap",),
               required=True)
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
@click.option("--json", "as_json", is_flag=True, help="Print what was salvaged as JSON.")
def recover(broken: Path, output: Path, force: bool, as_json: bool) -> None:
    """Salvage a log whose recorder was killed, up to its last complete chunk (exit 3: data
    was lost)."""
    from vsctl.logio.recover import recover as do_recover

    r = do_recover(broken, output, force=force)
    kept = ", ".join(f"{t} {n}" for t, n in sorted(r.messages.items()))
    until = f" up to rig time {r.last_rig_time_s:.3f} s" if r.last_rig_time_s is not None else ""
    if as_json:
        echo_json({"input": str(broken), "output": str(output), "complete": r.complete,
                   "messages": r.messages, "last_rig_time_s": r.last_rig_time_s,
                   "damage": r.damage})
    elif r.complete:
        click.echo(f"{broken} was complete; copied to {output} ({kept})")
    else:
        click.echo(f"salvaged {broken} → {output}{until}: {kept}; the rest was lost "
                   f"({r.damage or 'no footer'})")
    sys.exit(r.exit_code)
