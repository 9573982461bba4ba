"""The bulk writer (a simulated trial written from its blocks, the compiled kernel writing the
JSON of the one-per-tick channels) writes the bytes of writing the same trial sample by sample
(:func:`tests.logio.per_message.block_samples` of the blocks, what the rig daemon streams) one
message at a time (:class:`tests.logio.per_message.PerMessageWriter`, each JSON by
``orjson``): the same JSON, message order, sequences, times, chunks and indexes."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

from vsctl.config import load_config
from vsctl.control.trial import make_controller
from vsctl.logio.writer import LogWriter, TrialMetadata
from vsctl.samples import Event, Sample, TickBlock, pipe
from vsctl.sim.log_blocks import trial_blocks
from vsctl.sim.trial import sim_topics

from .per_message import PerMessageWriter, trial_samples

META = TrialMetadata("visual-servo", "sim", "sim", {"rates": {"control_hz": 1000.0}},
                     started_at_ns=1_765_000_000_123_456_789)
SERVO = ["trajectory.pd_init_s=0.1", "robot.qd_max=[20.0, 20.0]"]  # a fast PD move
# experiment, seconds, overrides, the events the trial must contain
TRIALS = {
    "visual servo, frames out of view, saturation": (
        "visual-servo", 1.5, [*SERVO, "camera.width=300"], {"invalid-frame", "saturation"}),
    "visual servo stopped at the joint limits": (
        "visual-servo", 3.0, [*SERVO, "robot.q_max=[3.0, 1.2]"], {"joint-limit"}),
    "friction sweep (no controller state)": (
        "friction-sweep", 3.0, ["experiments.friction_sweep.settle_s=0.2",
                                "experiments.friction_sweep.hold_s=0.2"], {"plateau-start"}),
    "pre-sliding ramps": (
        "presliding", 3.0, ["experiments.presliding.ramp_s=0.5",
                            "experiments.presliding.settle_s=0.3"], {"ramp-start"}),
}


def per_sample(experiment: str, seconds: float, overrides: list[str]
               ) -> tuple[bytes, list[Sample]]:
    """The reference: the blocks' samples, one message written at a time."""
    config = load_config(overrides=overrides)
    controller = make_controller(config, experiment)
    samples = trial_samples(trial_blocks(config, seconds, controller))
    buf = io.BytesIO()
    writer = PerMessageWriter(buf, META, topics=sim_topics(controller))
    writer.write_samples(samples)
    writer.finish()
    return buf.getvalue(), samples


def bulk(experiment: str, seconds: float, overrides: list[str], block_ticks: int = 1000
         ) -> tuple[bytes, dict[str, int]]:
    config = load_config(overrides=overrides)
    controller = make_controller(config, experiment)
    buf = io.BytesIO()
    writer = LogWriter(buf, META, topics=sim_topics(controller))
    pipe(trial_blocks(config, seconds, controller, block_ticks=block_ticks), writer)
    writer.finish()
    return buf.getvalue(), writer.counts


@pytest.mark.parametrize("name", list(TRIALS))
def test_a_trial_written_from_its_blocks_is_byte_for_byte_the_per_sample_file(name: str) -> None:
    experiment, seconds, overrides, codes = TRIALS[name]
    reference, samples = per_sample(experiment, seconds, overrides)
    assert codes <= {s.code for s in samples if isinstance(s, Event)}
    data, counts = bulk(experiment, seconds, overrides)
    assert len(data) == len(reference)
    assert data == reference
    assert sum(counts.values()) == len(samples)


def test_a_block_of_samples_only_writes_the_bytes_of_writing_them_one_by_one() -> None:
    experiment, seconds, overrides, _ = TRIALS["visual servo stopped at the joint limits"]
    reference, samples = per_sample(experiment, seconds, overrides)
    buf = io.BytesIO()
    writer = LogWriter(buf, META, topics=sim_topics(make_controller(load_config(
        overrides=overrides), experiment)))
    writer.take(TickBlock.of(samples))
    writer.finish()
    assert buf.getvalue() == reference


def test_blocks_of_any_size_give_the_same_file() -> None:
    """Chunks (every 100 ms of rig time) span the blocks' edges wherever these fall."""
    experiment, seconds, overrides, _ = TRIALS["visual servo, frames out of view, saturation"]
    reference, _ = per_sample(experiment, seconds, overrides)
    assert bulk(experiment, seconds, overrides, block_ticks=137)[0] == reference


SCRIPT = """
import sys
from tests.logio.test_bulk import bulk
open(sys.argv[1], "wb").write(bulk("visual-servo", 0.4, ["trajectory.pd_init_s=0.1",
    "robot.qd_max=[20.0, 20.0]", "camera.width=300"])[0])
"""


def test_the_bulk_kernels_write_the_same_bytes_with_the_jit_disabled(tmp_path: Path) -> None:
    out = tmp_path / "plain.mcap"
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1",
           "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])}
    subprocess.run([sys.executable, "-c", SCRIPT, str(out)], check=True, env=env, cwd=root,
                   timeout=600)
    reference, samples = per_sample("visual-servo", 0.4, [*SERVO, "camera.width=300"])
    assert any(isinstance(s, Event) and s.code == "invalid-frame" for s in samples)
    assert out.read_bytes() == reference


def test_irregular_messages_out_of_row_order_are_refused() -> None:
    import numpy as np

    from vsctl.logio import schemas as S
    writer = LogWriter(io.BytesIO(), META, topics=tuple(S.SCHEMAS))
    late, early = Event(0.002, "info", "a", "a"), Event(0.001, "info", "b", "b")
    block = TickBlock(0, np.zeros(3), np.zeros((3, 8)), np.zeros((3, 2), dtype=np.int64),
                      np.zeros((3, 4)), np.zeros((3, 4)), np.zeros((3, 2), dtype=np.int64),
                      irregular=[(2, late), (1, early)])
    with pytest.raises(ValueError, match="sorted by row"):
        writer.take(block)
