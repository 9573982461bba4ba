"""What the bristle page shows: each joint's response to the bristle experiment's sines, the
model σ1 was fitted with driven by the same torque, and each sine's amplitude against its
frequency — the response through the bristle resonance — evaluated once here so the page only
draws.

The model is the identification's own fit (:attr:`vsctl.analysis.friction.JointFit.bristle`,
its σ0, σ1 and J with the sweep's static map), simulated as the fit simulates it
(:func:`vsctl.analysis.friction.bristle.bristle_curve`); σ1 is printed with its status and
standard error only when identified, else its status and why.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from vsctl.logio.reader import TrialLog

if TYPE_CHECKING:  # the identification is imported where it runs (it loads scipy.optimize)
    from vsctl.analysis.friction import FrictionResult, JointFit

Array = NDArray[np.float64]


@dataclass(frozen=True)
class StepAmplitude:
    """One sine's response: the angle's amplitude at its frequency per N·m of its torque
    amplitude (the compliance |θ/τ|, which peaks at the resonance: the sines' torque is
    shaped to keep the deflection even, so the angle's amplitude alone does not)."""

    freq_hz: float
    data: float  # the encoder's, counts/(N·m)
    model: float | None  # the model's, counts/(N·m)


@dataclass(frozen=True)
class BristleJoint:
    joint: int  # 1-based
    t: Array  # s from the joint's first sine
    counts: Array  # encoder angle from the sines' start, counts
    model: Array | None  # the fitted model's angle, counts (each step's offset and slope
    # matched, as the fit leaves them free)
    steps: tuple[StepAmplitude, ...]
    resonance_hz: float | None  # the fit's √(σ0/J)/2π, None without a model
    sigma1: str  # σ1 as the page's title prints it
    note: str  # what the model is, or why there is none


def amplitude(t: Array, y: Array, freq_hz: float) -> float:
    """The amplitude of ``y`` at ``freq_hz`` over ``t`` (least squares on sine, cosine, an
    offset and a slope), in the units of ``y``."""
    w = 2 * math.pi * freq_hz
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones(len(t)), t - t.mean()])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return float(math.hypot(coef[0], coef[1]))


def sigma1_text(fit: JointFit | None) -> str:
    """"σ1 v ± se N·m·s/rad (identified)", or "σ1 <status>"; never a value it does not
    stand for."""
    e = fit.params.get("sigma1") if fit is not None else None
    if e is None:
        return "σ1 not determined"
    if e.status == "identified" and e.value is not None and e.stderr is not None:
        return f"σ1 {e.value:.4g} ± {e.stderr:.2g} N·m·s/rad (identified)"
    return f"σ1 {e.status}"


def bristle_joints(result: FrictionResult | None, logs: list[TrialLog], why: str = ""
                   ) -> list[BristleJoint]:
    """Each joint's sines of the first bristle log among ``logs``, with the fit of ``result``
    (None, ``why`` says why: the data alone)."""
    from vsctl.analysis.friction import joint_data
    from vsctl.analysis.friction.bristle import bristle_curve
    from vsctl.analysis.friction.logdata import listed_bristle

    log = next((lg for lg in logs if lg.experiment_params.get("bristle_steps")), None)
    if log is None:
        return []
    d = joint_data(log)
    out = []
    for j in range(2):
        edges = listed_bristle(log, j)
        if edges is None:
            continue
        fit = next((f for f in result.joints if f.joint == j + 1), None) if result else None
        bf = fit.bristle if fit is not None else None
        curve = bristle_curve(d, j, edges, bf)
        if curve is None:
            continue
        listed = [(float(s["freq_hz"]), float(s["peak_nm"]))
                  for s in log.experiment_params["bristle_steps"] if int(s["joint"]) == j + 1]
        steps = []
        for (a, b), (f_hz, peak) in zip(itertools.pairwise(edges), listed, strict=True):
            # the steady second half of each step: the ringing after the change has died out
            keep = (curve.t >= (a + b) / 2) & (curve.t < b)
            if keep.sum() < 8:
                continue
            if not peak > 0:
                continue
            tt = curve.t[keep]
            steps.append(StepAmplitude(
                f_hz, amplitude(tt, curve.counts[keep], f_hz) / peak,
                amplitude(tt, curve.model[keep], f_hz) / peak if curve.model is not None
                else None))
        e = fit.params.get("sigma1") if fit is not None else None
        if bf is None or curve.model is None:
            reason = (e.note if e is not None and e.note else why) or "no fit"
            note = f"no model curve: {reason}"
        else:
            note = (f"model: the fit's σ0 {bf.sigma0:.4g} N·m/rad, J {bf.inertia:.4g} kg·m² "
                    f"(fitted with σ1), the sweep's Fc, Fs, vs, σ2; resonance "
                    f"{bf.resonance_hz:.3g} Hz, residual {bf.misfit_counts:.2f} counts RMS"
                    + ("" if e is not None and e.status == "identified"
                       else f"; σ1 {e.status if e else 'not determined'}: "
                            f"{e.note if e else ''}"))
        out.append(BristleJoint(j + 1, curve.t - edges[0], curve.counts, curve.model,
                                tuple(steps),
                                bf.resonance_hz if bf is not None else None,
                                sigma1_text(fit), note))
    return out
