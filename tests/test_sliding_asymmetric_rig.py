"""``vsctl check-sliding`` on the fast-inner-loop rig with unequal pairs everywhere.

The sliding tests of ``test_sliding.py`` run γs2 = (300, 300) or (0, 0) on a rig whose α, γs1
and κs are equal on both image axes. Here every pair of the rig differs
(``fixtures/fast-inner-loop-asymmetric.toml``) and γs2 is high enough on one axis only, so the
verdict must name the axis that fails — and the run itself shows that the simulated trial, the
log and the check keep the axes apart.
"""

from __future__ import annotations

from pathlib import Path

import orjson
import pytest

from tests.helpers import run
from vsctl.config import load_config
from vsctl.sim.trial import simulate_to_file

RIG = Path(__file__).resolve().parents[1] / "fixtures" / "fast-inner-loop-asymmetric.toml"


def trial(tmp_path_factory: pytest.TempPathFactory, gamma_s2: tuple[float, float]) -> Path:
    path = tmp_path_factory.mktemp("asym") / "trial.mcap"
    simulate_to_file(load_config([RIG], [f"controller.gamma_s2=[{gamma_s2[0]},{gamma_s2[1]}]"]),
                     path, duration_s=5.0)
    return path


def verdict(path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, dict]:  # type: ignore[type-arg]
    code, out, err = run(["check-sliding", str(path), "--no-predict", "--json"], capsys)
    assert code in (0, 1), err
    return code, orjson.loads(out)["verdict"]


def test_the_rigs_pairs_all_differ() -> None:
    c = load_config([RIG])
    for key, pair in {"alpha": c.controller.alpha, "gamma_s1": c.controller.gamma_s1,
                      "gamma_s2": c.controller.gamma_s2, "kappa_s": c.controller.kappa_s,
                      "kd": c.controller.kd, "center": c.trajectory.center,
                      "q_min": c.robot.q_min, "vs": c.friction.vs}.items():
        assert pair[0] != pair[1], key


@pytest.mark.parametrize(("gamma_s2", "fails"), [((300.0, 250.0), ""), ((300.0, 80.0), "v"),
                                                 ((80.0, 250.0), "u")])
def test_the_verdict_names_the_axis_whose_gamma_s2_is_too_low(
        tmp_path_factory: pytest.TempPathFactory, capsys: pytest.CaptureFixture[str],
        gamma_s2: tuple[float, float], fails: str) -> None:
    code, v = verdict(trial(tmp_path_factory, gamma_s2), capsys)
    assert v["gamma_s2"] == list(gamma_s2)
    sup, margin = v["epsilon4"]["sup"], v["margin"]
    for k in range(2):
        assert margin[k] == pytest.approx(gamma_s2[k] - sup[k], rel=1e-12)
    assert v["saturated_fraction"] == 0.0
    if not fails:
        assert code == 0 and v["holds"] is True and v["reasons"] == []
        return
    k = "uv".index(fails)
    assert code == 1 and v["holds"] is False
    assert margin[k] < 0 < margin[1 - k]
    assert len(v["reasons"]) == 1 and f"ε4,{fails}|" in v["reasons"][0]
