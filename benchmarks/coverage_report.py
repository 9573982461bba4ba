"""Branch coverage of vsctl, measured in shards that finish on this machine (docs/testing.md).

The whole suite under coverage with ``NUMBA_DISABLE_JIT=1`` does not finish in useful time (the
compiled kernels run as Python under a tracer: the paper's 30 s trials and the report tests take
hours). With the JIT on, though, coverage.py cannot see inside a compiled kernel — its body runs
as machine code — so the measurement is made of two kinds of shard, combined:

* **JIT on**: the whole suite, one shard a test folder (and one for the top-level test files),
  so a shard that fails or is stopped loses only its own data. It measures everything but the
  bodies of the ``@kernel`` functions. numba's own coverage hook (``NUMBA_JIT_COVERAGE``, off by
  default) is kept off: it marks the lines the *compiler* visited, not the ones that ran.
* **JIT off**: the tests of the modules with compiled kernels (:data:`KERNEL_MODULES`), whose
  kernels then run as Python and are traced.

``coverage combine`` takes the union of the arcs; ``tests/coverage_by_package.py`` prints the
table per package and, with ``--missing``, every branch not taken. Each shard is run under
``nice -n 19`` (the machine is shared).

    .venv/bin/python benchmarks/coverage_report.py                  # all shards, then the table
    .venv/bin/python benchmarks/coverage_report.py --list           # the shards
    .venv/bin/python benchmarks/coverage_report.py --shard jit-off-units  # one (repeatable)
    .venv/bin/python benchmarks/coverage_report.py --report-only    # the table from the data kept

The data is kept in ``--data`` (default ``/tmp/vsctl-coverage``); a shard run again replaces its
own data only. Each shard keeps a fingerprint of every vsctl source file as it ran
(``sources.json``); when combining, a shard's data of a file changed since is left out (its
line numbers are no longer the file's), and the script prints which. ``--extra NAME --tests
PATH…`` runs a shard of the given tests (JIT on), e.g. tests written after the shards ran.
``--previous DIR --previous-root PATH --previous-since REV`` adds an earlier run's shards not
run here (``prev-<shard>``), for the files no commit since REV touched.
Prints each shard's time and pytest's exit status; exit status 1 when a shard's tests failed
(its data is still combined, and the table says so).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import coverage

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "tests" / "coverage.ini"

#: The modules with ``@kernel`` functions (numba-compiled; invisible to coverage with the JIT on).
KERNEL_MODULES = (
    "vsctl/control/sosm_kernel.py", "vsctl/control/experiments.py",
    "vsctl/models/arm.py", "vsctl/models/camera.py", "vsctl/models/lugre.py",
    "vsctl/models/sensors.py", "vsctl/sim/plant.py", "vsctl/sim/loop.py",
    "vsctl/velocity/rig.py", "vsctl/velocity/offline.py",
    "vsctl/analysis/friction/joint_sim.py", "vsctl/logio/kernels.py",
    "vsctl/logio/bulk_kernels.py",
)

#: Their tests, run with the JIT off, in two shards: the controller, plant and loop kernels
#: (their unit tests and the reference trials, which run the loop, controller and experiments
#: end to end), and the other kernels' unit tests (logio/test_kernels.py skips itself with the
#: JIT off; logio/test_cov_kernels.py runs the tokenizer's cases at a size Python affords).
#: Tests that read simulated logs (the velocity command's, the shared estimates') are left to
#: the JIT-on shards: with the JIT off, simulating their 30 s session logs alone would take
#: most of an hour here.
JIT_OFF_TESTS = {
    "jit-off-control-models-sim": ("tests/models", "tests/control", "tests/sim"),
    "jit-off-units": (
        "tests/velocity/test_rig_filter.py", "tests/velocity/test_offline.py",
        "tests/velocity/test_quantised_threshold.py", "tests/velocity/test_settings.py",
        "tests/test_friction_kernels.py", "tests/logio/test_kernels.py",
        "tests/logio/test_cov_kernels.py", "tests/logio/test_cov_chunks.py",
        "tests/logio/test_damage.py::test_a_chunk_record_with_a_wrong_length_is_damage_and_keeps_nothing",
        "tests/logio/test_damage.py::test_a_well_framed_chunk_is_read_whole",
        "tests/logio/test_bulk.py", "tests/logio/test_bulk_tail.py",
    ),
}

#: Tests that cannot pass under coverage, left out of every shard, and why.
NOT_UNDER_COVERAGE = {
    "tests/logio/test_outputs.py::test_a_full_disk_is_one_line_and_leaves_nothing":
        "its subprocess runs under a 20 kB file-size limit (a full disk), which coverage's own "
        "data file in that subprocess exceeds: an extra warning line on stderr, and the "
        "subprocess's coverage is lost anyway",
}


@dataclass(frozen=True)
class Shard:
    name: str
    tests: tuple[str, ...]
    jit: bool


def shards() -> list[Shard]:
    """One JIT-on shard a test folder, one for the top-level test files, then the JIT-off ones."""
    tests = ROOT / "tests"
    folders = sorted(p for p in tests.iterdir() if p.is_dir() and (p / "__init__.py").exists())
    top = sorted(str(p.relative_to(ROOT)) for p in tests.glob("test_*.py"))
    out = [Shard(f"jit-on-{p.name}", (str(p.relative_to(ROOT)),), True) for p in folders]
    out.append(Shard("jit-on-top", tuple(top), True))
    for name, paths in JIT_OFF_TESTS.items():
        out.append(Shard(name, paths, False))
    return out


def fingerprints() -> dict[str, str]:
    """sha256 of every vsctl source file, by its path under the repository."""
    return {str(p.relative_to(ROOT)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted((ROOT / "vsctl").rglob("*.py"))}


def run_shard(shard: Shard, data: Path) -> tuple[int, float]:
    """Run one shard's tests under coverage; its data files go to ``data/<shard>/``, with the
    sources' fingerprints as the shard starts."""
    where = data / shard.name
    shutil.rmtree(where, ignore_errors=True)
    where.mkdir(parents=True)
    (where / "sources.json").write_text(json.dumps(fingerprints(), indent=0))
    env = dict(os.environ)
    env["COVERAGE_FILE"] = str(where / ".coverage")  # absolute: subprocesses add to it
    env["NUMBA_JIT_COVERAGE"] = "0"  # compiled lines are not executed lines
    env.pop("NUMBA_DISABLE_JIT", None)
    if not shard.jit:
        env["NUMBA_DISABLE_JIT"] = "1"
    cmd = ["nice", "-n", "19", sys.executable, "-m", "coverage", "run",
           f"--rcfile={CONFIG}", "-m", "pytest", *shard.tests, "-q", "-p", "no:cacheprovider",
           *(f"--deselect={t}" for t in NOT_UNDER_COVERAGE)]
    start = time.perf_counter()
    with open(where / "pytest.log", "w") as log:
        rc = subprocess.run(cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
                            check=False).returncode
    elapsed = time.perf_counter() - start
    (where / "status").write_text(f"{rc} {elapsed:.0f}\n")
    return rc, elapsed


