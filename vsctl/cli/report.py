"""``vsctl report``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import click

from vsctl.cli.common import (
    config_options,
    echo_json,
    output_option,
    progress_options,
    select_options,
    with_config,
)

if TYPE_CHECKING:
    from vsctl.logio.select import Selection

DEFAULT_FOLDER = "reports"  # in the working directory: where a report goes without -o


@click.command()
@click.argument("logs", nargs=-1, required=True, type=click.Path(path_type=Path))
@config_options
@output_option("PDF to write (default: reports/<first log's name>.pdf in the working "
               "directory; the reports folder is made if it is missing).", stream=False,
               suffixes=(".pdf",))
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
@click.option("--twin", "twin", type=click.Path(path_type=Path, dir_okay=False),
              help="Add a twin page: each visual-servo log against what this plant file "
                   "predicts for it (validate-twin's gate).")
@click.option("--json", "as_json", is_flag=True, help="Print what was written as JSON.")
@select_options
@progress_options
def report(logs: tuple[Path, ...], config_files: tuple[Path, ...], overrides: tuple[str, ...],
           output: Path | None, force: bool, twin: Path | None, as_json: bool,
           select: Selection | None) -> None:
    """A PDF report: one visual-servo trial or two compared; friction-sweep, presliding and
    bristle logs identified together; or one pd-hold trial (-c/--set change the logs'
    configuration; --from/--to: a report of that window of each visual-servo or pd-hold
    trial, its figures labelled so)."""
    from vsctl.outputs import check_output
    from vsctl.report.drawer import drawing_process

    if len(logs) > 3:
        raise click.UsageError("give one log, two to compare, or a sweep, its ramps and its "
                               "bristle sines")
    out = output or Path(DEFAULT_FOLDER) / f"{logs[0].stem}.pdf"
    made = output is None and not out.parent.exists()
    if made:
        out.parent.mkdir()  # an OSError is the CLI's one error line
    try:
        check_output(out, force)  # before the work, not after
        # started first: it imports matplotlib while the logs are read and analysed here
        with drawing_process() as drawer:
            from vsctl import progress
            from vsctl.logio.reader import read_log
            from vsctl.report import make_report

            trials = [with_config(read_log(p, select=select), config_files, overrides)
                      for p in progress.tracked(logs, "reading", len(logs), "log")]
            result = make_report(trials, out, force=force, drawer=drawer, twin_plant=twin)
    except BaseException:
        if made and not any(out.parent.iterdir()):  # the folder made for a report not written
            out.parent.rmdir()
        raise
    if as_json:
        echo_json({"output": str(result.path), "pages": result.pages, "wall_s": result.wall_s})
        return
    click.echo(f"wrote {result.path}: {len(result.pages)} pages in {result.wall_s:.1f} s "
               f"({', '.join(result.pages)})")
