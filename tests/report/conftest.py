"""Reports of every page kind, each made once per session from short simulated trials."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import SHORT
from vsctl.config import load_config
from vsctl.logio import read_log
from vsctl.report import ReportResult, make_report
from vsctl.sim.trial import simulate_to_file


@pytest.fixture(scope="session")
def short_log_sosm(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The 3 s trial of ``short_log`` with the controller without friction compensation."""
    path = tmp_path_factory.mktemp("logs") / "short-sosm.mcap"
    simulate_to_file(load_config(overrides=[*SHORT, "controller.kind=sosm"]), path,
                     duration_s=3.0)
    return path


@pytest.fixture(scope="session")
def hold_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "hold.mcap"
    simulate_to_file(load_config(), path, experiment="pd-hold", duration_s=2.0)
    return path


class Reports:
    """kind → (the report, its logs), each made on first use and kept for the session:
    visual-servo single and compared, friction (sweep with pre-sliding ramps), pre-sliding
    alone, pd-hold."""

    def __init__(self, out: Path, kinds: dict[str, list[Path]]) -> None:
        self.out = out
        self.kinds = kinds
        self.made: dict[str, tuple[ReportResult, list[Path]]] = {}

    def __getitem__(self, kind: str) -> tuple[ReportResult, list[Path]]:
        if kind not in self.made:
            logs = self.kinds[kind]
            self.made[kind] = (make_report([read_log(p) for p in logs],
                                           self.out / f"{kind}.pdf"), logs)
        return self.made[kind]


@pytest.fixture(scope="session")
def reports(tmp_path_factory: pytest.TempPathFactory, request: pytest.FixtureRequest
            ) -> Reports:
    def log(name: str) -> Path:
        return Path(request.getfixturevalue(name))

    class Lazy(dict[str, list[Path]]):
        def __missing__(self, kind: str) -> list[Path]:
            names = {"servo": ["short_log"], "compared": ["short_log", "short_log_sosm"],
                     "friction": ["sweep_log", "presliding_log"],
                     "presliding": ["presliding_log"], "hold": ["hold_log"]}[kind]
            return [log(n) for n in names]

    return Reports(tmp_path_factory.mktemp("reports"), Lazy())