def keep_only(data_file: Path, keep: set[str]) -> None:
    """Rewrite a coverage data file keeping the arcs of the files in ``keep`` (absolute paths);
    the other files of this tree stay measured with none (a file no shard measured as it is
    now counts as not covered), files gone from it are dropped."""
    cd = coverage.CoverageData(basename=str(data_file))
    cd.read()
    here = {str(ROOT / f) for f in fingerprints()}
    measured = [f for f in cd.measured_files() if f in here]
    arcs = {f: cd.arcs(f) or [] for f in measured if f in keep}
    data_file.unlink()
    out = coverage.CoverageData(basename=str(data_file))
    out.add_arcs(arcs)
    out.touch_files(measured)
    out.write()


def current_copies(data: Path, work: Path) -> list[str]:
    """Copies (under ``work``) of every shard's data files without the files changed since the
    shard ran; prints what was left out. A shard without fingerprints is taken as it is."""
    now = fingerprints()
    files = []
    for shard_dir in sorted(p for p in data.iterdir() if p.is_dir() and p.name != work.name):
        found = sorted(shard_dir.glob(".coverage*"))
        if not found:
            continue
        sources = shard_dir / "sources.json"
        then = json.loads(sources.read_text()) if sources.exists() else now
        changed = sorted(f for f in now if then.get(f) != now[f])
        if changed:
            print(f"{shard_dir.name}: its data of {len(changed)} file(s) changed since left out: "
                  f"{', '.join(c.removeprefix('vsctl/') for c in changed)}")
        for k, f in enumerate(found):
            copy = work / f"{shard_dir.name}.{k}"
            shutil.copyfile(f, copy)
            if changed:
                keep_only(copy, {str(ROOT / f) for f in now if f not in changed})
            files.append(str(copy))
    return files


def combine(data: Path) -> Path:
    """Every shard's data files, less those of files changed since, combined into
    ``data/.coverage``."""
    out = data / ".coverage"
    out.unlink(missing_ok=True)
    work = data / ".current"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir()
    files = current_copies(data, work)
    if not files:
        raise SystemExit(f"coverage_report: no coverage data under {data}")
    subprocess.run([sys.executable, "-m", "coverage", "combine", "-q",
                    f"--rcfile={CONFIG}", f"--data-file={out}", *files],
                   cwd=ROOT, check=True)
    shutil.rmtree(work)
    return out


