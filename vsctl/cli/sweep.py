"""``vsctl sweep`` and ``vsctl batch``."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from vsctl.cli.common import BATCH_COMMANDS, echo_json, output_option, progress_options
from vsctl.errors import VsctlError

RESULTS = (".csv", ".parquet")


def _check_plot(ctx: click.Context, param: click.Parameter, value: Path | None) -> Path | None:
    if value is not None and value.suffix.lower() != ".png":
        raise click.BadParameter(f"{value}: the plot is a .png file", ctx, param)
    return value


@click.command()
@click.argument("spec", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--scheduler", metavar="tcp://HOST:8786",
              help="An existing Dask scheduler (default: a local cluster on every core).")
@click.option("--workers", type=click.IntRange(1, 512), help="Local cluster size.")
@output_option("Results table, .csv or .parquet, written as cases finish.", stream=False,
               suffixes=RESULTS, required=True)
@click.option("--plot", type=click.Path(path_type=Path, dir_okay=False), callback=_check_plot,
              help="Also draw every metric against every swept key (PNG).")
@click.option("--resume", is_flag=True, help="Skip the cases already in the results.")
@click.option("--force", is_flag=True, help="Start over, replacing existing results (and "
              "the plot).")
@click.option("--json", "as_json", is_flag=True, help="Print the outcome as JSON.")
@progress_options
def sweep(spec: Path, scheduler: str | None, workers: int | None, output: Path,
          plot: Path | None, resume: bool, force: bool, as_json: bool) -> None:
    """Closed-loop simulated trials over parameter grids and random ranges, on Dask (exit 1
    when a case failed; its error is in the results)."""
    from vsctl.outputs import check_output
    from vsctl.progress import count
    from vsctl.sweep.runner import run_sweep
    from vsctl.sweep.spec import load_spec
    from vsctl.sweep.summary import plot_sweep, summary_text

    need_dask("sweep")
    plan = load_spec(spec)
    plant = plan.plant_source()
    if plot is not None:
        check_output(plot, force)  # before the work, not after
    outcome = run_sweep(plan, output, scheduler=scheduler, workers=workers, resume=resume,
                        force=force, echo=lambda s: click.echo(s, err=True))
    png = (plot_sweep(outcome.table, plan.metrics, list(plan.swept), plot)
           if plot is not None else None)
    if as_json:
        echo_json({"output": str(output), "done": outcome.done, "skipped": outcome.skipped,
                   "failed": outcome.failed, "wall_s": outcome.wall_s,
                   "plant": plant.as_dict(),
                   "plot": str(png) if png else None})
    else:
        click.echo(f"{count(outcome.done, 'case')} run in {outcome.wall_s:.1f} s "
                   f"({outcome.skipped} skipped, {outcome.failed} failed) → {output}")
        click.echo(plant.describe())
        click.echo(summary_text(outcome.table, plan.metrics))
        if plot is not None:
            click.echo(f"plot: {png}" if png else "plot: nothing to draw (no case succeeded "
                       "or nothing numeric was swept)")
    sys.exit(1 if outcome.failed else 0)


def need_dask(command: str) -> None:
    """A clear error, naming the extra, when Dask is not installed (before any work)."""
    import importlib.util

    if importlib.util.find_spec("dask") is None or importlib.util.find_spec("distributed") is None:
        raise VsctlError(f"vsctl {command} runs on Dask, an optional extra that is not "
                         "installed: install vsctl with its dask extra (in the clone: "
                         "pip install -e '.[dask]')")


@click.command()
@click.argument("command", type=click.Choice(BATCH_COMMANDS))
@click.argument("logs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--scheduler", metavar="tcp://HOST:8786", help="An existing Dask scheduler.")
@click.option("--workers", type=click.IntRange(1, 512), help="Local cluster size.")
@output_option("One table, .csv or .parquet: a row per log.", stream=False,
               suffixes=RESULTS, required=True)
@click.option("--force", is_flag=True, help="Overwrite an existing table.")
@click.option("--json", "as_json", is_flag=True, help="Print the outcome as JSON.")
@progress_options
def batch(command: str, logs: tuple[Path, ...], scheduler: str | None, workers: int | None,
          output: Path, force: bool, as_json: bool) -> None:
    """Run info, identify-friction, check-sliding or replay over many logs in parallel (exit
    1 when a log failed; its error is in the table)."""
    from vsctl.progress import count
    from vsctl.sweep.batch import run_batch
    from vsctl.sweep.summary import ok_rows

    need_dask("batch")
    table = run_batch(command, list(logs), output, scheduler=scheduler, workers=workers,
                      force=force)
    ok = ok_rows(table)
    failed = [str(p) for p, good in zip(table["log"], ok, strict=True) if not good]
    if as_json:
        echo_json({"output": str(output), "logs": len(table), "failed": failed})
    else:
        click.echo(f"{count(len(table), 'log')}, {len(failed)} failed → {output}")
    sys.exit(1 if failed else 0)
