"""The plant file's σ0 where the pre-sliding ramps give only a lower bound: the candidate whose
closed-loop replay of the training visual-servo trial follows its filtered torque closest.

A lower bound says nothing of how much stiffer the bristles are, yet the servo's torque at
each velocity reversal depends on it (a joint whose bristles deflect 2.7 counts replayed with
the nominal σ0, 4.3 times softer, misses its low-passed torque by 6.9 × the noise floor on a
trial the calibration did not see). The candidates are the bound-raised nominal value the
plant file held before and the σ0 that make the pre-sliding span Fs/σ0 a given number of
encoder counts (:data:`SPANS`, those above the bound); each replays the training trial once
on the calibrated plant with that joint's σ0 (one noise seed other than the log's, the same
for every candidate, so the comparison is paired), and the joint's torque, both low-passed as
the replay gate does (:mod:`vsctl.analysis.twin_gate`), is compared over the servo phase.

The value stays a *bound* in ``[calibration.values]``: the choice is not an estimate with a
standard error, only the plant the simulator runs; its note gives the candidates' gaps.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from vsctl.analysis.filters import filtfilt
from vsctl.analysis.twin_gate import TORQUE_CUTOFF_HZ, TORQUE_ORDER, log_traces, twin_traces
from vsctl.logio.reader import TrialLog
from vsctl.velocity.rig import butterworth

# pre-sliding spans Fs/σ0 (encoder counts) of the candidates: from stiffer than the encoder
# shows (half a count) to 12 counts, the softest of the literature ranges the calibration
# benchmark draws σ0 from (vsctl.calibration.draw; a bound also comes from a joint that crept
# or slipped under its ramps, whatever its span)
SPANS = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0)
PlantText = Callable[[Mapping[str, Mapping[str, Any]]], str]


def replay_torque_gap(log: TrialLog, text: str, joint: int) -> float:
    """RMS over the servo phase (N·m) of ``joint``'s (0-based) low-passed torque, the
    closed-loop replay of ``log`` on the plant file ``text`` against the logged one."""
    from vsctl.replay import closed_loop_rig

    logged = log_traces(log)
    seed = (log.config.sim.seed + 1) % 2**32  # never the log's own noise
    with tempfile.TemporaryDirectory(prefix="vsctl-stiffness-") as tmp:
        path = Path(tmp) / "plant.toml"
        path.write_text(text, "utf-8")
        rig = closed_loop_rig(log, (), [f"sim.seed={seed}"], plant=path)
        run = twin_traces(rig, len(logged.q))
    n = min(len(logged.q), len(run.q))
    b, a = butterworth(TORQUE_ORDER, TORQUE_CUTOFF_HZ, logged.fs)
    gap = filtfilt(b, a, logged.tau[:n, joint]) - filtfilt(b, a, run.tau[:n, joint])
    servo = np.arange(n) / logged.fs >= rig.firmware.trajectory.pd_init_s
    return float(np.sqrt(np.mean(gap[servo] ** 2)))


def choose_sigma0(log: TrialLog, plant: Mapping[str, Mapping[str, Any]], joint: int,
                  bound: float, fs_nm: float, delta: float, make_text: PlantText
                  ) -> tuple[float, str]:
    """(σ0, note): of ``plant``'s own σ0 for ``joint`` and the candidates Fs/(n·Δ) above
    ``bound`` (n in :data:`SPANS`), the one whose replay of ``log`` has the least torque gap
    (:func:`replay_torque_gap`); ``make_text`` turns a plant into its file's text."""
    held = float(plant["friction"]["sigma0"][joint])
    candidates = sorted({held, *(fs_nm / (n * delta) for n in SPANS
                                 if fs_nm / (n * delta) > bound)})
    gaps = []
    for s0 in candidates:
        table = {k: dict(v) for k, v in plant.items()}
        sigma0 = list(table["friction"]["sigma0"])
        sigma0[joint] = s0
        table["friction"]["sigma0"] = sigma0
        gaps.append(replay_torque_gap(log, make_text(table), joint))
    if not all(math.isfinite(g) for g in gaps):
        raise ValueError(f"joint {joint + 1}: a σ0 candidate's replay gave no torque gap")
    best = int(np.argmin(gaps))
    listed = ", ".join(f"{s:.4g} → {g:.3g}" for s, g in zip(candidates, gaps, strict=True))
    note = (f"the plant file's σ0 = {candidates[best]:.4g} N·m/rad: of the candidates (σ0 → "
            f"RMS gap of the low-passed torque, N·m, in a closed-loop replay of "
            f"{Path(log.path).name}: {listed}) the one that follows the trial closest; the "
            f"data bound σ0 only (≥ {bound:.4g})")
    return candidates[best], note
