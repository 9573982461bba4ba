"""The mutation check (benchmarks/mutation_check.py) still points at the code it mutates: every
mutant's anchor occurs in its file as often as the mutant says, so a kernel moved or rewritten
fails here, in the suite, rather than leaving the benchmark to say so later."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]


def _mutation_check() -> ModuleType:
    spec = importlib.util.spec_from_file_location("mutation_check",
                                                  ROOT / "benchmarks" / "mutation_check.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_every_mutant_of_the_mutation_check_finds_its_anchor():
    check = _mutation_check()
    assert check.check_anchors(check.MUTANTS) == []


def test_every_mutant_names_test_files_that_exist():
    check = _mutation_check()
    for mutant in check.MUTANTS:
        for test in mutant.tests:
            assert (ROOT / test.split("::")[0]).is_file(), (mutant.name, test)


def test_every_module_configured_for_cosmic_ray_and_its_tests_exist():
    check = _mutation_check()
    for module, tests in check.COSMIC_RAY.items():
        assert (ROOT / module).is_file(), module
        for test in tests:
            if test.startswith("-"):  # a pytest option for the module's runs
                assert test in ("--noconftest",), (module, test)
                continue
            assert (ROOT / test.split("::")[0]).is_file(), (module, test)
