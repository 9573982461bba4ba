"""``vsctl report``."""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.argument("logs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path),
              help="PDF to write (default: reports/<first log's name>.pdf).")
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
def report(logs: tuple[Path, ...], output: Path | None, force: bool) -> None:
    """A PDF report of one trial, or two overlaid for comparison."""
    from vsctl.logio.reader import read_log
    from vsctl.report import make_report

    if len(logs) > 2:
        raise click.UsageError("give one log, or two to compare")
    out = output or Path("reports") / f"{logs[0].stem}.pdf"
    result = make_report([read_log(p) for p in logs], out, force=force)
    click.echo(f"wrote {result.path}: {len(result.pages)} pages in {result.wall_s:.1f} s "
               f"({', '.join(result.pages)})")
