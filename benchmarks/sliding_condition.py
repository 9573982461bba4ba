"""The sliding condition: the inner loop's mode, the verdict across γs2, and the prediction
validated on full trials. The figures go into docs/sliding.md.

    .venv/bin/python benchmarks/sliding_condition.py [modes] [table] [validate] [limits]

* ``modes`` — the joint loop τ = −Kd·q̇_rig (the rig's velocity filter on the encoder, ZOH plant
  H(q) q̈ = τ at the circle's start pose, friction left out) as a linear discrete system: the
  frequency and damping ratio of its oscillatory modes, reference and fast-inner-loop rig; and
  the spectral peak of the true joint-2 velocity jitter in a simulated trial.
* ``table`` — 12 s trials (1 s PD initialisation) across γs2 on both rigs, each judged as
  ``vsctl check-sliding`` judges a log (sup and p99 of |ε4| after reaching, verdict, in-layer
  fraction, estimator error against the simulated truth).
* ``validate`` — the fast-inner-loop rig (fixtures/fast-inner-loop.toml): a log at its γs2 = 20,
  the prediction with the default options, then full 30 s trials at γs2* and γs2*/2.
* ``limits`` — the prediction with ``search_limits`` on the example log: the γs2 each toggle needs.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy import signal

from vsctl.analysis.sliding import check_sliding
from vsctl.config import load_config
from vsctl.config.params import arm_params_from_config
from vsctl.config.schema import RigConfig
from vsctl.control.sosm import controller_params
from vsctl.logio import read_log
from vsctl.models.arm import inertia_matrix
from vsctl.sim.trial import simulate_to_file
from vsctl.sweep.sliding_predict import PredictOptions, predict
from vsctl.sweep.sliding_whatif import BASELINE, run_whatif, signals_from_trial
from vsctl.velocity.rig import rig_filter

ROOT = Path(__file__).resolve().parents[1]
FAST = ROOT / "fixtures" / "fast-inner-loop.toml"
EXAMPLE = ROOT / "firmware_logs" / "sim-circle-sosm-friction.mcap"
PD1 = ["trajectory.pd_init_s=1.0"]


def rigs() -> dict[str, RigConfig]:
    return {"reference": load_config(overrides=PD1), "fast inner loop": load_config([FAST])}


def loop_modes(cfg: RigConfig) -> list[tuple[float, float, int]]:
    """(frequency Hz, damping ratio, joint moving most) of the oscillatory closed-loop modes
    of τ = −Kd q̇_rig."""
    fs = cfg.rates.control_hz
    dt = 1.0 / fs
    f = rig_filter(cfg.velocity_filter.order, cfg.velocity_filter.cutoff_hz, fs)
    b, a = np.asarray(f.b), np.asarray(f.a)
    m = len(a) - 1
    hinv = np.linalg.inv(np.asarray(inertia_matrix(arm_params_from_config(cfg.robot),
                                                   controller_params(cfg).q_start)))
    kd = np.asarray(cfg.controller.kd)
    n = 6 + 2 * m  # q (2), q̇ (2), q_prev (2), DF2T delay lines (m per joint)

    def step(x: np.ndarray) -> np.ndarray:
        q, v, qp, z = x[0:2], x[2:4], x[4:6], x[6:].reshape(2, m)
        u = (q - qp) * fs
        y = b[0] * u + z[:, 0]
        zn = np.zeros_like(z)
        for i in range(m):
            zn[:, i] = b[i + 1] * u - a[i + 1] * y + (z[:, i + 1] if i + 1 < m else 0.0)
        acc = hinv @ (-kd * y)
        return np.concatenate([q + dt * v + 0.5 * dt * dt * acc, v + dt * acc, q, zn.ravel()])

    mat = np.column_stack([step(e) for e in np.eye(n)])
    modes = []
    vals, vecs = np.linalg.eig(mat)
    for z, vec in zip(vals, vecs.T, strict=True):
        if abs(z) > 1e-9 and z.imag > 1e-9:
            s = np.log(z) * fs
            joint = 1 + int(np.argmax(np.abs(vec[2:4])))
            modes.append((abs(s) / (2 * math.pi), -s.real / abs(s), joint))
    return sorted(modes)


def jitter_peak(cfg: RigConfig, joint: int, no_rounding: bool = False
                ) -> tuple[float, float, float]:
    """The true joint velocity jitter (above 3 Hz) of a 6 s trial: spectral peak (Hz), damping
    ratio from the peak's half-power width (Δf / 2f0), RMS (rad/s)."""
    sig = signals_from_trial(cfg, 6.0, round_pixels=not no_rounding)
    assert sig.qd_true is not None
    b, a = signal.butter(2, 3.0, "high", fs=cfg.rates.control_hz)
    jit = signal.filtfilt(b, a, sig.qd_true[:, joint - 1])
    freq, power = signal.welch(jit, fs=cfg.rates.control_hz, nperseg=4096)
    k = int(np.argmax(power))
    half = power >= power[k] / 2
    lo, hi = k, k
    while lo > 0 and half[lo - 1]:
        lo -= 1
    while hi < len(half) - 1 and half[hi + 1]:
        hi += 1
    width = freq[hi] - freq[lo] + (freq[1] - freq[0])
    return float(freq[k]), float(width / (2 * freq[k])), float(np.std(jit))


