"""``vsctl demo``: the main job on the built-in simulated rig."""

from __future__ import annotations

from pathlib import Path

import click

from vsctl.cli.common import echo_json, progress_options


@click.command()
@click.option("-O", "--output-dir", type=click.Path(path_type=Path, file_okay=False),
              default=Path("reports"), show_default=True,
              help="Parent folder; the demo writes into a new demo-<time>/ folder inside.")
@click.option("--json", "as_json", is_flag=True,
              help="Print every figure as JSON instead of the lines.")
@click.option("--short", is_flag=True,
              help="Shorter experiments (8 s circles, a 5-speed sweep): checks the pipeline "
                   "in a fraction of the time; the figures are not the paper's.")
@progress_options
def demo(output_dir: Path, as_json: bool, short: bool) -> None:
    """The paper's experiment end to end on the simulated rig: record both controllers,
    replay, identify friction, write a report."""
    from vsctl.cli.main import invoked_as
    from vsctl.demo import run_demo

    results = run_demo(output_dir, echo=(lambda s: None) if as_json else click.echo,
                       short=short, warn=lambda s: click.echo(s, err=True), vsctl=invoked_as())
    if as_json:
        echo_json(results)
