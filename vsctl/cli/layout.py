"""``vsctl layout``."""

from __future__ import annotations

from pathlib import Path

import click

from vsctl.cli.common import config_options, is_stdout, output_option


@click.command()
@config_options
@output_option("The layout file (.json), to import in Foxglove.", stream=True,
               suffixes=(".json",), required=True)
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
def layout(config_files: tuple[Path, ...], overrides: tuple[str, ...], output: Path,
           force: bool) -> None:
    """Write the Foxglove layout that shows a trial as the report does: image plane, pixel
    error, joints, torques with their limits, Ŝq and Ssδ, events. Open a log or a live trial
    (--live) in Foxglove, then import this layout."""
    from vsctl.live.layout import build_layout, layout_text, shipped_layout_text
    from vsctl.outputs import atomic_output

    if config_files or overrides:
        from vsctl.config.load import load_config

        text = layout_text(build_layout(load_config(config_files, overrides)))
    else:
        text = shipped_layout_text()
    if is_stdout(output):
        click.echo(text, nl=False)
        return
    with atomic_output(output, force) as tmp:
        tmp.write_text(text, "utf-8")
    click.echo(f"wrote {output}: import it in Foxglove (Layouts → Import from file)")
