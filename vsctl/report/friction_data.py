"""What the friction pages show: the identification's result and the curves its parameters
define, evaluated once here so the pages only draw.

The static map and the plateau residuals use the identified values as the result holds them
(Fc, Fs, vs, σ2, the fit's J and common offset); the pre-sliding page drives the identified
one-joint LuGre model with the logged torque, from the state the holding controller left (as the
identification's output-error fit does), and compares its angle with the encoder's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from vsctl.errors import LogError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog
from vsctl.models.lugre import LugreParams, steady_friction_array
from vsctl.report.bristle_data import BristleJoint, bristle_joints
from vsctl.report.data import Provenance, provenance
from vsctl.velocity import offline

if TYPE_CHECKING:  # the identification is imported where it runs (it loads scipy.optimize)
    from vsctl.analysis.friction import FrictionResult, JointFit

Array = NDArray[np.float64]
STATIC = ("fc", "fs", "vs", "sigma2")
# every friction parameter the report shows, in its order: its symbol and unit
SYMBOLS = {"fc": "Fc", "fs": "Fs", "vs": "vs", "sigma0": "σ0", "sigma1": "σ1", "sigma2": "σ2"}
UNITS = {"fc": "N·m", "fs": "N·m", "vs": "rad/s", "sigma0": "N·m/rad", "sigma1": "N·m·s/rad",
         "sigma2": "N·m·s/rad"}


def value(fit: JointFit, name: str) -> float | None:
    """A parameter's value when the result gives one (identified, bound or assumed)."""
    est = fit.params.get(name)
    if est is None or est.value is None or not math.isfinite(est.value):
        return None
    return float(est.value)


def known(fit: JointFit, name: str) -> float | None:
    """The value when it stands for the parameter: identified or assumed (not a bound)."""
    est = fit.params.get(name)
    stands = est is not None and est.status in ("identified", "assumed")
    return value(fit, name) if stands else None


def bound_side(fit: JointFit, name: str) -> str | None:
    """``lower`` or ``upper`` for a bound, else None."""
    est = fit.params.get(name)
    return (est.side or "lower") if est is not None and est.status == "bound" else None


SPEC = ".4g"  # every friction parameter, on every page: one rounding rule


def estimate_text(fit: JointFit, name: str) -> str:
    """A parameter as the report prints it: the value; "≥ v (bound)"; "v (assumed)";
    "not determined"."""
    est = fit.params.get(name)
    v = value(fit, name)
    if est is None or v is None:
        return "not determined"
    side = bound_side(fit, name)
    if side is not None:
        return f"{'≥' if side == 'lower' else '≤'} {v:{SPEC}} (bound)"
    return f"{v:{SPEC}}" + ("" if est.status == "identified" else f" ({est.status})")


@dataclass(frozen=True)
class StaticMap:
    """The fitted map per direction, as a magnitude against speed: |τ| = g(|v|) + σ2|v| ± c."""

    speed: Array  # rad/s, log-spaced over the plateaus' speeds
    positive: Array  # N·m, moving in +q
    negative: Array  # N·m, moving in −q (magnitude)
    band: tuple[Array, Array] | None  # N·m, low and high: ±2 standard errors of Fc and Fs (+q)
    fs_bound: float | None  # a lower bound of Fs the data guarantee, N·m


@dataclass(frozen=True)
class PlateauPoint:
    velocity: float  # rad/s
    torque: float  # N·m
    used: bool
    # N·m, as a magnitude (sign(v)·(torque − map − J·ā − offset)): what the drawn map (the
    # identified parameters; without the Stribeck term when Fs or vs is not determined) leaves
    residual: float | None


@dataclass(frozen=True)
class PreslidingRamp:
    joint: int
    t: Array  # s from the ramp's start
    tau: Array  # N·m sent
    counts: Array  # encoder angle from the ramp's start, counts
    model: Array | None  # the identified model's angle, counts (offset matched after the peak)
    model_note: str  # what the model is, or why there is none


@dataclass(frozen=True)
class JointFriction:
    fit: JointFit
    points: list[PlateauPoint]
    static: StaticMap | None
    left_out: str = ""  # what the drawn map leaves out, and what that leaves of the plateaus
    rejections: tuple[str, ...] = ()  # each rejection reason once, with its plateaus


@dataclass
class FrictionReport:
    result: FrictionResult | None
    sources: list[Provenance]
    joints: list[JointFriction]
    ramps: list[PreslidingRamp] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    bristle: list[BristleJoint] = field(default_factory=list)  # the bristle sines, per joint


def _static(fit: JointFit) -> tuple[float, float, float, float, bool] | None:
    """(Fc, Fs, vs, σ2, whether the Stribeck part is known) when Fc and σ2 are; without Fs or
    vs the map is drawn without its Stribeck part (Fs = Fc)."""
    fc, fs, vs, s2 = (known(fit, k) for k in STATIC)
    if fc is None or s2 is None:
        return None
    if fs is None or vs is None:
        return fc, fc, 1.0, s2, False
    return fc, fs, vs, s2, True


