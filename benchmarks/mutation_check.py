"""Plant known bugs in the kernels one at a time and see whether the tests notice.

Each mutant is a plain text replacement of an exact anchor string in one file, made in a
temporary copy of the repository (the working tree as it is, uncommitted changes included; the
checkout itself is never touched). For each mutant the relevant test files run with ``pytest -x``
in the copy, the file is restored, and the next mutant follows. A mutant is *caught* when the
tests fail (pytest exit 1). Before any mutant, every anchor is checked to occur in its file the
expected number of times — if code moved, the script stops with an error naming the mutant
instead of reporting a score over mutants that were never planted — and the unmutated copy must
pass every test file used (else "caught" would mean nothing).

    python benchmarks/mutation_check.py              # every mutant, prints the table and score
    python benchmarks/mutation_check.py --list       # the mutants and their test files
    python benchmarks/mutation_check.py --only stribeck-exponent --only dac-rounding

Exit status 0 when every mutant run was caught, 1 otherwise, 2 when an anchor is missing or the
baseline fails. docs/testing.md records the last score. The list holds the 15 mutants #20 asks
for — the 7 its audit found uncaught, then 8 more in the kernels (controller, plant, LuGre, camera,
rig filter, DAC) — and a few beyond. The numba cache of the runs lives in the temporary copy.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutant:
    name: str
    path: str  # file, relative to the repository root
    anchor: str  # exact text to replace
    replacement: str
    tests: tuple[str, ...]  # test files (or node ids) that should catch it
    count: int = 1  # how many times the anchor occurs (all are replaced)
    select: str = ""  # pytest -k expression within ``tests`` (e.g. the one behaviour it breaks)
    required: bool = False  # one of the 15 #20 asks for


CONTROL = ("tests/control/test_sosm_equations.py",)
TRIALS = ("tests/control/test_reference_trials.py",)

MUTANTS: tuple[Mutant, ...] = (
    # --- the seven the #20 audit found uncaught ---------------------------------------------
    Mutant("eq22-switching-sign", "vsctl/control/sosm.py",
           "ssd_dot[0] - g1 * sd[0] - k1 * math.tanh(vs * sd[0]),\n"
           "               xsd_ddot[1] - a2 * dxd[1] + ssd_dot[1] - g2 * sd[1] - k2 * "
           "math.tanh(vs * sd[1]))",
           "ssd_dot[0] - g1 * sd[0] + k1 * math.tanh(vs * sd[0]),\n"
           "               xsd_ddot[1] - a2 * dxd[1] + ssd_dot[1] - g2 * sd[1] + k2 * "
           "math.tanh(vs * sd[1]))", CONTROL, required=True),
    Mutant("eq39-speed-not-magnitude", "vsctl/control/sosm.py",
           "row1 = (*row1, abs(qd[0]) * t1, t1, 0.0, 0.0)\n"
           "        row2 = (*row2, 0.0, 0.0, abs(qd[1]) * t2, t2)",
           "row1 = (*row1, qd[0] * t1, t1, 0.0, 0.0)\n"
           "        row2 = (*row2, 0.0, 0.0, qd[1] * t2, t2)", CONTROL, required=True),
    Mutant("camera-latency-one-tick-late", "vsctl/sim/rig.py",
           "k_arr = arrival_tick(t_cap, latency, fs)",
           "k_arr = arrival_tick(t_cap, latency, fs) + 1",
           (*TRIALS, "tests/analysis/test_camera_fit.py"), required=True),
    Mutant("watchdog-never-fires", "vsctl/riglink/server.py",
           'if self._last_request == heard and trial.state == "running":',
           'if False and self._last_request == heard and trial.state == "running":',
           ("tests/riglink/test_server.py", "tests/riglink/test_riglink.py"),
           select="watchdog", required=True),
    Mutant("chunk-record-length-unchecked", "vsctl/logio/chunks.py",
           "            if pos > end:\n"
           '                raise ChunkDamage("has a record running past its end")',
           "            if False:\n"
           '                raise ChunkDamage("has a record running past its end")',
           ("tests/logio/test_damage.py", "tests/logio/test_chunks.py"), required=True),
    Mutant("stribeck-exponent-abs", "vsctl/models/lugre.py",
           "    r = v / vs\n    return fc + (fs - fc) * math.exp(-r * r)",
           "    r = v / vs\n    return fc + (fs - fc) * math.exp(-abs(r))",
           ("tests/models/test_lugre.py", "tests/test_friction_kernels.py"), required=True),
    Mutant("reader-swallows-decoding-bugs", "vsctl/logio/reader.py",
           "        except _RECORD_ERRORS as err:",
           "        except Exception as err:",
           ("tests/logio/test_damage.py",), required=True),
    # --- eight more of the audit's kind, in the kernels -----------------------------------
    Mutant("eq14-integral-sign", "vsctl/control/sosm.py",
           "xr_dot = (xsd_dot[0] - a1 * dx[0] + ssd[0] - g1 * int_s[0] - k1 * int_sign[0],",
           "xr_dot = (xsd_dot[0] - a1 * dx[0] + ssd[0] + g1 * int_s[0] - k1 * int_sign[0],",
           CONTROL, required=True),
    Mutant("eq16-rotation-not-transposed", "vsctl/control/sosm.py",
           "u1 = (c_hat * xr_dot[0] + s_hat * xr_dot[1]) / a_hat",
           "u1 = (c_hat * xr_dot[0] - s_hat * xr_dot[1]) / a_hat", CONTROL, required=True),
    Mutant("eq26-adaptation-sign", "vsctl/control/sosm.py",
           "return tuple(th - dt * g * (y1 * sq[0] + y2 * sq[1]) for th, g, y1, y2 in terms)",
           "return tuple(th + dt * g * (y1 * sq[0] + y2 * sq[1]) for th, g, y1, y2 in terms)",
           CONTROL, required=True),
    Mutant("plant-coriolis-sign", "vsctl/sim/plant.py",
           "r2 = u2 - f2 - hs * w1 * w1", "r2 = u2 - f2 + hs * w1 * w1",
           ("tests/sim/test_plant.py", *TRIALS), required=True),
    Mutant("lugre-damping-dropped", "vsctl/models/lugre.py",
           "return sigma0 * z + sigma1 * z_rate(sigma0, fc, fs, vs, z, v) + sigma2 * v",
           "return sigma0 * z + sigma2 * v",
           ("tests/models/test_lugre.py", "tests/sim/test_plant.py"), required=True),
    Mutant("camera-rotation-sign", "vsctl/models/camera.py",
           "return (c * x[0] - s * x[1], s * x[0] + c * x[1])",
           "return (c * x[0] + s * x[1], -s * x[0] + c * x[1])",
           ("tests/models/test_camera_sensors.py", *TRIALS), required=True),
    Mutant("rig-filter-feedback-sign", "vsctl/velocity/rig.py",
           "new[i] = b[i + 1] * x + z[i + 1] - a[i + 1] * y",
           "new[i] = b[i + 1] * x + z[i + 1] + a[i + 1] * y",
           ("tests/velocity/test_rig_filter.py",), required=True),
    Mutant("dac-truncates", "vsctl/models/sensors.py",
           "code = round(tau * dac.volts_per_nm[joint] / dac.lsb_v)",
           "code = int(tau * dac.volts_per_nm[joint] / dac.lsb_v)",
           ("tests/models/test_camera_sensors.py", *TRIALS), required=True),
    # --- beyond the fifteen -------------------------------------------------------------------
    Mutant("encoder-rounds", "vsctl/models/sensors.py",
           "return math.floor(q * cpr / (2.0 * math.pi))",
           "return round(q * cpr / (2.0 * math.pi))",
           ("tests/models/test_camera_sensors.py", *TRIALS)),
    Mutant("pd-init-damping-sign", "vsctl/control/sosm.py",
           "params.pd_kv[j] * (qd_ref - qd[j])", "params.pd_kv[j] * (qd[j] - qd_ref)",
           (*CONTROL, *TRIALS)),
    Mutant("ssd-grows", "vsctl/control/sosm.py",
           "ssd = (state.ss0[0] * math.exp(-params.kappa_s[0] * tt),",
           "ssd = (state.ss0[0] * math.exp(params.kappa_s[0] * tt),", CONTROL),
    Mutant("calibration-gain-update-sign", "vsctl/control/sosm.py",
           "m_new = (m[0] + k[0] * e0, m[1] + k[1] * e0, m[2] + k[0] * e1, m[3] + k[1] * e1)",
           "m_new = (m[0] - k[0] * e0, m[1] + k[1] * e0, m[2] + k[0] * e1, m[3] + k[1] * e1)",
           (*TRIALS,)),
)


def copy_repo(dest: Path) -> Path:
    """The working tree without VCS data, environments, caches and outputs."""
    ignore = shutil.ignore_patterns(".git", ".venv", "__pycache__", ".pytest_cache",
                                    ".hypothesis", ".mypy_cache", ".ruff_cache", "reports",
                                    "*.egg-info", "build", "dist")
    shutil.copytree(ROOT, dest / "repo", ignore=ignore)
    return dest / "repo"


def check_anchors(mutants: tuple[Mutant, ...]) -> list[str]:
    problems = []
    for m in mutants:
        text = (ROOT / m.path).read_text("utf-8")
        found = text.count(m.anchor)
        if found != m.count:
            problems.append(f"{m.name}: anchor found {found}× in {m.path}, expected {m.count}× "
                            "(the code moved: update the mutant)")
        for t in m.tests:
            if not (ROOT / t.split("::")[0]).exists():
                problems.append(f"{m.name}: test file {t} does not exist")
    return problems


def run_tests(repo: Path, tests: tuple[str, ...], timeout: float, select: str = ""
              ) -> tuple[int, float, str]:
    env = {**os.environ, "PYTHONPATH": str(repo), "PYTHONDONTWRITEBYTECODE": "1",
           "NUMBA_CACHE_DIR": str(repo.parent / "numba-cache")}
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests,
           *(["-k", select] if select else [])]
    start = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=repo, env=env, capture_output=True, text=True,
                              timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        return -1, time.perf_counter() - start, "timeout"
    lines = proc.stdout.strip().splitlines() or [""]
    failed = [ln for ln in lines if ln.startswith(("FAILED", "ERROR"))]
    return proc.returncode, time.perf_counter() - start, "; ".join([*failed[:1], lines[-1]])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", action="append", default=[], metavar="NAME",
                    help="run only this mutant (repeatable)")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--timeout", type=float, default=600.0, help="per test run, s")
    ap.add_argument("--no-baseline", action="store_true",
                    help="skip the unmutated run (only if it was just run and passed)")
    args = ap.parse_args()
    names = {m.name for m in MUTANTS}
    unknown = [n for n in args.only if n not in names]
    if unknown:
        print(f"mutation_check: unknown mutant(s) {', '.join(unknown)}", file=sys.stderr)
        return 2
    chosen = tuple(m for m in MUTANTS if not args.only or m.name in args.only)
    if args.list:
        for m in chosen:
            print(f"{m.name:34s} {'req' if m.required else '   '} {m.path:28s} "
                  f"{' '.join(m.tests)}")
        return 0
    problems = check_anchors(MUTANTS)
    if problems:
        for p in problems:
            print(f"mutation_check: error: {p}", file=sys.stderr)
        return 2

    with tempfile.TemporaryDirectory(prefix="vsctl-mutants-") as tmp:
        repo = copy_repo(Path(tmp))
        untested: set[str] = set()
        if not args.no_baseline:
            # the unselected test files together, each -k selection apart
            runs = [(tuple(dict.fromkeys(t for m in chosen if not m.select for t in m.tests)),
                     "")]
            runs += list(dict.fromkeys((m.tests, m.select) for m in chosen if m.select))
            for tests, select in runs:
                if not tests:
                    continue
                code, wall, tail = run_tests(repo, tests, args.timeout, select)
                what = " ".join(tests) + (f" -k {select}" if select else "")
                print(f"baseline (no mutant) {what}: {tail} [{wall:.0f} s]", flush=True)
                if code == 5:  # no test selected: those mutants cannot be caught
                    untested |= {m.name for m in chosen if (m.tests, m.select) ==
                                 (tests, select)}
                elif code != 0:
                    print("mutation_check: error: the tests fail without a mutant",
                          file=sys.stderr)
                    return 2
        rows = []
        for m in chosen:
            if m.name in untested:
                rows.append((m, "NOT caught (no test)", ""))
                print(f"{m.name:34s} NOT caught: no test selected by -k {m.select}",
                      flush=True)
                continue
            target = repo / m.path
            original = target.read_text("utf-8")
            target.write_text(original.replace(m.anchor, m.replacement), "utf-8")
            try:
                code, wall, tail = run_tests(repo, m.tests, args.timeout)
            finally:
                target.write_text(original, "utf-8")
            verdict = {1: "caught", 0: "NOT caught", 5: "NOT caught (no test)"}.get(
                code, f"error (exit {code})")
            first = tail.split("; ")[0].removeprefix("FAILED ") if code == 1 else ""
            rows.append((m, verdict, first.split("[")[0].removeprefix("tests/")))
            print(f"{m.name:34s} {verdict:12s} {wall:5.0f} s  {tail}", flush=True)

    caught = sum(v == "caught" for _, v, _ in rows)
    print()
    print("| mutant | file | #20 list | tests run | first failing test | result |")
    print("|---|---|---|---|---|---|")
    for m, v, first in rows:
        sel = f" -k {m.select}" if m.select else ""
        print(f"| {m.name} | `{m.path}` | {'yes' if m.required else ''} | "
              f"{', '.join(t.removeprefix('tests/') for t in m.tests)}{sel} | {first} | {v} |")
    print()
    print(f"score: {caught}/{len(rows)} mutants caught")
    return 0 if caught == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
