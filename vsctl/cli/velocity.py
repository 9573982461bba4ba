"""``vsctl velocity``."""

from __future__ import annotations

from pathlib import Path

import click

from vsctl.cli.choices import VELOCITY_METHODS
from vsctl.cli.common import echo_json
from vsctl.cli.render import render_velocity_comparison


@click.command()
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--method", type=click.Choice(VELOCITY_METHODS), default="kalman", show_default=True,
              help="rig: the firmware's Euler + Butterworth; zero-phase, kalman (RTS), "
                   "savgol: offline.")
@click.option("-o", "--output", type=click.Path(path_type=Path),
              help="Write tick,t,qd1,qd2 as CSV.")
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON summary.")
@click.option("--compare", "do_compare", is_flag=True,
              help="Score every method (RMS against the logged qd, noise, lag).")
def velocity(log: Path, method: str, output: Path | None, force: bool, as_json: bool,
             do_compare: bool) -> None:
    """Joint velocity from a log's encoder counts."""
    import numpy as np

    from vsctl.analysis.velocity import compare, encoder_data, estimate
    from vsctl.logio.reader import read_log
    from vsctl.logio.tables import write_velocity_csv
    from vsctl.outputs import check_output

    if output is not None:
        check_output(output, force)  # before the work, not after
    trial = read_log(log)
    data = encoder_data(trial)
    qd = estimate(data, method)
    if output is not None:
        write_velocity_csv(output, data.tick, data.t, qd, force=force)
    diff = np.sqrt(np.mean((qd - data.qd_logged) ** 2, axis=0))
    summary: dict[str, object] = {
        "method": method, "ticks": len(qd), "rms_vs_logged_qd": diff.tolist(),
        "max_abs_vs_logged_qd": np.max(np.abs(qd - data.qd_logged), axis=0).tolist(),
        "output": str(output) if output else None}
    comparison = compare(trial) if do_compare else None
    if as_json:
        if comparison is not None:
            summary["compare"] = comparison.as_dict()
        echo_json(summary)
        return
    click.echo(f"{method}: {len(qd)} ticks; RMS difference from the logged qd "
               f"{diff[0]:.3g}, {diff[1]:.3g} rad/s" + (f"; wrote {output}" if output else ""))
    if comparison is not None:
        click.echo(render_velocity_comparison(comparison))
