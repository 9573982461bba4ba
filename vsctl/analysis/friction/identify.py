"""Identify the LuGre parameters of each joint from friction-sweep and presliding logs."""

from __future__ import annotations

import contextlib
import math
from typing import Any

import numpy as np

from vsctl.analysis.friction.bristle import sigma1_estimate
from vsctl.analysis.friction.logdata import (
    JointData,
    joint_data,
    listed_bristle,
    listed_ramps,
)
from vsctl.analysis.friction.plateaus import SETTLE_COUNTS, detect_plateaus, measure_all
from vsctl.analysis.friction.presliding import fit_sigma0
from vsctl.analysis.friction.result import (
    ASSUMED,
    BOUND,
    IDENTIFIED,
    Estimate,
    FrictionResult,
    JointFit,
    not_determined,
)
from vsctl.analysis.friction.static_fit import fit_static_map
from vsctl.config.params import arm_params_from_config
from vsctl.errors import AnalysisError, LogError
from vsctl.logio.reader import TrialLog
from vsctl.models.arm import inertia_matrix
from vsctl.models.lugre import LugreParams, passivity_warning

DIRECTIONS = ("both", "positive", "negative")  # of motion whose plateaus a fit keeps
SETTLE_LENGTHS = 5.0  # with σ0 identified: skip five bristle lengths Fs/σ0 of each plateau
# --fill-assumed: σ1 at this fraction of the passivity limit σ2·Fc/(Fs − Fc)
PASSIVITY_MARGIN = 0.5
DAMPING_RATIO = 1.0  # ... and at most the σ1 that damps the stick dynamics critically
SIGMA1_WHY = ("no bristle data: below breakaway σ1 only damps the bristle spring's ringing, "
              "which the sweep and the slow ramps do not excite above the torque noise and "
              "cogging (the ramps' output-error fit's σ1 is off by up to 20× in the "
              "benchmark); record a bristle experiment (small-amplitude sines through the "
              "resonance √(σ0/J)) to measure it")


def configured_inertia(log: TrialLog, joint: int) -> float | None:
    """H_jj of the configured robot at the sweep pose (kg·m²), or None without a robot model."""
    try:
        cfg = log.config
    except LogError:
        return None
    pose = log.experiment_params.get("pose", list(cfg.experiments.friction_sweep.pose))
    h = inertia_matrix(arm_params_from_config(cfg.robot), (float(pose[0]), float(pose[1])))
    return float(h[joint][joint])


def identify(logs: list[TrialLog], joints: tuple[int, ...] = (0, 1),
             direction: str = "both", fill_assumed: bool = False,
             pose_inertia: tuple[float, float] | None = None) -> FrictionResult:
    """Identify LuGre parameters of ``joints`` (0-based) from one or more logs. With
    ``fill_assumed``, every parameter the data do not identify gets an assumed value (σ1 inside
    the passivity region, the rest from the first log's configuration), marked as such.
    ``pose_inertia`` gives each joint's inertia at the experiment's pose (kg·m², e.g. from a
    rigid-body fit) for the pre-sliding fit, instead of the configured robot's.
    ``direction``: ``both``, ``positive`` or ``negative`` (the plateaus kept)."""
    if direction not in DIRECTIONS:
        raise AnalysisError(f"direction must be one of {', '.join(DIRECTIONS)}, got "
                            f"{direction!r}")
    data = [joint_data(log) for log in logs]
    out = []
    for j in joints:
        fit = JointFit(j + 1, direction=direction)
        ramps: list[tuple[JointData, list[tuple[float, float]]]] = []
        plateau_spans: list[tuple[JointData, list[tuple[float, float]]]] = []
        prior_vs = 0.02
        for d in data:
            table = d.log.rig_config_table
            with contextlib.suppress(KeyError, TypeError, IndexError, ValueError):
                prior_vs = float(table["friction"]["vs"][j])
            spans = listed_ramps(d.log, j, "plateaus")
            if spans is None and d.log.experiment in ("presliding", "bristle"):
                spans = []  # ramps or sines below breakaway: no sliding plateaus by design
            elif spans is None:
                spans = [(a, b) for _, a, b in detect_plateaus(d, j)]
            plateau_spans.append((d, spans))
            r = listed_ramps(d.log, j)
            if r is not None:
                ramps.append((d, r))
        fit.plateaus = measure_all(plateau_spans, j, direction, SETTLE_COUNTS)
        if all(abs(float(np.ptp(d.q[:, j]))) < 2 * d.delta for d in data):
            raise AnalysisError(f"joint {j + 1} never moves in the data (less than 2 encoder "
                                "counts): nothing to identify")
        if not fit.plateaus:
            raise AnalysisError(f"joint {j + 1}: no constant-speed plateau in the data; "
                                "record a friction-sweep experiment")
        before = list(fit.warnings)
        sol = fit_static_map(fit.plateaus, fit, prior_vs)
        known_inertia = (configured_inertia(data[0].log, j) if pose_inertia is None
                         else float(pose_inertia[j]))
        d, windows = ramps[0] if ramps else (data[0], [])  # none: σ0 not determined
        static = (float(sol.x[0]), float(sol.x[1]), float(sol.x[2]), float(sol.x[3]))
        fit_sigma0(d, j, fit, windows, static, known_inertia)
        s0_est = fit.params["sigma0"]
        if s0_est.status == IDENTIFIED and s0_est.value is not None:
            # again, the plateaus' starts skipped and their transient modelled with this σ0
            s0 = s0_est.value
            length = max(static[1], static[0]) / s0 / data[0].delta
            settle = max(float(SETTLE_COUNTS), SETTLE_LENGTHS * length)
            if settle > SETTLE_COUNTS:
                fit.plateaus = measure_all(plateau_spans, j, direction, settle)
            fit.warnings[:] = before
            sol = fit_static_map(fit.plateaus, fit, prior_vs, s0, data[0].delta)
            static = (float(sol.x[0]), float(sol.x[1]), float(sol.x[2]), float(sol.x[3]))
            fit_sigma0(d, j, fit, windows, static, known_inertia)
        bristle = next(((d, e) for d in data if (e := listed_bristle(d.log, j)) is not None),
                       None)
        if bristle is None:
            fit.params["sigma1"] = not_determined(SIGMA1_WHY)
        else:
            s0_known = fit.params["sigma0"].known
            s0_start = s0_known if s0_known is not None else _configured_sigma0(bristle[0], j)
            # J is fitted with σ0 and σ1: the resonance and its width give all three, and
            # the nominal inertia at the bristle pose would bias σ1 on a rig unlike it
            fit.params["sigma1"], fit.bristle = sigma1_estimate(
                bristle[0], j, bristle[1], static, fit.params["sigma2"], None, s0_start)
        if fill_assumed:
            inertia = known_inertia
            if inertia is None and fit.inertia and fit.inertia > 1e-4:
                inertia = fit.inertia
            fill(fit, data[0].log.rig_config_table.get("friction", {}), inertia)
        elif fit.params["sigma1"].status != IDENTIFIED:
            fit.warnings.append(f"σ1 not determined: {fit.params['sigma1'].note} "
                                "(docs/friction.md); left to the rig's configuration "
                                "(--fill-assumed chooses one inside the passivity region)")
        p = complete_set(fit)
        if p is not None:
            w = passivity_warning(p, j + 1)
            if w:
                fit.warnings.append(w)
        out.append(fit)
    return FrictionResult(out)


