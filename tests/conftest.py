"""Shared fixtures: small simulated logs, made once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import settings

from vsctl.cli import speedups

# Hypothesis' per-example deadline (200 ms by default) times the machine, not the code: on the
# shared 2-core machine under load, or under coverage, examples of correct kernels ran longer
# (tests/models/test_arm.py's skew-symmetry property). Every property still runs all its examples.
settings.register_profile("vsctl", deadline=None)
settings.load_profile("vsctl")

speedups.set_up()  # the test session's kernels: the vsctl program's cache, before numba loads

from vsctl.config import load_config  # noqa: E402
from vsctl.sim.trial import simulate_to_file  # noqa: E402

SHORT = ["trajectory.pd_init_s=0.5"]


@pytest.fixture(scope="session", autouse=True)
def _warm_jit_cache() -> None:
    """Compile (or load from the JIT cache) the numba kernels once, before any test: with a cold
    cache, as in CI's fresh clone, compiling inside a timed test or a rig subprocess with a
    watchdog would count against it."""
    from vsctl.warmup import warm_up

    speedups.compile_once()  # as the vsctl program's first command does, marking the cache
    warm_up()  # and if the mark was there but not the kernels


@pytest.fixture(scope="session")
def short_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 3 s simulated visual-servo trial with the reference rig."""
    path = tmp_path_factory.mktemp("logs") / "short.mcap"
    simulate_to_file(load_config(overrides=SHORT), path, duration_s=3.0)
    return path


@pytest.fixture(scope="session")
def paper_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The paper's full 30 s trial with the shipped defaults (sosm-friction)."""
    path = tmp_path_factory.mktemp("logs") / "paper.mcap"
    simulate_to_file(load_config(), path)
    return path


@pytest.fixture(scope="session")
def paper_log_sosm(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "paper-sosm.mcap"
    simulate_to_file(load_config(overrides=["controller.kind=sosm"]), path)
    return path


SWEEP = ["experiments.friction_sweep.speeds=9"]


@pytest.fixture(scope="session")
def sweep_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A friction sweep (9 speeds a direction, both joints) on the reference rig."""
    path = tmp_path_factory.mktemp("logs") / "sweep.mcap"
    simulate_to_file(load_config(overrides=SWEEP), path, experiment="friction-sweep")
    return path


@pytest.fixture(scope="session")
def presliding_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "presliding.mcap"
    simulate_to_file(load_config(), path, experiment="presliding")
    return path