def modes() -> None:
    print("joint loop τ = −Kd q̇_rig, linear, friction left out (frequency, damping ratio):")
    for name, cfg in rigs().items():
        text = ", ".join(f"joint {j} {f:.1f} Hz ζ {z:.2f}" for f, z, j in loop_modes(cfg))
        print(f"  {name:<16} {text}")
        for joint in (1, 2):
            for nr in (False, True):
                peak, zeta, rms = jitter_peak(cfg, joint, nr)
                print(f"    true q̇{joint} jitter{' without rounding' if nr else ''}: peak "
                      f"{peak:.1f} Hz, half-power ζ {zeta:.2f}, RMS {rms:.4f} rad/s", flush=True)


TABLE_G = (0.0, 20.0, 100.0, 300.0, 1000.0)


def _table_row(args: tuple[str, RigConfig, float]) -> str:
    name, cfg, g = args
    w = run_whatif(cfg, BASELINE, g, 12.0, 0.25 * cfg.rates.camera_hz)
    v = w.verdict
    e = v.estimator
    assert e is not None
    return (f"| {name} | {g:g} | {v.eps4_sup[0]:.0f}, {v.eps4_sup[1]:.0f} | "
            f"{v.eps4_p99[0]:.0f}, {v.eps4_p99[1]:.0f} | {'yes' if v.holds else 'no'} | "
            f"{100 * v.sliding_fraction:.0f} % | {100 * v.saturated_fraction:.1f} % | "
            f"{e.error_sup[0]:.0f}, {e.error_sup[1]:.0f} | "
            f"{e.true_sup_wide[0]:.0f}, {e.true_sup_wide[1]:.0f} |")


def table() -> None:
    print("| rig | γs2 | sup ε4 u, v | p99 u, v | holds | in layer | saturated | "
          "estimator error u, v | truth at 30 Hz u, v |")
    print("|---|---|---|---|---|---|---|---|---|")
    jobs = [(name, cfg, g) for name, cfg in rigs().items() for g in TABLE_G]
    with ProcessPoolExecutor() as pool:
        for row in pool.map(_table_row, jobs):
            print(row, flush=True)


def _full_trial(args: tuple[float, int, Path]) -> str:
    g, seed, tmp = args
    path = tmp / f"full-{g:.0f}-{seed}.mcap"
    simulate_to_file(load_config([FAST], [f"controller.gamma_s2=[{g},{g}]", f"sim.seed={seed}"]),
                     path, duration_s=31.0, force=True)
    v = check_sliding(read_log(path)).verdict
    return (f"sup {v.eps4_sup[0]:.0f}, {v.eps4_sup[1]:.0f} (p99 {v.eps4_p99[0]:.0f}, "
            f"{v.eps4_p99[1]:.0f}) → {'holds' if v.holds else 'does not hold'}, max sup / γs2 "
            f"{max(v.eps4_sup) / g:.2f}")


def validate() -> None:
    """Predict from an 11 s log at γs2 = 20 (seed 0), for trials as long as the log (the
    default) and for 30 s trials (--confirm-s 30); run 30 s trials at γs2* and γs2*/2 with
    other seeds (noise the prediction never saw)."""
    rig = load_config([FAST])
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        low = tmp / "low.mcap"
        simulate_to_file(rig, low, duration_s=11.0)
        for confirm in (None, 30.0):
            start = time.perf_counter()
            pred = predict(read_log(low), PredictOptions(confirm_s=confirm, limits=False))
            print(f"prediction (confirmation trials of {pred.confirm_s} s; {pred.trials} "
                  f"trials, {time.perf_counter() - start:.0f} s): short trials hold from "
                  f"{pred.search.gamma_star:.0f} (below: {pred.search.below}); γs2* = "
                  f"{pred.gamma_star}", flush=True)
            if pred.gamma_star is None:
                continue
            jobs = [(label, g, seed) for label, g in (("γs2*", pred.gamma_star),
                                                      ("γs2*/2", pred.gamma_star / 2))
                    for seed in (1, 2)]
            with ProcessPoolExecutor() as pool:
                rows = pool.map(_full_trial, [(g, seed, tmp) for _, g, seed in jobs])
                for (label, g, seed), row in zip(jobs, rows, strict=True):
                    print(f"  30 s trial, seed {seed}, at {label} = {g:.0f}: {row}", flush=True)


def limits() -> None:
    start = time.perf_counter()
    pred = predict(read_log(EXAMPLE), PredictOptions(search_limits=True, confirm_s=0.0))
    print(f"example log, every toggle searched ({pred.trials} trials, "
          f"{time.perf_counter() - start:.0f} s); baseline: "
          f"{pred.search.gamma_star or 'none up to ' + format(pred.gamma_max, '.0f')}")
    for x in pred.limits:
        assert x.search is not None
        print(f"  {x.toggle:<16} γs2* on {pred.trial_s:g} s trials: "
              f"{x.search.gamma_star if x.search.gamma_star is not None else 'none'}; "
              + ", ".join(f"{t.gamma_s2:.0f} {'yes' if t.verdict.holds else 'no'} "
                          f"({max(t.verdict.eps4_sup):.0f})" for t in x.search.trials))


PARTS = {"modes": modes, "table": table, "validate": validate, "limits": limits}

if __name__ == "__main__":
    for part in sys.argv[1:] or list(PARTS):
        PARTS[part]()
