"""The report's bristle page: the sines' response against the model σ1 was fitted with, the
compliance through the resonance, σ1 printed with its status and standard error only when
identified; a bristle log without a sweep shows the data and says why there is no model."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pypdf import PdfReader

from vsctl.analysis.friction import joint_data
from vsctl.analysis.friction.bristle import bristle_curve
from vsctl.analysis.friction.logdata import listed_bristle
from vsctl.config import load_config
from vsctl.logio import read_log
from vsctl.report import make_report
from vsctl.report.bristle_data import amplitude
from vsctl.sim.trial import simulate_to_file


@pytest.fixture(scope="module")
def bristle_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "bristle.mcap"
    simulate_to_file(load_config(), path, experiment="bristle")
    return path


def test_the_amplitude_at_a_frequency_ignores_offset_slope_and_other_frequencies() -> None:
    t = np.arange(0.0, 3.0, 1e-3)
    y = (2.5 * np.sin(2 * math.pi * 4.0 * t + 0.7) + 0.3 * np.sin(2 * math.pi * 9.0 * t)
         + 1.2 + 0.4 * t)
    assert amplitude(t, y, 4.0) == pytest.approx(2.5, rel=1e-3)
    assert amplitude(t, y, 9.0) == pytest.approx(0.3, rel=2e-2)


def test_a_sweep_ramps_and_bristle_report_has_the_bristle_fit_page(
        sweep_log: Path, presliding_log: Path, bristle_log: Path, tmp_path: Path) -> None:
    logs = [read_log(p) for p in (sweep_log, presliding_log, bristle_log)]
    result = make_report(logs, tmp_path / "friction.pdf")
    assert result.pages[-1] == "Bristle fit"
    fr = result.content.friction
    assert fr is not None and fr.result is not None and len(fr.bristle) == 2
    page = PdfReader(result.path).pages[-1].extract_text()
    d = joint_data(logs[2])
    for b in fr.bristle:
        fit = next(f for f in fr.result.joints if f.joint == b.joint)
        e = fit.params["sigma1"]
        assert fit.bristle is not None and b.model is not None
        # the page's model is the fit's own: its residual is the fit's
        misfit = float(np.sqrt(np.mean((b.counts - b.model) ** 2)))
        assert misfit == pytest.approx(fit.bristle.misfit_counts, rel=1e-9)
        curve = bristle_curve(d, b.joint - 1, listed_bristle(logs[2], b.joint - 1),
                              fit.bristle)
        assert curve is not None and curve.model is not None
        np.testing.assert_array_equal(curve.model, b.model)
        # the compliance peaks at the sine nearest the fitted resonance, in the data too
        top = max(b.steps, key=lambda s: s.data)
        nearest = min(b.steps, key=lambda s: abs(s.freq_hz - fit.bristle.resonance_hz))
        assert top.freq_hz == nearest.freq_hz
        if e.status == "identified":
            assert b.sigma1 == f"σ1 {e.value:.4g} ± {e.stderr:.2g} N·m·s/rad (identified)"
        else:
            assert b.sigma1 == f"σ1 {e.status}" and "±" not in b.sigma1
        assert f"joint {b.joint}: {b.sigma1}" in page


def test_a_bristle_log_alone_shows_its_sines_and_says_why_there_is_no_model(
        bristle_log: Path, tmp_path: Path) -> None:
    result = make_report([read_log(bristle_log)], tmp_path / "bristle.pdf")
    assert result.pages == ["Summary", "Bristle sines"]
    fr = result.content.friction
    assert fr is not None and fr.result is None and len(fr.bristle) == 2
    for b in fr.bristle:
        assert b.model is None and b.resonance_hz is None
        assert b.sigma1 == "σ1 not determined"
        assert b.note.startswith("no model curve: friction not identified")
        assert len(b.steps) == 10 and all(s.model is None and s.data > 0 for s in b.steps)
    page = PdfReader(result.path).pages[1].extract_text()
    assert "no model curve" in page and "±" not in page
