"""benchmarks/mutation_check.py's ``--lines``: a cosmic-ray session restricted to the mutants
that start on given lines of the module (the others marked skipped, as ``--sample`` marks the
mutants it does not draw), on a session database built here."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest
from cosmic_ray.work_db import WorkDB, use_db
from cosmic_ray.work_item import MutationSpec, WorkerOutcome, WorkItem

from tests.test_mutation_anchors import ROOT, _mutation_check

LINES = (3, 9, 10, 12, 13, 40)


def session(path: Path) -> Path:
    db_path = path / "session.sqlite"
    with use_db(str(db_path), WorkDB.Mode.create) as db:
        for i, line in enumerate(LINES):
            db.add_work_item(WorkItem.single(f"job{i}", MutationSpec(
                "m.py", "core/NumberReplacer", 0, (line, 4), (line, 8))))
    return db_path


def pending_lines(db_path: Path) -> list[int]:
    with use_db(str(db_path), WorkDB.Mode.open) as db:
        return sorted(item.mutations[0].start_pos[0] for item in db.pending_work_items)


def test_the_ranges_are_read_inclusive_and_bad_ones_refused() -> None:
    check = _mutation_check()
    assert check.parse_lines("57-58,160, 162-164") == ((57, 58), (160, 160), (162, 164))
    for bad in ("5-3", "0-2", "a-4", "3-", "", "1,,2"):
        with pytest.raises(argparse.ArgumentTypeError):
            check.parse_lines(bad)


def test_only_the_mutants_on_the_lines_stay_pending(tmp_path: Path) -> None:
    check = _mutation_check()
    db_path = session(tmp_path)
    check._restrict(db_path, ((9, 10), (13, 13)))
    assert pending_lines(db_path) == [9, 10, 13]
    with use_db(str(db_path), WorkDB.Mode.open) as db:
        skipped = [r for _, r in db.results]
    assert len(skipped) == 3
    assert all(r.worker_outcome == WorkerOutcome.SKIPPED and r.output == "outside --lines"
               for r in skipped)
    # and a sample draws among those alone
    check._sample(db_path, 2, 1)
    left = pending_lines(db_path)
    assert len(left) == 2 and set(left) <= {9, 10, 13}


def test_lines_need_one_module_and_a_valid_range() -> None:
    script = str(ROOT / "benchmarks" / "mutation_check.py")
    bad = subprocess.run([sys.executable, script, "--cosmic-ray", "vsctl/sim/loop.py",
                          "--lines", "9-3"], capture_output=True, text=True, check=False)
    assert bad.returncode == 2 and "'9-3': lines count from 1, A <= B" in bad.stderr
    two = subprocess.run([sys.executable, script, "--cosmic-ray", "vsctl/sim/loop.py",
                          "--cosmic-ray", "vsctl/sim/rig.py", "--lines", "3-9"],
                         capture_output=True, text=True, check=False)
    assert two.returncode == 2
    assert two.stderr == ("mutation_check: --lines names lines of one module; give one "
                          "--cosmic-ray\n")