def _configured_sigma0(d: JointData, joint: int) -> float:
    """The log's configured σ0 of ``joint``, where the bristle fit starts without an
    identified one."""
    try:
        return float(d.log.rig_config_table["friction"]["sigma0"][joint])
    except (KeyError, IndexError, TypeError, ValueError):
        raise AnalysisError(f"joint {joint + 1}: σ0 is not identified and the bristle log's "
                            "configuration has no friction.sigma0 to start the σ1 fit "
                            "from") from None


def complete_set(fit: JointFit) -> LugreParams | None:
    """The joint's parameters when every one is identified or assumed, else None."""
    v = {k: fit.params[k].known for k in ("sigma0", "sigma1", "sigma2", "fc", "fs", "vs")}
    if any(x is None for x in v.values()):
        return None
    return LugreParams(**{k: float(x) for k, x in v.items() if x is not None})


def fill(fit: JointFit, config: dict[str, Any], inertia: float | None) -> None:
    """Give every parameter the data leave open an assumed value, saying where from: σ1 at
    PASSIVITY_MARGIN of the passivity limit σ2·Fc/(Fs − Fc) (Barabanov & Ortega 2000), and no
    more than critical damping of the stick dynamics; the others from the log's configuration,
    raised to the data's lower bound where it lies below it."""
    est = fit.params

    def configured(key: str) -> float:
        try:
            return float(config[key][fit.joint - 1])
        except (KeyError, IndexError, TypeError, ValueError):
            raise AnalysisError(f"joint {fit.joint}: {key} is not identified and the log's "
                                f"configuration has no friction.{key} to assume") from None

    for key in ("fc", "sigma2", "fs", "vs", "sigma0"):
        e = est[key]
        if e.status in (IDENTIFIED, ASSUMED):
            continue
        value, note = configured(key), f"the log's rig configuration (friction.{key})"
        if e.status == BOUND and e.value is not None:
            note += f"; the data give {key} {'≥' if e.side == 'lower' else '≤'} {e.value:.4g}"
            if e.side == "lower" and value < e.value:
                value, note = e.value, (f"the data's lower bound (the log's configuration, "
                                        f"{value:.4g}, lies below it)")
        est[key] = Estimate(value, None, ASSUMED, note=note)
    fc, fs = est["fc"].value, est["fs"].value
    if fc is not None and fs is not None and fs < fc:
        est["fs"] = Estimate(fc, None, ASSUMED, note=f"Fc (the assumed Fs {fs:.4g} was below "
                                                     "the identified Fc)")
    if est["sigma1"].status == IDENTIFIED:
        return  # measured by the bristle experiment
    fc, fs, s2, s0 = (est[k].value for k in ("fc", "fs", "sigma2", "sigma0"))
    assert fc is not None and fs is not None and s2 is not None and s0 is not None
    limit = s2 * fc / (fs - fc) if fs > fc else math.inf
    crit = 2.0 * DAMPING_RATIO * math.sqrt(s0 * inertia) - s2 if inertia else math.inf
    if not math.isfinite(min(limit, crit)):
        s1, why = 0.0, "no Stribeck drop and no inertia: 0"
    elif PASSIVITY_MARGIN * limit <= crit:
        s1, why = PASSIVITY_MARGIN * limit, (
            f"{PASSIVITY_MARGIN:g} × the passivity limit σ2·Fc/(Fs − Fc) = {limit:.4g}")
    else:
        s1, why = max(crit, 0.0), (
            f"critical damping of the stick dynamics, 2ζ√(σ0 J) − σ2 with ζ = "
            f"{DAMPING_RATIO:g}, J = {inertia:.4g} kg·m² (below {PASSIVITY_MARGIN:g} × the "
            f"passivity limit {limit:.4g})")
    est["sigma1"] = Estimate(s1, None, ASSUMED, note=f"not identifiable; chosen as {why}")
    fit.warnings.append(f"σ1 assumed = {s1:.4g} N·m·s/rad: {why} (σ1 is not identifiable "
                        "from these experiments)")
