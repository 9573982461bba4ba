"""Do the rigd tests notice a wrong C kernel? Plants one known bug at a time in a copy of
rigd/, builds it, and runs the record/replay tests against that daemon (VSCTL_RIGD): each
mutant must fail them. Prints one line per mutant and the count caught (goal: all).

Usage: python benchmarks/rigd_mutation_check.py
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TESTS = "replay_reproduces or velocity or every_sample"

MUTANTS = [  # file, original, mutant, what it breaks
    ("src/sosm.c", "- k1 * tanh(vs * sd[0])", "+ k1 * tanh(vs * sd[0])",
     "the sign of γs2·tanh(vs Ssδ) in eq. 22"),
    ("src/sosm.c", "row1[n] = fabs(qd[0]) * t1", "row1[n] = qd[0] * t1",
     "q̇ for |q̇| in Yf (eq. 39)"),
    ("src/sosm.c", "rls_update(s->cal_m, s->cal_p, r, d, p->cal_forget);",
     "rls_update(s->cal_m, s->cal_p, r, d, 1.0);", "no forgetting in the flow calibration"),
    ("src/firmware.c", "long k_cap = fw_capture_tick(f.t_capture, c->control_hz);",
     "long k_cap = fw_capture_tick(f.t_capture, c->control_hz) - 1;",
     "the encoder angle latched one tick early for the image prediction"),
    ("src/models.c", "double code = fw_round(", "double code = floor(",
     "DAC codes truncated instead of rounded"),
    ("src/velocity.c", "z[n - 1] = f->b[n] * x - f->a[n] * y;",
     "z[n - 1] = f->b[n] * x - f->a[n] * y * 1.000001;",
     "a Butterworth coefficient off by 1e-6"),
]


def main() -> None:
    caught = 0
    with tempfile.TemporaryDirectory() as d:
        for path, old, new, what in MUTANTS:
            copy = Path(d) / "rigd"
            shutil.rmtree(copy, ignore_errors=True)
            shutil.copytree(ROOT / "rigd", copy, ignore=shutil.ignore_patterns("build"))
            src = copy / path
            text = src.read_text()
            assert old in text, (path, old)
            src.write_text(text.replace(old, new, 1))
            subprocess.run(["make", "-s", "-C", str(copy), "build/vsctl-rigd"], check=True)
            env = {**os.environ, "VSCTL_RIGD": str(copy / "build" / "vsctl-rigd")}
            done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p",
                                   "no:cacheprovider", "tests/rigd/test_record_replay.py",
                                   "-k", TESTS], cwd=ROOT, env=env, capture_output=True,
                                  text=True)
            failed = done.returncode != 0
            caught += failed
            print(f"{'caught' if failed else 'MISSED'}: {what} ({path})")
    print(f"{caught} of {len(MUTANTS)} planted C-kernel bugs fail the rigd tests")


if __name__ == "__main__":
    main()
