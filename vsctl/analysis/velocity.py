"""Velocity from a log: the rig's estimator reproduced, offline estimators, and their comparison.

Works on any vsctl-log/1 file with ``/rig/encoder``: it needs only ``encoder.cpr``,
``rates.control_hz`` and ``velocity_filter.*`` from ``rig_config`` (keys the format requires).
"""

from __future__ import annotations

import functools
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsctl.config.load import MISSING, get_key
from vsctl.errors import LogError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog
from vsctl.velocity import offline
from vsctl.velocity import settings as vs
from vsctl.velocity.rig import rig_filter, rig_velocity

Array = NDArray[np.float64]

METHODS = ("rig", "zero-phase", "kalman", "savgol")
BEST = "kalman"  # the reference when a log carries no truth (lowest error in the benchmark)


@dataclass(frozen=True)
class EncoderData:
    tick: NDArray[np.int64]
    t: Array
    q: Array  # from counts, rad
    qd_logged: Array
    fs: float
    cpr: int
    filter_order: int
    filter_cutoff_hz: float
    counts: NDArray[np.int64]


def _config_value(log: TrialLog, dotted: str) -> Any:
    value = get_key(log.rig_config_table, dotted)
    if value is MISSING:
        raise LogError(f"{log.path}: rig_config has no {dotted}, which the velocity "
                       "estimators need")
    return value


def encoder_data(log: TrialLog) -> EncoderData:
    enc = log.channel(S.TOPIC_ENCODER, "velocity estimation")
    cpr = int(_config_value(log, "encoder.cpr"))
    fs = float(_config_value(log, "rates.control_hz"))
    order = int(_config_value(log, "velocity_filter.order"))
    cutoff = float(_config_value(log, "velocity_filter.cutoff_hz"))
    counts = np.asarray(enc["counts"], dtype=np.float64)
    qd = np.asarray(enc["qd"], dtype=np.float64)
    if counts.ndim != 2 or counts.shape[1] != 2:
        raise LogError(f"{log.path}: /rig/encoder counts are not pairs of integers")
    for name, values in (("counts", counts), ("qd", qd)):
        bad = ~np.isfinite(values).all(axis=1)
        if bad.any():
            raise LogError(f"{log.path}: /rig/encoder has NaN or missing {name} at "
                           f"{int(bad.sum())} samples (first at tick "
                           f"{int(enc['tick'][np.argmax(bad)])})")
    ticks = np.asarray(enc["tick"], dtype=np.int64)
    steps = np.diff(ticks)
    need = "the velocity estimators need a gap-free record in tick order"
    if np.any(steps < 1):  # out of order or repeated: not a gap, a scrambled record
        back = np.nonzero(steps < 1)[0]
        i = int(back[0])
        raise LogError(f"{log.path}: /rig/encoder ticks are out of order or repeated at "
                       f"{len(back)} of {len(ticks)} samples (first: tick {int(ticks[i])} "
                       f"followed by {int(ticks[i + 1])}); {need}")
    if np.any(steps > 1):
        gaps = np.nonzero(steps > 1)[0]
        missing = int(np.sum(steps[gaps] - 1))
        plural = "s" if len(gaps) != 1 else ""
        raise LogError(f"{log.path}: /rig/encoder misses {missing} ticks in {len(gaps)} "
                       f"gap{plural} (first after tick {int(ticks[gaps[0]])}); {need} "
                       "(recover or re-record the trial)")
    q = counts * (2.0 * np.pi / cpr)
    return EncoderData(ticks, np.asarray(enc["t"], dtype=np.float64), q, qd, fs, cpr, order,
                       cutoff, counts.astype(np.int64))


@dataclass(frozen=True)
class SettingsRequest:
    """How the offline estimators' settings are chosen: ``fixed`` — one set for every rig (cell
    measurements, q_c = 0.02, 20 Hz, 61 ms); otherwise from the log
    (:mod:`vsctl.velocity.settings`), except the values given here."""
    fixed: bool = False
    accel_psd: float | None = None
    cutoff_hz: float | None = None
    window_s: float | None = None


