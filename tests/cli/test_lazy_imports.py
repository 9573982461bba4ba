"""``vsctl --help`` and every ``vsctl CMD --help`` load click and nothing heavy (the start
time this buys is measured by benchmarks/cli_start.py)."""

import subprocess
import sys

HEAVY = ("numpy", "scipy", "pandas", "matplotlib", "mcap", "numba", "dask", "orjson", "tqdm")

PROBE = """
import contextlib, io, sys
from vsctl.cli.main import COMMANDS, main
for args in [["--help"], *([c, "--help"] for c in sorted(COMMANDS)), ["rig", "serve", "--help"]]:
    with contextlib.redirect_stdout(io.StringIO()):
        try:
            main(args)
        except SystemExit:
            pass
print(" ".join(sorted({m.split(".")[0] for m in sys.modules})))
"""


def test_no_help_imports_a_heavy_module():
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                          timeout=120, check=True)
    loaded = set(done.stdout.split())
    assert "click" in loaded
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))