def static_parameters(fr: FrictionReport) -> dict[int, tuple[float, float, float, float]]:
    """joint → (Fc, Fs, vs, σ2) of each joint whose static map is drawn (Fs = Fc without the
    Stribeck part, as the map is drawn)."""
    out = {}
    for jf in fr.joints:
        p = _static(jf.fit)
        if p is not None:
            out[jf.fit.joint] = (p[0], p[1], p[2], p[3])
    return out


def _offset(fit: JointFit) -> float:
    off = fit.torque_offset
    return float(off.value) if off is not None and off.value is not None else 0.0


def static_map(fit: JointFit) -> StaticMap | None:
    """The fitted map at steady speed, eq. 35: τ = sign(v)·g(v) + σ2·v + c, as a magnitude per
    direction (models.lugre's steady friction, the formula the fit uses); without the
    Stribeck term when Fs or vs is not determined. None without Fc and σ2 or plateaus."""
    params = _static(fit)
    speeds = [abs(p.velocity) for p in fit.plateaus if p.velocity != 0]
    if params is None or not speeds:
        return None
    fc, fs, vs, s2, stribeck = params
    speed = np.geomspace(min(speeds) / 1.5, max(speeds) * 1.2, 300)
    off = _offset(fit)
    steady = steady_friction_array(s2, fc, fs, vs, speed)
    band = None
    efc, efs = fit.params["fc"].stderr, fit.params["fs"].stderr
    if stribeck and efc is not None and efs is not None and math.isfinite(efc + efs):
        band = (steady_friction_array(s2, fc - 2 * efc, fs - 2 * efs, vs, speed) + off,
                steady_friction_array(s2, fc + 2 * efc, fs + 2 * efs, vs, speed) + off)
    fs_bound = value(fit, "fs") if bound_side(fit, "fs") == "lower" else None
    return StaticMap(speed, steady + off, steady - off, band, fs_bound)


def plateau_points(fit: JointFit) -> list[PlateauPoint]:
    """Each plateau, with what the drawn map (and the fit's J·ā and offset) leaves of it."""
    params = _static(fit)
    off = _offset(fit)
    inertia = fit.inertia or 0.0
    out = []
    for p in fit.plateaus:
        res = None
        if params is not None and p.velocity != 0.0:
            fc, fs, vs, s2, _ = params
            model = float(steady_friction_array(s2, fc, fs, vs, np.array([p.velocity]))[0])
            res = math.copysign(1.0, p.velocity) * (p.torque - (model + inertia * p.accel + off))
        out.append(PlateauPoint(p.velocity, p.torque, p.rejected is None, res))
    return out


def left_out(fit: JointFit, points: list[PlateauPoint]) -> str:
    """What the drawn map leaves out, and the largest plateau residual it leaves."""
    params = _static(fit)
    if params is None:
        return ""
    with_res = [p for p in points if p.residual is not None]
    worst = max(with_res, key=lambda p: abs(p.residual or 0.0), default=None)
    tail = ""
    if worst is not None and worst.residual is not None:
        tail = (f"; largest residual {worst.residual * 1e3:+.0f} mN·m at "
                f"{abs(worst.velocity):.3g} rad/s ({'used' if worst.used else 'rejected'})")
    if params[4]:
        return "drawn: the identified Fc, Fs, vs, σ2 and offset" + tail
    why = ("Fs is only bounded" if bound_side(fit, "fs") else "Fs not determined")
    why += ", vs not determined" if known(fit, "vs") is None else ""
    return (f"drawn: Fc + σ2|v| ± c as identified; left out: the Stribeck term ({why})"
            + tail)


def rejections(fit: JointFit) -> tuple[str, ...]:
    """Each rejection reason once, with the plateaus it rejected (their speed, or their start
    time when they have none)."""
    by: dict[str, list[str]] = {}
    for p in fit.plateaus:
        if p.rejected is None:
            continue
        where = (f"{p.velocity:+.3g} rad/s" if p.velocity != 0.0 else f"at {p.t_start:.2f} s")
        by.setdefault(p.rejected, []).append(where)
    return tuple(f"{len(w)} × {reason}: {', '.join(w)}" for reason, w in by.items())


