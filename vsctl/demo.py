"""The demo: the paper's scenario end to end on the built-in simulated rig."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from vsctl.analysis.tracking import tracking_summary
from vsctl.config.load import load_config
from vsctl.errors import VsctlError
from vsctl.logio.reader import read_log
from vsctl.sim.trial import simulate_to_file


def run_demo(out_dir: Path, *, force: bool, echo: Callable[[str], None]) -> dict[str, object]:
    """Simulate the paper's 30 s circle with each controller and print the headline figures."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise VsctlError(f"{out_dir}: cannot create the output folder ({err.strerror})") from None
    results: dict[str, object] = {}
    for kind in ("sosm-friction", "sosm"):
        path = out_dir / f"demo-circle-{kind}.mcap"
        echo(f"simulating the paper's circle with {kind} → {path}")
        config = load_config(overrides=[f"controller.kind={kind}"])
        sim = simulate_to_file(config, path, force=force)
        s = tracking_summary(read_log(path))
        echo(f"  {sim.duration_s:g} s trial in {sim.wall_s:.1f} s: RMS error {s.rms_px:.2f} px, "
             f"last 10 s {s.rms_last10_px:.2f} px (max {s.max_last10_px:.2f} px), "
             f"max |τ| {s.max_abs_tau[0]:.2f} / {s.max_abs_tau[1]:.2f} N·m, "
             f"{s.saturated_ticks} saturated ticks")
        results[kind] = s.as_dict()
    echo(f"logs are in {out_dir}/; inspect one with: vsctl info {out_dir}/demo-circle-sosm.mcap")
    return results
