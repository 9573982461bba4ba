"""``vsctl sweep`` and ``vsctl batch``."""

from __future__ import annotations

from pathlib import Path

import click

from vsctl.cli.choices import BATCH_COMMANDS


@click.command()
@click.argument("spec", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--scheduler", metavar="tcp://HOST:8786",
              help="An existing Dask scheduler (default: a local cluster on every core).")
@click.option("--workers", type=click.IntRange(1, 512), help="Local cluster size.")
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True,
              help="Results table, .csv or .parquet, written as cases finish.")
@click.option("--resume", is_flag=True, help="Skip the cases already in the results.")
@click.option("--force", is_flag=True, help="Start over, replacing existing results.")
def sweep(spec: Path, scheduler: str | None, workers: int | None, output: Path, resume: bool,
          force: bool) -> None:
    """Closed-loop simulated trials over parameter grids and random ranges, on Dask."""
    from vsctl.sweep.runner import run_sweep
    from vsctl.sweep.spec import load_spec
    from vsctl.sweep.summary import plot_sweep, summary_text

    plan = load_spec(spec)
    outcome = run_sweep(plan, output, scheduler=scheduler, workers=workers, resume=resume,
                        force=force, echo=lambda s: click.echo(s, err=True))
    click.echo(f"{outcome.done} cases run in {outcome.wall_s:.1f} s ({outcome.skipped} "
               f"skipped, {outcome.failed} failed) → {output}")
    click.echo(summary_text(outcome.table, plan.metrics))
    png = plot_sweep(outcome.table, plan.metrics, list(plan.swept),
                     output.with_suffix(".png"))
    if png is not None:
        click.echo(f"plot: {png}")


@click.command()
@click.argument("command", type=click.Choice(BATCH_COMMANDS))
@click.argument("logs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--scheduler", metavar="tcp://HOST:8786", help="An existing Dask scheduler.")
@click.option("--workers", type=click.IntRange(1, 512), help="Local cluster size.")
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True,
              help="One table, .csv or .parquet: a row per log.")
@click.option("--force", is_flag=True, help="Overwrite an existing table.")
def batch(command: str, logs: tuple[Path, ...], scheduler: str | None, workers: int | None,
          output: Path, force: bool) -> None:
    """Run info, identify-friction, check-sliding or replay over many logs in parallel."""
    from vsctl.sweep.batch import run_batch
    from vsctl.sweep.summary import ok_rows

    table = run_batch(command, list(logs), output, scheduler=scheduler, workers=workers,
                      force=force)
    failed = int((~ok_rows(table)).sum())
    click.echo(f"{len(table)} logs, {failed} failed → {output}")
