"""``vsctl calibrate-rig``."""

from __future__ import annotations

from pathlib import Path

import click

from vsctl.cli.common import echo_json, output_option, progress_options


@click.command("calibrate-rig")
@click.argument("logs", nargs=-1, required=True, type=click.Path(path_type=Path))
@output_option("Plant file to write (TOML, vsctl-plant/1; -c takes it).", stream=False,
               suffixes=(".toml",), required=True)
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
@click.option("--json", "as_json", is_flag=True, help="Print the calibration as JSON.")
@progress_options
def calibrate_rig(logs: tuple[Path, ...], output: Path, force: bool, as_json: bool) -> None:
    """Calibrate the simulated rig's plant (arm, friction, camera) from a rig's visual-servo,
    friction-sweep and presliding logs (and a bristle log for σ1), and write it as a plant file
    (docs/twin.md)."""
    from vsctl.calibration.calibrate import calibrate_rig as calibrate
    from vsctl.cli.render_calibration import render_calibration
    from vsctl.outputs import atomic_output, check_output

    check_output(output, force)  # before the work, not after
    result = calibrate(list(logs))
    with atomic_output(output, force) as tmp:
        tmp.write_text(result.text, "utf-8")
    if as_json:
        echo_json({"output": str(output), **result.as_dict()})
        return
    click.echo(render_calibration(result))
    click.echo(f"wrote {output} (use it with -c {output})")
