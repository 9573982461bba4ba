"""Source trees for the benchmarks: an earlier revision's ``vsctl`` (``--baseline REV``), and
bytecode for the tree being timed. Imported by those scripts, which run from this folder."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def baseline_tree(rev: str, into: Path) -> Path:
    """The ``vsctl`` package of git revision ``rev``, extracted under ``into`` (with bytecode,
    :func:`with_bytecode`)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "vsctl"], check=True,
                             capture_output=True).stdout
    into.mkdir(parents=True, exist_ok=True)
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return with_bytecode(into)


def with_bytecode(tree: Path | None = None) -> Path:
    """Compile the ``vsctl`` package under ``tree`` (default: the one this interpreter imports)
    to bytecode, as an installed package has it, and return ``tree``.

    Timed commands should pay what users pay: an install has ``.pyc`` files, but a shell with
    ``PYTHONDONTWRITEBYTECODE=1`` (or a fresh tree) compiles every vsctl module from source on
    every start — 0.6-0.7 s of CPU for ``vsctl --help`` plus the report's modules, none of it
    vsctl's. ``.pyc`` files are still read under ``PYTHONDONTWRITEBYTECODE``, which stops only
    their writing; a file edited afterwards is compiled from source again (its ``.pyc`` is out
    of date), so call this just before timing."""
    if tree is None:
        import vsctl

        tree = Path(vsctl.__file__).resolve().parents[1]
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(tree / "vsctl")], check=True)
    return tree
