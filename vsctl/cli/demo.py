"""``vsctl demo``: the main job on the built-in simulated rig."""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.option("-o", "--output-dir", type=click.Path(path_type=Path, file_okay=False),
              default=Path("reports"), show_default=True,
              help="Parent folder; the demo writes into a new demo-<time>/ folder inside.")
def demo(output_dir: Path) -> None:
    """The paper's experiment end to end on the simulated rig: record both controllers,
    replay, identify friction, write a report."""
    from vsctl.demo import run_demo

    run_demo(output_dir, echo=click.echo)
