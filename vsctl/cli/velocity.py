"""``vsctl velocity``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from vsctl.cli.common import (
    VELOCITY_METHODS,
    config_options,
    echo_json,
    is_stdout,
    output_option,
    progress_options,
    select_options,
    with_config,
)
from vsctl.cli.render import render_velocity_comparison
from vsctl.errors import ConfigError

if TYPE_CHECKING:
    from vsctl.logio.select import Selection


@click.command()
@click.argument("log", type=click.Path(path_type=Path))
@config_options
@click.option("--method", type=click.Choice(VELOCITY_METHODS), default="kalman",
              show_default=True,
              help="rig: the firmware's Euler + Butterworth; zero-phase, kalman (RTS), "
                   "savgol: offline.")
@output_option("CSV of tick, t [s], qd_1 [rad/s], qd_2 [rad/s].", stream=True,
               suffixes=(".csv",))
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON summary.")
@click.option("--compare", "do_compare", is_flag=True,
              help="Score every method (RMS against the logged qd, noise, lag).")
@click.option("--settings", "settings_from", type=click.Choice(["log", "fixed"]), default="log",
              show_default=True,
              help="log: offline settings chosen from the log (q_c by maximum likelihood, "
                   "cutoff and window matched to it); fixed: the same defaults for every rig.")
@click.option("--accel-psd", type=click.FloatRange(min=0.0, min_open=True), default=None,
              help="Kalman process-noise density q_c [(rad/s²)²/Hz], both joints.")
@click.option("--cutoff-hz", type=click.FloatRange(min=0.0, min_open=True), default=None,
              help="zero-phase Butterworth cutoff [Hz], both joints.")
@click.option("--window-s", type=click.FloatRange(min=0.0, min_open=True), default=None,
              help="Savitzky–Golay window [s], both joints.")
@select_options
@progress_options
def velocity(log: Path, config_files: tuple[Path, ...], overrides: tuple[str, ...],
             method: str, output: Path | None, force: bool, as_json: bool,
             do_compare: bool, settings_from: str, accel_psd: float | None,
             cutoff_hz: float | None, window_s: float | None,
             select: Selection | None) -> None:
    """Joint velocity from a log's encoder counts (-c/--set change the log's configuration,
    e.g. the rig filter). With --from/--to the estimators run on the window's counts alone."""
    import numpy as np

    from vsctl.analysis.velocity import Estimators, SettingsRequest, compare, encoder_data
    from vsctl.logio.reader import read_log
    from vsctl.outputs import check_output

    if is_stdout(output) and (as_json or do_compare):
        raise ConfigError("-o - writes the table to stdout: it cannot share it with "
                          "--json or --compare")
    if output is not None and not is_stdout(output):
        check_output(output, force)  # before the work, not after
    trial = with_config(read_log(log, select=select), config_files, overrides)
    request = SettingsRequest(settings_from == "fixed", accel_psd, cutoff_hz, window_s)
    estimators = Estimators(encoder_data(trial), request)
    data = estimators.data
    qd = estimators.velocity(method)
    if output is not None:
        from vsctl.logio.tables import write_velocity_csv  # pandas: only to write the table

        write_velocity_csv(output, data.tick, data.t, qd, force=force)
        if is_stdout(output):
            return  # stdout holds the table
    diff = np.sqrt(np.mean((qd - data.qd_logged) ** 2, axis=0))
    summary: dict[str, object] = {
        "method": method, "ticks": len(qd), "rms_vs_logged_qd": diff.tolist(),
        "max_abs_vs_logged_qd": np.max(np.abs(qd - data.qd_logged), axis=0).tolist(),
        "output": str(output) if output else None,
        "window": trial.window.as_dict() if trial.window else None,
        "settings": estimators.settings(method)}
    comparison = compare(trial, request=request) if do_compare else None
    if as_json:
        if comparison is not None:
            summary["compare"] = comparison.as_dict()
        echo_json(summary)
        return
    click.echo(f"{method}: {len(qd)} ticks; RMS difference from the logged qd "
               f"{diff[0]:.3g}, {diff[1]:.3g} rad/s" + (f"; wrote {output}" if output else "")
               + (f" (window {trial.window.label()})" if trial.window else ""))
    click.echo(_render_settings(method, estimators.settings(method)))
    if comparison is not None:
        click.echo(render_velocity_comparison(comparison))
        for m, s in comparison.settings.items():
            if m != method:
                click.echo(_render_settings(m, s))


def _render_settings(method: str, settings: dict[str, Any]) -> str:
    """One line per setting: its value per joint and how it was chosen."""
    lines = [f"  {method} settings:"]
    for name, s in settings.items():
        if not isinstance(s, dict):
            lines.append(f"    {name}: {s}")
        elif "value" in s:
            lines.append(f"    {name}: {', '.join(format(x, '.4g') for x in s['value'])} — "
                         f"{s['how']}")
        else:
            rest = ", ".join(f"{k} {format(v, '.4g') if isinstance(v, float) else v}"
                             for k, v in s.items() if k != "how")
            lines.append(f"    {name}: {rest} — {s['how']}")
    return "\n".join(lines)
