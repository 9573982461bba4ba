"""A 40-case sweep on a local Dask cluster with one worker, then two: wall times and ratio."""

from __future__ import annotations

import tempfile
from pathlib import Path

from vsctl.sweep.runner import run_sweep
from vsctl.sweep.spec import load_spec

SPEC = """
[sweep]
duration_s = 4.0
metrics = ["rms_px", "max_abs_tau_1"]
samples = 20
seed = 3
[grid]
"controller.kd" = [[20.0, 1.65], [10.0, 1.0]]
"trajectory.pd_init_s" = [1.0]
[random]
"estimates.alpha" = {uniform = [700, 900]}
"""


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        spec_path = Path(tmp) / "spec.toml"
        spec_path.write_text(SPEC)
        spec = load_spec(spec_path)
        walls = {}
        for workers in (1, 2):
            out = run_sweep(spec, Path(tmp) / f"r{workers}.csv", workers=workers)
            assert out.failed == 0 and out.done == 40
            walls[workers] = out.wall_s
    print(f"40-case sweep (4 s trials): 1 worker {walls[1]:.1f} s, 2 workers {walls[2]:.1f} s "
          f"→ {walls[1] / walls[2]:.2f}x (target ≥ 1.7x on this 2-core machine)")


if __name__ == "__main__":
    main()