def presliding_ramp(log: TrialLog, joint: int, fit: JointFit | None, t0: float, t1: float,
                    why: str = "") -> PreslidingRamp | None:
    """One ramp's data (joint 1-based) and the identified model's angle over it; without a
    fit (``why`` says why) the data alone; None for a ramp of fewer than 100 ticks."""
    enc = log.channel(S.TOPIC_ENCODER)
    table = log.rig_config_table
    fs_hz = float(table["rates"]["control_hz"])
    delta = 2 * math.pi / int(table["encoder"]["cpr"])
    t = np.asarray(enc["t"], dtype=np.float64)
    j = joint - 1
    w = np.nonzero((t >= t0) & (t < t1))[0]
    if len(w) < 100:
        return None
    q_both = np.asarray(enc["counts"], dtype=np.float64) * delta
    tau = np.asarray(log.channel(S.TOPIC_TORQUE)["tau"], dtype=np.float64)[:, j]
    counts = (q_both[w, j] - q_both[w[0], j]) / delta
    ramp = partial(PreslidingRamp, joint, t[w] - t[w[0]], tau[w], counts)
    if fit is None:
        return ramp(None, f"no model curve: {why}")
    s0 = fit.params.get("sigma0")
    sigma0 = (float(s0.value) if s0 is not None and s0.status == "identified"
              and s0.value is not None else None)
    s1 = known(fit, "sigma1")
    s1_text = (f"σ1 {s1:{SPEC}} {UNITS['sigma1']} ({fit.params['sigma1'].status})"
               if s1 is not None else "")
    x = fit.presliding_x  # the output-error fit's solution: σ0, σ1 (and J without a robot model)
    if s1 is None and x is not None and len(x) >= 2:
        # σ1 not determined: the curve uses the output-error fit's own nuisance value, as that
        # fit did; a nuisance value is never printed as a result
        s1, s1_text = float(x[1]), "σ1 the σ0 fit's nuisance value (not determined)"
    # the static map as the σ0 fit used it: the values the result holds, bounds included
    static = [value(fit, k) for k in STATIC]
    missing = []  # what the model lacks, so the note names it
    if sigma0 is None:
        missing.append(f"σ0 is {'not identified' if s0 is None else s0.status}")
    if s1 is None:
        missing.append("σ1 is not determined")
    missing += [f"{SYMBOLS[k]} has no value" for k, v in zip(STATIC, static, strict=True)
                if v is None]
    if missing or sigma0 is None or s1 is None:  # (the last two for the type checker)
        return ramp(None, f"no model curve: {', '.join(missing)} (the model needs an "
                    "identified σ0, σ1 and the static map's values)")
    from vsctl.analysis.friction import configured_inertia, simulate_joint

    fc, fsn, vs, s2 = (float(v) for v in static if v is not None)
    nuisance_j = x is not None and len(x) >= 3
    inertia = (float(x[2]) if x is not None and nuisance_j else
               configured_inertia(log, j) or fit.inertia or 0.0)
    hold = max(1, int(0.05 * fs_hz))
    z_force = float(np.mean(tau[max(0, w[0] - hold):w[0]])) if w[0] > 0 else 0.0
    f_max = max(fsn, fc)
    v0 = float(offline.zero_phase(q_both, fs_hz)[w[0], j])
    p = LugreParams(sigma0, s1, s2, fc, f_max, vs)
    z0 = float(np.clip(z_force, -f_max, f_max)) / sigma0
    pred = simulate_joint(p, inertia, tau[w], 1.0 / fs_hz, z0, v0=v0) / delta
    first = int(np.argmax(np.abs(tau[w]) >= 0.95 * np.max(np.abs(tau[w]))))
    j_text = ("J the σ0 fit's nuisance value (not determined)" if nuisance_j
              else f"J {inertia:{SPEC}} kg·m² (configured)")
    return ramp(pred + float(np.mean((counts - pred)[first:])),
                f"model: σ0 {sigma0:{SPEC}} N·m/rad (identified); {j_text}; {s1_text}")


def friction_report(result: FrictionResult | None, logs: list[TrialLog], why: str = ""
                    ) -> FrictionReport:
    """The friction pages' data: ``result`` identified from ``logs`` (None, with ``why``, when
    the identification failed: the pre-sliding data are still shown)."""
    joints = []
    for fit in result.joints if result is not None else []:
        points = plateau_points(fit)
        joints.append(JointFriction(fit, points, static_map(fit), left_out(fit, points),
                                    rejections(fit)))
    rep = FrictionReport(result, [provenance(log) for log in logs], joints)
    ramp_logs = [log for log in logs if isinstance(log.experiment_params.get("ramps"), list)]
    for log in ramp_logs[:1]:
        # here: the friction package imports scipy.optimize, which a report without ramps
        # never needs
        from vsctl.analysis.friction.logdata import listed_ramps

        try:
            listed_ramps(log, 0)  # every entry names its joint, start and end, or one line
        except LogError as err:
            rep.notes.append(f"no pre-sliding page: {err}")
            continue
        for r in log.experiment_params["ramps"]:
            joint = int(r["joint"])
            found = next((f for f in result.joints if f.joint == joint), None) if result else None
            ramp = presliding_ramp(log, joint, found, float(r["t_start"]), float(r["t_end"]),
                                   why or f"joint {joint} not identified")
            if ramp is not None:
                rep.ramps.append(ramp)
    if not ramp_logs:
        rep.notes.append("no pre-sliding page: no presliding experiment among the logs "
                         "(σ0 needs one: vsctl simulate --experiment presliding)")
    rep.bristle = bristle_joints(result, logs, why)
    if not joints:
        rep.notes.append(f"no static-map page: {why or 'no joint identified'}")
    return rep
