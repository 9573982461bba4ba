"""``vsctl export``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import click

from vsctl.cli.common import echo_json, progress_options, select_options

if TYPE_CHECKING:
    from vsctl.logio.select import Selection


@click.command()
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--format", "fmt", type=click.Choice(["csv", "parquet"]), default="csv",
              show_default=True, help="Table format (parquet needs the parquet extra).")
@click.option("-O", "--output-dir", type=click.Path(path_type=Path, file_okay=False),
              required=True, help="Folder for one table per channel.")
@click.option("--force", is_flag=True, help="Overwrite existing tables.")
@click.option("--json", "as_json", is_flag=True, help="Print the tables written as JSON.")
@select_options
@progress_options
def export(log: Path, fmt: str, output_dir: Path, force: bool, as_json: bool,
           select: Selection | None) -> None:
    """One table per channel (pandas): array fields as field_1, field_2, ..., units in the
    header, e.g. qd_1 [rad/s]. With --topics/--from/--to only the selected channels and the
    window's rows."""
    from vsctl.logio.export import export_log
    from vsctl.logio.reader import read_log

    result = export_log(read_log(log, select=select), output_dir, fmt, force=force)
    if as_json:
        echo_json({topic: {"path": str(path), "rows": result.rows[topic]}
                   for topic, path in result.files.items()})
        return
    for topic, path in result.files.items():
        click.echo(f"{topic:<20} {result.rows[topic]:7d} rows → {path}")
