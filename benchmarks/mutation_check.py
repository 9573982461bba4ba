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
baseline fails.

``--cosmic-ray MODULE`` (repeatable; ``--cosmic-ray all`` for every module of
:data:`COSMIC_RAY`) runs the maintained mutation tool cosmic-ray instead: every mutant its
operators make of the module (arithmetic, comparison, unary and boolean operators, constants,
loops, exceptions; the operators excluded in :data:`EXCLUDED_OPERATORS` say why), each run
against that module's own fast tests with the JIT disabled (``NUMBA_DISABLE_JIT=1``: a compiled
kernel would be recompiled per mutant), in a temporary copy of the tree. It prints per module
the killed fraction and every surviving mutant (line, operator, diff); docs/testing.md keeps the
last figures and says for each survivor why it is equivalent or which test now kills it.

    python benchmarks/mutation_check.py --cosmic-ray vsctl/models/sensors.py
    python benchmarks/mutation_check.py --cosmic-ray vsctl/control/sosm_kernel.py --sample 80

``--sample N`` runs N mutants drawn at random (``--seed``, default 1) from those the operator
filter leaves — for modules with more mutants than this machine can run (sosm_kernel.py has
about 2400); the rest are marked skipped in the session. ``--lines A-B[,C-D…]`` keeps only the
mutants that start on those lines of the module (a part added after the module's run) and
marks the rest skipped, before ``--sample`` draws. ``--keep DIR`` keeps each module's
session database (``cosmic-ray dump`` reads it; the survivors' diffs are in it), and
``--recheck DIR`` runs the survivors of those sessions again with each module's tests as they
are now (cosmic-ray's ``mutate-and-test``): which the new tests kill.

docs/testing.md records the last score. The list holds the 15 mutants #20 asks
for — the 7 its audit found uncaught, then 8 more in the kernels (controller, plant, LuGre, camera,
rig filter, DAC) — and a few beyond (two of them in the bulk writer's kernels). The numba
cache of the runs lives in the temporary copy.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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
    Mutant("eq22-switching-sign", "vsctl/control/sosm_kernel.py",
           "- g1 * sd1 - k1 * math.tanh(vs * sd1)\n"
           "    xrr2 = xsddd2 - a2 * dxd2 + ssdd2 - g2 * sd2 - k2 * math.tanh(vs * sd2)",
           "- g1 * sd1 + k1 * math.tanh(vs * sd1)\n"
           "    xrr2 = xsddd2 - a2 * dxd2 + ssdd2 - g2 * sd2 + k2 * math.tanh(vs * sd2)",
           CONTROL, required=True),
    Mutant("eq39-speed-not-magnitude", "vsctl/control/sosm_kernel.py",
           "= abs(w1) * t1, t1, 0.0, 0.0\n"
           "        y[1, i], y[1, i + 1], y[1, i + 2], y[1, i + 3] = 0.0, 0.0, abs(w2) * t2, t2",
           "= w1 * t1, t1, 0.0, 0.0\n"
           "        y[1, i], y[1, i + 1], y[1, i + 2], y[1, i + 3] = 0.0, 0.0, w2 * t2, t2",
           CONTROL, required=True),
    Mutant("camera-latency-one-tick-late", "vsctl/sim/loop.py",
           "pend[slot, 2] = arrival_tick(t_cap, r[R_LATENCY], r[R_FS])",
           "pend[slot, 2] = arrival_tick(t_cap, r[R_LATENCY], r[R_FS]) + 1",
           (*TRIALS, "tests/analysis/test_camera_fit.py"), required=True),
    Mutant("watchdog-never-fires", "vsctl/riglink/server.py",
           'if self._last_request == heard and trial.state == "running":',
           'if False and self._last_request == heard and trial.state == "running":',
           ("tests/riglink/test_conformance.py", "tests/riglink/test_riglink.py"),
           select="watchdog", required=True),
    Mutant("chunk-record-length-unchecked", "vsctl/logio/chunks.py",
           "        if pos > end:\n"
           '            raise ChunkDamage("has a record running past its end")',
           "        if False:\n"
           '            raise ChunkDamage("has a record running past its end")',
           ("tests/logio/test_damage.py", "tests/logio/test_chunks.py"), required=True),
    Mutant("stribeck-exponent-abs", "vsctl/models/lugre.py",
           "    r = v / vs\n    return fc + (fs - fc) * exp_or_zero(-r * r)",
           "    r = v / vs\n    return fc + (fs - fc) * exp_or_zero(-abs(r))",
           ("tests/models/test_lugre.py", "tests/test_friction_kernels.py"), required=True),
    Mutant("stribeck-slope-exponent-abs", "vsctl/models/lugre.py",
           "    r = v / vs\n    e = exp_or_zero(-r * r)",
           "    r = v / vs\n    e = exp_or_zero(-abs(r))",
           ("tests/test_friction_kernels.py",)),
    Mutant("reader-swallows-decoding-bugs", "vsctl/logio/scanner.py",
           "        except _RECORD_ERRORS as err:",
           "        except Exception as err:",
           ("tests/logio/test_damage.py",), required=True),
    # --- eight more of the audit's kind, in the kernels -----------------------------------
    Mutant("eq14-integral-sign", "vsctl/control/sosm_kernel.py",
           "xr1 = xsdd1 - a1 * dx1 + ssd1 - g1 * is1 - k1 * ig1",
           "xr1 = xsdd1 - a1 * dx1 + ssd1 + g1 * is1 - k1 * ig1",
           CONTROL, required=True),
    Mutant("eq16-rotation-not-transposed", "vsctl/control/sosm_kernel.py",
           "u1 = (c_hat * xr1 + s_hat * xr2) / a_hat",
           "u1 = (c_hat * xr1 - s_hat * xr2) / a_hat", CONTROL, required=True),
    Mutant("eq26-adaptation-sign", "vsctl/control/sosm_kernel.py",
           "x[X_THETA + j] = th - dt * g * grad",
           "x[X_THETA + j] = th + dt * g * grad",
           CONTROL, required=True),
    Mutant("plant-coriolis-sign", "vsctl/sim/plant.py",
           "r2 = u2 - f2 - hs * w1 * w1", "r2 = u2 - f2 + hs * w1 * w1",
           ("tests/sim/test_plant.py", *TRIALS), required=True),
    Mutant("lugre-damping-dropped", "vsctl/models/lugre.py",
           "return sigma0 * z + sigma1 * z_rate_at(sigma0, g, z, v) + sigma2 * v",
           "return sigma0 * z + sigma2 * v",
           ("tests/models/test_lugre.py", "tests/sim/test_plant.py"), required=True),
    Mutant("camera-rotation-sign", "vsctl/models/camera.py",
           "return (alpha * (cos_theta * x - sin_theta * y) + beta_u,\n"
           "            alpha * (sin_theta * x + cos_theta * y) + beta_v)",
           "return (alpha * (cos_theta * x + sin_theta * y) + beta_u,\n"
           "            alpha * (-sin_theta * x + cos_theta * y) + beta_v)",
           ("tests/models/test_camera_sensors.py", *TRIALS), required=True),
    Mutant("rig-filter-feedback-sign", "vsctl/velocity/rig.py",
           "z[i] = b[i + 1] * x + z[i + 1] - a[i + 1] * y",
           "z[i] = b[i + 1] * x + z[i + 1] + a[i + 1] * y",
           ("tests/velocity/test_rig_filter.py",), required=True),
    Mutant("dac-truncates", "vsctl/models/sensors.py",
           "code = round(tau * volts_per_nm / lsb_v)",
           "code = int(tau * volts_per_nm / lsb_v)",
           ("tests/models/test_camera_sensors.py", *TRIALS), required=True),
    # --- beyond the fifteen -------------------------------------------------------------------
    Mutant("encoder-rounds", "vsctl/models/sensors.py",
           "return math.floor(q * cpr / (2.0 * math.pi))",
           "return round(q * cpr / (2.0 * math.pi))",
           ("tests/models/test_camera_sensors.py", *TRIALS)),
    Mutant("pd-init-damping-sign", "vsctl/control/sosm_kernel.py",
           "p[P_PDKV + j] * (qd_ref - wj)", "p[P_PDKV + j] * (wj - qd_ref)",
           (*CONTROL, *TRIALS)),
    Mutant("ssd-grows", "vsctl/control/sosm_kernel.py",
           "ssd1 = x[X_SS0] * math.exp(-k1s * tt)",
           "ssd1 = x[X_SS0] * math.exp(k1s * tt)", CONTROL),
    Mutant("calibration-gain-update-sign", "vsctl/control/sosm_kernel.py",
           "x[m], x[m + 1], x[m + 2], x[m + 3] = (x[m] + k1 * e0,",
           "x[m], x[m + 1], x[m + 2], x[m + 3] = (x[m] - k1 * e0,",
           (*TRIALS,)),
    Mutant("bulk-flush-strict", "vsctl/logio/bulk_kernels.py",
           "msg_flush[m] = t >= next_flush", "msg_flush[m] = t > next_flush",
           ("tests/logio/test_bulk.py",)),
    Mutant("bulk-int-last-digit-dropped", "vsctl/logio/bulk_kernels.py",
           "    for k in range(digits):\n        buf[pos + digits - 1 - k] = 48 + value % 10",
           "    for k in range(digits - 1):\n        buf[pos + digits - 1 - k] = 48 + value % 10",
           ("tests/logio/test_bulk.py",)),
)


# cosmic-ray: each module with the fast tests that cover it (seconds a run with the JIT off);
# the test_mut_* files kill the survivors of the runs docs/testing.md reports
COSMIC_RAY: dict[str, tuple[str, ...]] = {
    "vsctl/models/sensors.py": ("tests/models/test_dac.py", "tests/models/test_camera_sensors.py"),
    "vsctl/models/lugre.py": ("tests/models/test_lugre.py", "tests/models/test_mut_lugre.py"),
    "vsctl/models/arm.py": ("tests/models/test_arm.py", "tests/models/test_mut_arm.py"),
    "vsctl/models/camera.py": ("tests/models/test_camera_sensors.py",
                               "tests/models/test_mut_camera.py"),
    "vsctl/control/sosm_kernel.py": ("tests/control/test_sosm_equations.py",
                                     "tests/control/test_mut_sosm.py"),
    "vsctl/control/sosm.py": ("tests/control/test_sosm_equations.py",
                              "tests/control/test_mut_sosm.py",
                              "tests/control/test_mut_sosm_params.py"),
    "vsctl/control/trajectory.py": ("tests/control/test_trajectory.py",),
    "vsctl/control/trial.py": ("tests/control/test_trial.py",
                               "tests/control/test_rare_branches.py",
                               "tests/control/test_mut_trial.py"),
    "vsctl/control/experiments.py": ("tests/control/test_mut_experiments.py",
                                     "tests/control/test_cov_bristle_plan.py"),
    "vsctl/sim/plant.py": ("tests/sim/test_plant.py", "tests/sim/test_mut_plant.py"),
    # the speed stop's tests first: its lines' run (--lines) stops at their first failure
    "vsctl/sim/loop.py": ("tests/sim/test_mut_speed_stop.py", "tests/sim/test_speed_stop.py",
                          "tests/sim/test_mut_loop.py", "tests/sim/test_mut_rig.py",
                          "tests/sim/test_loop.py", "tests/sim/test_cov_loop.py"),
    "vsctl/sim/rig.py": ("tests/sim/test_mut_speed_stop.py", "tests/sim/test_speed_stop.py",
                         "tests/sim/test_mut_rig.py", "tests/sim/test_mut_loop.py",
                         "tests/sim/test_loop.py", "tests/sim/test_cov_loop.py"),
    "vsctl/sim/trial.py": ("tests/sim/test_mut_trial.py",),
    "vsctl/sim/log_blocks.py": ("tests/sim/test_mut_log_blocks.py",),
    "vsctl/analysis/friction/uncertainty.py": ("tests/analysis/test_friction_uncertainty.py",),
    "vsctl/analysis/friction/static_fit.py": ("tests/test_friction_kernels.py",
                                              "tests/analysis/test_friction_uncertainty.py",
                                              "tests/analysis/test_mut_static_fit.py"),
    "vsctl/analysis/friction/plateaus.py": ("tests/analysis/test_plateaus.py",
                                            "tests/test_friction_kernels.py",
                                            "tests/analysis/test_mut_plateaus.py"),
    "vsctl/analysis/friction/identify.py": ("--noconftest",
                                            "tests/analysis/test_mut_identify.py"),
    "vsctl/analysis/friction/joint_sim.py": ("--noconftest",
                                             "tests/analysis/test_mut_joint_sim.py"),
    "vsctl/analysis/friction/logdata.py": ("--noconftest",
                                           "tests/analysis/test_mut_logdata.py"),
    "vsctl/analysis/friction/presliding.py": ("--noconftest",
                                              "tests/analysis/test_mut_presliding.py"),
    "vsctl/analysis/friction/toml_fragment.py": ("--noconftest",
                                                 "tests/analysis/test_mut_toml_fragment.py"),
    "vsctl/analysis/friction/result.py": ("--noconftest", "tests/analysis/test_mut_result.py"),
    "vsctl/analysis/friction/bristle.py": ("--noconftest",
                                           "tests/analysis/test_mut_bristle.py"),
    # logio/'s tests need none of tests/conftest.py's fixtures; without it (its session
    # fixture warms every kernel, with the JIT off in Python) a mutant's run starts sooner
    "vsctl/logio/kernels.py": ("--noconftest", "tests/logio/test_cov_kernels.py",
                               "tests/logio/test_cov_chunks.py",
                               "tests/logio/test_mut_kernels.py"),
    "vsctl/logio/bulk_kernels.py": ("--noconftest", "tests/logio/test_bulk_tail.py",
                                    "tests/logio/test_mut_bulk_kernels.py"),
    "vsctl/logio/select.py": ("--noconftest", "tests/logio/test_mut_select.py"),
    "vsctl/logio/chunks.py": ("--noconftest", "tests/logio/test_cov_chunks.py",
                              "tests/logio/test_mut_chunks.py", "tests/logio/test_mut_kernels.py"),
    "vsctl/logio/scanner.py": ("--noconftest", "tests/logio/test_cov_scanner.py",
                               "tests/logio/test_mut_scanner.py"),
    "vsctl/logio/index.py": ("--noconftest", "tests/logio/test_index.py",
                             "tests/logio/test_mut_index.py"),
    "vsctl/logio/columns.py": ("--noconftest", "tests/logio/test_cov_columns.py",
                               "tests/logio/test_mut_columns.py"),
    "vsctl/logio/selective.py": ("--noconftest", "tests/logio/test_mut_selective.py"),
    "vsctl/logio/bulk.py": ("--noconftest", "tests/logio/test_mut_bulk.py",
                            "tests/logio/test_bulk_tail.py",
                            "tests/logio/test_mut_bulk_kernels.py"),
    "vsctl/logio/writer.py": ("--noconftest", "tests/logio/test_bulk_tail.py",
                              "tests/logio/test_mut_bulk_kernels.py",
                              "tests/logio/test_mut_writer.py"),
    "vsctl/logio/mcap_sink.py": ("--noconftest", "tests/logio/test_mut_mcap_sink.py",
                                 "tests/logio/test_mut_writer.py"),
    "vsctl/logio/clock.py": ("--noconftest", "tests/logio/test_mut_clock.py"),
    "vsctl/logio/recover.py": ("--noconftest", "tests/logio/test_mut_recover.py"),
    "vsctl/logio/reader.py": ("--noconftest", "tests/logio/test_cov_reader.py",
                              "tests/logio/test_mut_reader.py"),
    "vsctl/logio/trial.py": ("--noconftest", "tests/logio/test_cov_reader.py",
                             "tests/logio/test_mut_reader.py", "tests/logio/test_mut_trial.py"),
    "vsctl/logio/schemas.py": ("--noconftest", "tests/logio/test_mut_columns.py",
                               "tests/logio/test_mut_schemas.py"),
    "vsctl/logio/quality.py": ("--noconftest", "tests/logio/test_cov_scanner.py",
                               "tests/logio/test_mut_scanner.py",
                               "tests/logio/test_mut_quality.py"),
    "vsctl/logio/memory.py": ("--noconftest", "tests/logio/test_mut_memory.py"),
    "vsctl/logio/export.py": ("--noconftest", "tests/logio/test_mut_export.py"),
    "vsctl/logio/tables.py": ("--noconftest", "tests/logio/test_mut_tables.py"),
    "vsctl/logio/compiled.py": ("--noconftest", "tests/logio/test_mut_compiled.py"),
}
# Operators left out, and why: arithmetic replaced by a bitwise, shift, modulo or floor
# division operator (on float code a TypeError or a mutant that the arithmetic ones already
# stand for: many runs, no information); comparisons replaced by identity (``is`` on numbers is
# not a plausible slip); the random variable replacer/inserter; removing a decorator (removing
# ``@kernel`` is the JIT switch, equivalent by design, tests/test_jit.py).
EXCLUDED_OPERATORS = (
    r"core/ReplaceBinaryOperator_.*_(BitOr|BitAnd|BitXor|LShift|RShift|Mod|FloorDiv)$",
    r"core/ReplaceBinaryOperator_(BitOr|BitAnd|BitXor|LShift|RShift|Mod|FloorDiv)_.*",
    r"core/ReplaceComparisonOperator_.*_(Is|IsNot)$",
    r"core/ReplaceComparisonOperator_(Is|IsNot)_.*",
    r"core/VariableReplacer", r"core/VariableInserter", r"core/RemoveDecorator",
)


@dataclass
class CosmicRayRun:
    """One module's cosmic-ray figures: mutants after the operator filter, how many ran (all,
    or a random sample), and their outcomes."""

    module: str
    mutants: int = 0
    ran: int = 0
    killed: int = 0  # the tests failed
    timeout: int = 0  # the tests ran past the timeout (cosmic-ray counts it as killed)
    incompetent: int = 0  # the mutant could not be run (cosmic-ray's own verdict)
    survivors: list[str] = field(default_factory=list)  # line, operator, diff

    @property
    def survived(self) -> int:
        return self.ran - self.killed - self.timeout - self.incompetent


LineRanges = tuple[tuple[int, int], ...]


def parse_lines(text: str) -> LineRanges:
    """``--lines``' ranges: ``A-B`` or ``A``, comma-separated (1-based, inclusive)."""
    ranges = []
    for part in text.split(","):
        ends = part.strip().split("-")
        try:
            if len(ends) > 2:
                raise ValueError(part)
            lo, hi = int(ends[0]), int(ends[-1])
        except ValueError:
            raise argparse.ArgumentTypeError(f"{part.strip()!r} is not a line or a range "
                                             "A-B") from None
        if not 1 <= lo <= hi:
            raise argparse.ArgumentTypeError(f"{part.strip()!r}: lines count from 1, A <= B")
        ranges.append((lo, hi))
    return tuple(ranges)


def _restrict(session: Path, lines: LineRanges) -> None:
    """Mark the session's pending mutants that start outside ``lines`` as skipped."""
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    def inside(line: int) -> bool:
        return any(lo <= line <= hi for lo, hi in lines)

    with use_db(str(session), WorkDB.Mode.open) as db:
        outside = [item.job_id for item in db.pending_work_items
                   if not all(inside(m.start_pos[0]) for m in item.mutations)]
        db.set_multiple_results(outside, WorkResult(output="outside --lines",
                                                    worker_outcome=WorkerOutcome.SKIPPED))


def _sample(session: Path, n: int, seed: int) -> None:
    """Mark all but a random ``n`` of the session's pending mutants as skipped."""
    import random

    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    with use_db(str(session), WorkDB.Mode.open) as db:
        # in the order of the mutations, not of the job ids (random at each init), so that
        # the same seed draws the same mutants of the same code
        items = sorted(db.pending_work_items, key=lambda item: [
            (str(m.module_path), tuple(m.start_pos), m.operator_name, m.occurrence)
            for m in item.mutations])
        pending = [item.job_id for item in items]
        keep = set(random.Random(seed).sample(pending, min(n, len(pending))))
        db.set_multiple_results([j for j in pending if j not in keep],
                                WorkResult(output="not sampled",
                                           worker_outcome=WorkerOutcome.SKIPPED))


def _cosmic_ray_tests(repo: Path, tests: tuple[str, ...]) -> tuple[dict[str, str], str]:
    """The environment and the shell command with which cosmic-ray runs ``tests`` on the copy
    ``repo`` (the JIT off: a mutant needs no compilation)."""
    import shlex

    env = {**os.environ, "PYTHONPATH": str(repo), "PYTHONDONTWRITEBYTECODE": "1",
           "NUMBA_DISABLE_JIT": "1"}
    return env, shlex.join([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                            "-o", "addopts=", *tests])


def cosmic_ray(module: str, tests: tuple[str, ...], timeout: float, sample: int = 0,
               seed: int = 1, keep: Path | None = None, lines: LineRanges = ()
               ) -> CosmicRayRun:
    """Run cosmic-ray over ``module`` with the pytest arguments ``tests``; ``lines``: only the
    mutants that start on those lines (the rest skipped); ``sample`` > 0 runs that many
    mutants drawn at random (``seed``) from those the operator filter (and ``lines``) leave;
    ``keep``: copy the session database there (to look at the survivors again)."""
    import json

    bindir = Path(sys.executable).parent
    with tempfile.TemporaryDirectory(prefix="vsctl-cosmic-ray-") as tmp:
        repo = copy_repo(Path(tmp))
        env, command = _cosmic_ray_tests(repo, tests)
        excluded = ", ".join(json.dumps(x) for x in EXCLUDED_OPERATORS)
        config = Path(tmp) / "cosmic-ray.toml"
        config.write_text(f"""[cosmic-ray]
module-path = {json.dumps(module)}
timeout = {timeout}
excluded-modules = []
test-command = {json.dumps(command)}

[cosmic-ray.distributor]
name = "local"

[cosmic-ray.filters.operators-filter]
exclude-operators = [{excluded}]
""", "utf-8")
        session = Path(tmp) / "session.sqlite"

        def run(*cmd: str) -> str:
            proc = subprocess.run(cmd, cwd=repo, env=env, capture_output=True, text=True,
                                  check=False)
            if proc.returncode != 0:
                raise SystemExit(f"mutation_check: error: {' '.join(cmd[:2])} failed:\n"
                                 f"{proc.stdout}{proc.stderr}")
            return proc.stdout

        def dump() -> list[tuple[dict[str, Any], dict[str, Any] | None]]:
            return [tuple(json.loads(line)) for line in  # type: ignore[misc]
                    run(str(bindir / "cosmic-ray"), "dump", str(session)).splitlines()]

        run(str(bindir / "cosmic-ray"), "init", str(config), str(session))
        run(str(bindir / "cr-filter-operators"), str(session), str(config))
        if lines:
            _restrict(session, lines)
        result = CosmicRayRun(module)
        result.mutants = sum(r is None for _, r in dump())
        if sample:
            _sample(session, sample, seed)
        run(str(bindir / "cosmic-ray"), "baseline", str(config))
        start = time.perf_counter()
        try:
            run(str(bindir / "cosmic-ray"), "exec", str(config), str(session))
        finally:
            if keep is not None:  # --keep DIR need not exist yet
                keep.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(session, keep)
        wall = time.perf_counter() - start
        for item, outcome in dump():
            if outcome is None or outcome.get("worker_outcome") == "skipped":
                continue  # excluded by the operator filter or --lines, or not in the sample
            result.ran += 1
            if outcome["test_outcome"] == "killed":
                if outcome.get("output") == "timeout":
                    result.timeout += 1
                else:
                    result.killed += 1
                continue
            if outcome["test_outcome"] == "incompetent":
                result.incompetent += 1
                continue
            for mut in item["mutations"]:
                where = f"{mut['module_path']}:{mut['start_pos'][0]}"
                result.survivors.append(
                    f"{where} {mut['operator_name']} #{mut['occurrence']} "
                    f"({outcome['test_outcome']})\n{outcome.get('diff') or ''}")
        print(f"{module}: {result.killed} killed, {result.timeout} timeout, "
              f"{result.incompetent} incompetent, {result.survived} survived of {result.ran} "
              f"run ({result.mutants} mutants) in {wall:.0f} s", flush=True)
    return result


def recheck(module: str, tests: tuple[str, ...], session: Path, timeout: float) -> list[str]:
    """Run each mutant that survived in a kept ``session`` again, with the module's tests as
    they are now (cosmic-ray's own ``mutate-and-test``, in a temporary copy of the tree); the
    survivors that still survive, as 'line operator #occurrence'."""
    import json

    bindir = Path(sys.executable).parent
    dump = subprocess.run([str(bindir / "cosmic-ray"), "dump", str(session)], capture_output=True,
                          text=True, check=True).stdout
    alive: list[str] = []
    with tempfile.TemporaryDirectory(prefix="vsctl-cosmic-ray-") as tmp:
        repo = copy_repo(Path(tmp))
        env, command = _cosmic_ray_tests(repo, tests)
        for line in dump.splitlines():
            item, outcome = json.loads(line)
            if outcome is None or outcome.get("test_outcome") != "survived":
                continue
            for mut in item["mutations"]:
                where = f"{mut['start_pos'][0]} {mut['operator_name']} #{mut['occurrence']}"
                proc = subprocess.run(
                    [str(bindir / "cosmic-ray"), "mutate-and-test", mut["module_path"],
                     mut["operator_name"], str(mut["occurrence"]), command],
                    cwd=repo, env=env, capture_output=True, text=True, timeout=timeout,
                    check=False)
                result = json.loads(proc.stdout.strip().splitlines()[-1])
                verdict = result.get("test_outcome")
                print(f"{module}:{where}: {verdict}", flush=True)
                if verdict != "killed":
                    alive.append(where)
    return alive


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
    ap.add_argument("--cosmic-ray", action="append", default=[], metavar="MODULE",
                    help="run cosmic-ray over MODULE with its fast tests ('all': every module "
                         "configured)")
    ap.add_argument("--sample", type=int, default=0, metavar="N",
                    help="with --cosmic-ray: run N mutants drawn at random from each module's "
                         "(0: all)")
    ap.add_argument("--seed", type=int, default=1, help="the sample's seed")
    ap.add_argument("--lines", type=parse_lines, default=(), metavar="A-B[,C-D…]",
                    help="with --cosmic-ray: only the mutants that start on these lines of the "
                         "module (the rest skipped; before --sample draws)")
    ap.add_argument("--keep", type=Path, metavar="DIR",
                    help="with --cosmic-ray: keep each module's session database in DIR")
    ap.add_argument("--recheck", type=Path, metavar="DIR",
                    help="with --cosmic-ray: run the survivors of the sessions kept in DIR "
                         "again with each module's tests as they are now")
    args = ap.parse_args()
    if args.cosmic_ray:
        modules = list(COSMIC_RAY) if args.cosmic_ray == ["all"] else args.cosmic_ray
        unknown_modules = [m for m in modules if m not in COSMIC_RAY]
        if unknown_modules:
            print(f"mutation_check: no tests configured for {', '.join(unknown_modules)} "
                  f"(known: {', '.join(COSMIC_RAY)})", file=sys.stderr)
            return 2
        if args.lines and len(modules) != 1:
            print("mutation_check: --lines names lines of one module; give one --cosmic-ray",
                  file=sys.stderr)
            return 2
        if args.recheck:
            still = 0
            for module in modules:
                db = args.recheck / (module.replace("/", "_") + ".sqlite")
                alive = recheck(module, COSMIC_RAY[module], db, args.timeout)
                print(f"{module}: {len(alive)} of the kept survivors still survive"
                      + (f": {', '.join(alive)}" if alive else ""))
                still += len(alive)
            return 0 if still == 0 else 1
        table = []
        for module in modules:
            keep = (args.keep / (module.replace("/", "_") + ".sqlite")) if args.keep else None
            run = cosmic_ray(module, COSMIC_RAY[module], args.timeout, args.sample,
                             args.seed, keep, args.lines)
            table.append(run)
            for text in run.survivors:
                print(f"  survived: {text}")
        print()
        print("| module | mutants | run | killed | timeout | incompetent | survived | "
              "killed fraction |")
        print("|---|---|---|---|---|---|---|---|")
        for r in table:
            done = r.killed + r.timeout
            print(f"| `{r.module}` | {r.mutants} | {r.ran} | {r.killed} | {r.timeout} | "
                  f"{r.incompetent} | {r.survived} | {100 * done / max(r.ran, 1):.0f} % |")
        return 0 if all(r.survived == 0 for r in table) else 1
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