def import_previous(data: Path, previous: Path, root: str, since: str) -> None:
    """Each shard of an earlier run (``previous``, a ``--data`` folder of a tree at ``root``)
    not run in ``data`` copied there as ``prev-<shard>``, its paths mapped onto this tree and
    without every file a commit since ``since`` (or an uncommitted change) touched: what it
    measured of the files unchanged since is still what they are."""
    def git(*cmd: str) -> list[str]:
        return subprocess.run(["git", *cmd], cwd=ROOT, check=True, capture_output=True,
                              text=True).stdout.split()

    touched = set(git("log", "--name-only", "--format=", f"{since}..HEAD", "--", "vsctl"))
    touched |= set(git("diff", "--name-only", "HEAD", "--", "vsctl"))
    for old in sorted(p for p in previous.iterdir() if (p / "status").exists()):
        if (data / old.name / "status").exists() or not list(old.glob(".coverage*")):
            continue
        dest = data / f"prev-{old.name}"
        shutil.rmtree(dest, ignore_errors=True)
        dest.mkdir()
        rc = dest / "paths.ini"
        rc.write_text(f"[run]\nbranch = True\n[paths]\nsource =\n    {ROOT / 'vsctl'}\n"
                      f"    {Path(root) / 'vsctl'}\n")
        merged = dest / ".coverage.prev"
        subprocess.run([sys.executable, "-m", "coverage", "combine", "--keep", "-q",
                        f"--rcfile={rc}", f"--data-file={merged}",
                        *map(str, old.glob(".coverage*"))], cwd=ROOT, check=True)
        keep_only(merged, {str(ROOT / f) for f in fingerprints() if f not in touched})
        (dest / "sources.json").write_text(json.dumps(fingerprints(), indent=0))
        shutil.copyfile(old / "status", dest / "status")
        print(f"prev-{old.name}: {old.name} of {previous}, without the {len(touched)} files "
              f"touched since {since}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=Path("/tmp/vsctl-coverage"))
    ap.add_argument("--shard", action="append", default=[], help="run only this shard")
    ap.add_argument("--list", action="store_true", help="list the shards and exit")
    ap.add_argument("--report-only", action="store_true", help="combine and report only")
    ap.add_argument("--extra", metavar="NAME", help="run a shard NAME of --tests (JIT on)")
    ap.add_argument("--tests", nargs="+", default=[], metavar="PATH",
                    help="the tests of the --extra shard")
    ap.add_argument("--previous", type=Path, metavar="DIR",
                    help="an earlier run's --data: its shards not run here, for the files "
                         "unchanged since --previous-since")
    ap.add_argument("--previous-root", metavar="PATH",
                    help="the worktree the earlier run measured")
    ap.add_argument("--previous-since", metavar="REV",
                    help="a commit from before the earlier run started")
    ap.add_argument("--missing", nargs="*", metavar="PKG",
                    default=["control/", "models/", "sim/", "analysis/", "logio/", "record.py"],
                    help="packages whose branches not taken are listed")
    args = ap.parse_args()
    every = shards()
    if args.extra is not None:
        if not args.tests or args.extra in {s.name for s in every}:
            raise SystemExit("coverage_report: --extra needs a new shard name and --tests")
        every.append(Shard(args.extra, tuple(args.tests), True))
        args.shard.append(args.extra)
    elif args.tests:
        raise SystemExit("coverage_report: --tests goes with --extra NAME")
    if args.list:
        for s in every:
            print(f"{s.name:24} JIT {'on ' if s.jit else 'off'} {' '.join(s.tests)}")
        for t, why in NOT_UNDER_COVERAGE.items():
            print(f"left out: {t}: {why}")
        return 0
    names = {s.name for s in every}
    unknown = [n for n in args.shard if n not in names]
    if unknown:
        raise SystemExit(f"coverage_report: no shard {unknown[0]!r} (--list names them)")
    chosen = [s for s in every if not args.shard or s.name in args.shard]
    data = args.data.resolve()
    data.mkdir(parents=True, exist_ok=True)
    if args.previous is not None:
        if not (args.previous_root and args.previous_since):
            raise SystemExit("coverage_report: --previous needs --previous-root and "
                             "--previous-since")
        import_previous(data, args.previous.resolve(), args.previous_root, args.previous_since)
    total = time.perf_counter()
    if not args.report_only:
        for s in chosen:
            print(f"{s.name}: running {len(s.tests)} test path(s), JIT {'on' if s.jit else 'off'}",
                  flush=True)
            rc, elapsed = run_shard(s, data)
            print(f"{s.name}: pytest exit {rc}, {elapsed:.0f} s", flush=True)
        print(f"shards run in {time.perf_counter() - total:.0f} s", flush=True)
    failed = 0
    extras = sorted(p.name for p in data.iterdir()
                    if p.is_dir() and (p / "status").exists() and p.name not in names)
    for name in [s.name for s in every] + extras:
        status = data / name / "status"
        if not status.exists():
            print(f"{name}: not run (its branches are missing from the table)")
            continue
        rc, secs = status.read_text().split()
        failed += rc != "0"
        extra = ("" if name not in extras else " (imported by --previous)"
                 if name.startswith("prev-") else " (an --extra shard)")
        print(f"{name}: pytest exit {rc}, {secs} s{extra}")
    out = combine(data)
    subprocess.run([sys.executable, str(ROOT / "tests" / "coverage_by_package.py"), str(out),
                    "--missing", *args.missing], cwd=ROOT, check=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
