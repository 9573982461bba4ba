"""Regenerate the PNG renderings of every report page kind in this folder:
``python reports/examples/make_examples.py`` (needs ``pdftoppm``, from poppler-utils).

Kinds: a visual-servo trial alone and two compared (the example logs in firmware_logs/), a
friction identification from the example sweep with simulated pre-sliding ramps, and a pd-hold
trial. Each page becomes ``<kind>-<page number>-<title>.png`` at 60 dpi.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from vsctl.config import load_config
from vsctl.logio import read_log
from vsctl.report import make_report
from vsctl.sim.trial import simulate_to_file

HERE = Path(__file__).resolve().parent
LOGS = HERE.parent.parent / "firmware_logs"
DPI = 60


def main() -> None:
    if shutil.which("pdftoppm") is None:
        raise SystemExit("make_examples: pdftoppm not found (install poppler-utils)")
    for old in HERE.glob("*.png"):
        old.unlink()
    with tempfile.TemporaryDirectory() as tmp:
        pre = Path(tmp) / "presliding.mcap"
        hold = Path(tmp) / "pd-hold.mcap"
        simulate_to_file(load_config(), pre, experiment="presliding")
        simulate_to_file(load_config(), hold, experiment="pd-hold")
        kinds = {
            "servo": [LOGS / "sim-circle-sosm-friction.mcap"],
            "compared": [LOGS / "sim-circle-sosm-friction.mcap", LOGS / "sim-circle-sosm.mcap"],
            "friction": [LOGS / "sim-friction-sweep.mcap", pre],
            "pd-hold": [hold],
        }
        for kind, paths in kinds.items():
            pdf = Path(tmp) / f"{kind}.pdf"
            result = make_report([read_log(p) for p in paths], pdf)
            stem = Path(tmp) / kind
            subprocess.run(["pdftoppm", "-png", "-r", str(DPI), str(pdf), str(stem)], check=True)
            pngs = sorted(Path(tmp).glob(f"{kind}-*.png"),
                          key=lambda p: int(p.stem.rsplit("-", 1)[1]))
            for n, (png, title) in enumerate(zip(pngs, result.pages, strict=True), start=1):
                slug = re.sub(r"[^a-z0-9]+", "-", title.lower()).strip("-")
                shutil.move(png, HERE / f"{kind}-{n}-{slug}.png")
            print(f"{kind}: {len(result.pages)} pages ({', '.join(result.pages)})")


if __name__ == "__main__":
    main()