class Estimators:
    """The estimators of one encoder record, their settings chosen once and shared: the
    zero-phase and Savitzky–Golay settings are matched to the Kalman estimate, so they need it."""

    def __init__(self, data: EncoderData, request: SettingsRequest = SettingsRequest()) -> None:
        self.data = data
        self.request = request
        self._choices: dict[str, vs.Choice] = {}
        self._v: dict[str, Array] = {}

    @functools.cached_property
    def quantum(self) -> vs.Quantum:
        return vs.encoder_quantum(self.data.counts, self.data.cpr)

    def choice(self, name: str) -> vs.Choice:
        """The setting ``accel_psd``, ``cutoff_hz`` or ``window_s``, with how it was chosen
        (``accel_psd_ml``: the maximum-likelihood q_c that ``accel_psd`` is a third of)."""
        if name in self._choices:
            return self._choices[name]
        req, d = self.request, self.data
        given = getattr(req, name, None)
        if name == "accel_psd_ml":
            c = vs.ml_accel_psd(d.counts, self.quantum, d.fs)
        elif given is not None:
            c = vs.Choice((float(given),) * 2, f"given (--{name.replace('_', '-')})")
        elif req.fixed:
            value = {"accel_psd": offline.KalmanParams().accel_psd,
                     "cutoff_hz": offline.ZeroPhaseParams().cutoff_hz,
                     "window_s": offline.SavgolParams().window_s}[name]
            c = vs.Choice((value, value), "fixed default (the same for every rig)")
        elif name == "accel_psd":
            ml = self.choice("accel_psd_ml")
            how = f"a third of the maximum-likelihood q_c ({vs.ML_SCALE_WHY})"
            if "not determined" in ml.how:
                how += ("; not determined for a joint whose maximum likelihood is at the search "
                        "bound (accel_psd_maximum_likelihood)")
            c = vs.Choice((ml.value[0] * vs.ML_SCALE, ml.value[1] * vs.ML_SCALE), how)
        elif name == "cutoff_hz":
            c = vs.matched_cutoff(d.q, d.fs, self.velocity("kalman"))
        else:
            c = vs.matched_window(d.q, d.fs, self.velocity("kalman"))
        self._choices[name] = c
        return c

    def settings(self, method: str) -> dict[str, Any]:
        """What ``method`` used, and how each setting was chosen (JSON-ready)."""
        _check_method(method)
        if method == "rig":
            return {"filter": {"order": self.data.filter_order,
                               "cutoff_hz": self.data.filter_cutoff_hz,
                               "how": "the log's velocity_filter (the firmware's own)"}}
        out: dict[str, Any] = {"settings": "fixed" if self.request.fixed else "log"}
        if method == "kalman":
            quantum = (vs.Quantum(2 * np.pi / self.data.cpr, 1, "2π/cpr (configuration)")
                       if self.request.fixed else self.quantum)
            out["quantum"] = quantum.as_dict()
            out["measurements"] = (
                "the angle every tick, R = Δ²/12" if self.request.fixed else
                "count boundaries at one-count changes (timing variance), cells (Δ²/12) at "
                "larger changes, cells (4·Δ²/12) while a count dwells")
        name = {"kalman": "accel_psd", "zero-phase": "cutoff_hz", "savgol": "window_s"}[method]
        out[name] = self.choice(name).as_dict()
        if method == "kalman" and "accel_psd_ml" in self._choices:
            out["accel_psd_maximum_likelihood"] = self._choices["accel_psd_ml"].as_dict()
        return out

    def velocity(self, method: str, *, from_rest: bool = False) -> Array:
        """Velocity per tick (T, 2), rad/s, by one of :data:`METHODS`. ``rig`` is the rig's
        estimate only on a record that starts at tick 0 (its filter starts from rest there); on
        a later start (a --from window) it is refused unless ``from_rest`` (the caller discards
        the start-up)."""
        _check_method(method)
        d = self.data
        if method == "rig" and not from_rest and len(d.tick) and d.tick[0] != 0:
            raise LogError(f"the rig's filter runs from rest at tick 0 and this record starts "
                           f"at tick {int(d.tick[0])} (t = {d.t[0]:.3f} s): the rig method "
                           "needs the window to start at the trial start (--from start)")
        if method not in self._v:
            self._v[method] = self._compute(method)
        return self._v[method]

    def _compute(self, method: str) -> Array:
        d = self.data
        if method == "rig":
            if len(d.q) < 2:
                raise LogError("the log has fewer than 2 encoder samples: too short for the "
                               "filter")
            return rig_velocity(rig_filter(d.filter_order, d.filter_cutoff_hz, d.fs), d.q)[0]
        if method == "kalman":
            q_c = self.choice("accel_psd").value
            if self.request.fixed:
                quantum = 2 * np.pi / d.cpr
                return _per_joint(lambda x: offline.kalman_rts(
                    d.q, d.fs, offline.KalmanParams(x, quantum)), q_c)
            qu = self.quantum
            return offline.kalman_quantised(d.counts // qu.steps, qu.rad, d.fs, q_c)
        if method == "zero-phase":
            fc = self.choice("cutoff_hz").value
            return _per_joint(lambda x: offline.zero_phase(
                d.q, d.fs, offline.ZeroPhaseParams(cutoff_hz=x)), fc)
        w = self.choice("window_s").value
        return _per_joint(lambda x: offline.savgol(d.q, d.fs, offline.SavgolParams(window_s=x)),
                          w)


def _per_joint(run: Callable[[float], Array], values: tuple[float, float]) -> Array:
    out = run(values[0])
    if values[1] != values[0]:
        out[:, 1] = run(values[1])[:, 1]
    return out


def _check_method(method: str) -> None:
    if method not in METHODS:
        raise LogError(f"unknown velocity method {method!r}; expected one of "
                       f"{', '.join(METHODS)}")


_SHARED: dict[int, Estimators] = {}


def log_estimators(log: TrialLog) -> Estimators:
    """The :class:`Estimators` of ``log``'s encoder record with the settings chosen from the log,
    made once per loaded log and shared by everything that analyses it (report, velocity
    comparison, sliding check)."""
    key = id(log)
    if key not in _SHARED:
        _SHARED[key] = Estimators(encoder_data(log))
        weakref.finalize(log, _SHARED.pop, key, None)
    return _SHARED[key]


def log_velocity(log: TrialLog, method: str = BEST) -> Array:
    """The velocity of ``log`` by ``method`` (:func:`log_estimators`), computed once per loaded
    log and method; the array is read-only."""
    v = log_estimators(log).velocity(method)
    v.setflags(write=False)
    return v


def lag_seconds(v: Array, ref: Array, fs: float, max_lag_s: float = 0.05) -> float:
    """Delay of ``v`` behind ``ref`` (s, positive = late) minimising the RMS difference,
    refined to a fraction of a tick by a parabola through the best integer lag."""
    n = len(v)
    max_lag = min(int(max_lag_s * fs), n // 4)
    if max_lag < 2:
        return float("nan")
    lags = np.arange(-max_lag, max_lag + 1)
    core = slice(max_lag, n - max_lag)
    cost = np.array([np.mean((v[core] - np.roll(ref, lag, axis=0)[core]) ** 2) for lag in lags])
    k = int(np.argmin(cost))
    if 0 < k < len(lags) - 1:
        return vs.parabola_min(lags[k - 1:k + 2], cost[k - 1:k + 2]) / fs
    return float(lags[k] / fs)


@dataclass(frozen=True)
class MethodScore:
    method: str
    rms_vs_logged: tuple[float, float]  # rad/s per joint
    rms_vs_reference: tuple[float, float] | None
    noise_constant_speed: tuple[float | None, float | None]
    lag_ms: tuple[float, float] | None

    def as_dict(self) -> dict[str, Any]:
        return {"rms_vs_logged_qd": list(self.rms_vs_logged),
                "rms_vs_reference": list(self.rms_vs_reference)
                if self.rms_vs_reference else None,
                "noise_constant_speed": list(self.noise_constant_speed),
                "lag_ms": list(self.lag_ms) if self.lag_ms else None}


@dataclass(frozen=True)
class Comparison:
    reference: str  # "truth" or the method used as reference
    ticks: int
    scores: list[MethodScore]
    settings: dict[str, dict[str, Any]]  # per method, Estimators.settings

    def as_dict(self) -> dict[str, Any]:
        return {"reference": self.reference, "ticks": self.ticks,
                "methods": {s.method: {**s.as_dict(), "settings": self.settings[s.method]}
                            for s in self.scores}}


def _rms(x: Array) -> tuple[float, float]:
    r = np.sqrt(np.mean(x**2, axis=0))
    return (float(r[0]), float(r[1]))


def true_velocity(log: TrialLog, ticks: NDArray[np.int64]) -> Array | None:
    """The simulated rig's true joint velocity at the encoder ticks (scoring only)."""
    truth = log.channels.get(S.TOPIC_TRUTH)
    if truth is None or len(truth) != len(ticks) or not np.array_equal(truth["tick"], ticks):
        return None
    return np.asarray(truth["qd"], dtype=np.float64)


def compare(log: TrialLog, skip_s: float = 0.5,
            request: SettingsRequest | None = None) -> Comparison:
    """Score every method: RMS difference from the logged qd; against the reference (the true
    velocity of a simulated log, else :data:`BEST`) the RMS error, the noise at constant speed
    and the lag. The first ``skip_s`` (filter start-up from rest) is left out of the scores.
    Settings chosen from the log (shared, :func:`log_estimators`) unless ``request`` is given."""
    est = log_estimators(log) if request is None else Estimators(encoder_data(log), request)
    data = est.data
    estimates = {m: est.velocity(m, from_rest=True) for m in METHODS}
    truth = true_velocity(log, data.tick)
    ref_name = "truth" if truth is not None else BEST
    ref = truth if truth is not None else estimates[BEST]
    keep = data.t >= data.t[0] + skip_s
    if keep.sum() < 10:
        raise LogError(f"{log.path}: the log is too short to compare estimators (needs more "
                       f"than {skip_s} s)")
    acc = np.gradient(estimates[BEST], 1.0 / data.fs, axis=0)
    scores = []
    for m in METHODS:
        v = estimates[m]
        vs_logged = _rms((v - data.qd_logged)[keep])
        if m == ref_name:
            scores.append(MethodScore(m, vs_logged, None, (None, None), None))
            continue
        err = (v - ref)[keep]
        noise: list[float | None] = []
        lags: list[float] = []
        for j in range(2):
            steady = keep & (np.abs(acc[:, j]) < 0.05) & (np.abs(ref[:, j]) > 0.02)
            noise.append(float(np.std((v - ref)[steady, j])) if steady.sum() > 100 else None)
            lags.append(1e3 * lag_seconds(v[keep, j], ref[keep, j], data.fs))
        scores.append(MethodScore(m, vs_logged, _rms(err), (noise[0], noise[1]),
                                  (lags[0], lags[1])))
    return Comparison(ref_name, len(data.q), scores, {m: est.settings(m) for m in METHODS})
