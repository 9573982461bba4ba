"""``vsctl demo``: the main job on the built-in simulated rig."""

from __future__ import annotations

from pathlib import Path

import click

from vsctl.demo import run_demo


@click.command()
@click.option("-o", "--output-dir", type=click.Path(path_type=Path, file_okay=False),
              default=Path("reports"), show_default=True, help="Folder for the demo's files.")
@click.option("--force", is_flag=True, help="Overwrite the demo's earlier files.")
def demo(output_dir: Path, force: bool) -> None:
    """Run the paper's trial on the simulated rig and summarise it."""
    run_demo(output_dir, force=force, echo=click.echo)
