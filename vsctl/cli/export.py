"""``vsctl export``."""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--format", "fmt", type=click.Choice(["csv", "parquet"]), default="csv",
              show_default=True, help="Table format (parquet needs the parquet extra).")
@click.option("-o", "--output-dir", type=click.Path(path_type=Path, file_okay=False),
              required=True, help="Folder for one table per channel.")
@click.option("--force", is_flag=True, help="Overwrite existing tables.")
def export(log: Path, fmt: str, output_dir: Path, force: bool) -> None:
    """One table per channel (pandas), array fields as field_1, field_2, ..."""
    from vsctl.logio.export import export_log
    from vsctl.logio.reader import read_log

    result = export_log(read_log(log), output_dir, fmt, force=force)
    for topic, path in result.files.items():
        click.echo(f"{topic:<20} {result.rows[topic]:7d} rows → {path}")
