"""The camera model from a log: α, θ, β and the latency, fitted from the frames against the
forward kinematics of the encoder angles (paper eq. 9; docs/sliding.md).

The frame that reached the controller at tick n_k gives xs_k ≈ α R(θ) f(q(n_k/f_s − L)) + β.
At a fixed latency L the model is linear, so its residual sum RSS(L) is the latency's profile,
searched over 0–``MAX_LATENCY_S`` (never from the configured ``camera.latency_s``); the
latency's interval is where RSS(L) − RSS_min stays below σ²·τ·χ²₁ (τ the residuals' integrated
autocorrelation). It is not determined (``latency_determined``, ``warnings``) when the 95 %
interval is wider than ±``LATENCY_TOLERANCE_TICKS`` control ticks, touches the end of the range,
holds another minimum, or L and θ correlate beyond ``MAX_THETA_CORR``. ``vsctl.truth`` is never
read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsctl.analysis.search1d import bracketed_root, minimize_bounded
from vsctl.config.fields import section_to_dict
from vsctl.errors import AnalysisError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog
from vsctl.models.arm import forward_kinematics_array
from vsctl.models.camera import project_array
from vsctl.velocity.filters import savgol_filter

Array = NDArray[np.float64]

MAX_LATENCY_S = 0.2  # capture to arrival: up to six frame periods at 30 Hz
SMOOTH_TICKS = 21  # encoder smoothing window (odd), control ticks: ±10 ms, zero phase
GRID_TICKS = 0.5  # grid step of the latency search, control ticks
LATENCY_TOLERANCE_TICKS = 2.0  # 95 % half-width above which the latency is not determined
# |corr(L, θ)| above which the frames determine mostly θ − ωL: the latency then rests on small
# departures from a uniform circle, where unmodelled effects bias it (docs/sliding.md)
MAX_THETA_CORR = 0.9
CHI2_68 = 1.0  # χ²₁ quantiles: one-σ and 95 % profile intervals
CHI2_95 = 3.841
NAMES = ("alpha", "theta", "beta_u", "beta_v", "latency_s")


@dataclass(frozen=True)
class CameraFit:
    alpha: float  # px/m
    theta: float  # rad
    beta: tuple[float, float]  # px
    latency_s: float
    stderr: dict[str, float]  # one σ; latency_s: half the 68 % profile interval
    residual_rms_px: float
    frames: int
    latency_interval_s: tuple[float, float] = (math.nan, math.nan)  # 95 % profile interval
    latency_determined: bool = False
    latency_search_s: tuple[float, float] = (0.0, MAX_LATENCY_S)
    latency_theta_corr: float = math.nan  # correlation of the L and θ estimates
    theta_per_latency: float = math.nan  # rad/s: how θ moves along the profile
    residual_tau: float = 1.0  # integrated autocorrelation of the residuals (≥ 1)
    configured_latency_s: float = math.nan
    warnings: tuple[str, ...] = field(default_factory=tuple)

    def as_dict(self) -> dict[str, Any]:
        return section_to_dict(self)


@dataclass(frozen=True)
class _Similarity:
    a: float  # α cos θ
    b: float  # α sin θ
    beta: tuple[float, float]
    rss: float


def similarity_fit(xb: Array, xs: Array) -> _Similarity:
    """Least squares of xs ≈ [[a, −b], [b, a]] xb + β (N, 2 each), in closed form."""
    xm, um = xb.mean(axis=0), xs.mean(axis=0)
    xc, uc = xb - xm, xs - um
    sxx = float(np.sum(xc * xc))
    if sxx <= 0.0:
        return _Similarity(0.0, 0.0, (float(um[0]), float(um[1])), float(np.sum(uc * uc)))
    p = float(np.sum(xc * uc))
    q = float(np.sum(xc[:, 0] * uc[:, 1] - xc[:, 1] * uc[:, 0]))
    a, b = p / sxx, q / sxx
    beta = (float(um[0] - (a * xm[0] - b * xm[1])), float(um[1] - (b * xm[0] + a * xm[1])))
    rss = max(0.0, float(np.sum(uc * uc)) - (p * p + q * q) / sxx)
    return _Similarity(a, b, beta, rss)


def profile_rss(xb_grid: Array, xs: Array) -> Array:
    """RSS(L) of :func:`similarity_fit` for a stack of base-frame paths (G, N, 2), vectorised."""
    xc = xb_grid - xb_grid.mean(axis=1, keepdims=True)
    uc = xs - xs.mean(axis=0)
    sxx = np.sum(xc * xc, axis=(1, 2))
    p = np.einsum("gnk,nk->g", xc, uc)
    q = xc[:, :, 0] @ uc[:, 1] - xc[:, :, 1] @ uc[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        rss = float(np.sum(uc * uc)) - np.where(sxx > 0, (p * p + q * q) / sxx, 0.0)
    return np.asarray(np.maximum(rss, 0.0), dtype=np.float64)


def smooth_encoder(t: Array, q: Array, fs: float) -> Array:
    """The encoder angles (N, 2) through a zero-phase cubic Savitzky–Golay filter of
    ``SMOOTH_TICKS`` ticks, each gap-free run apart. Interpolating the raw counts would make
    RSS(L) ripple with a period of one tick (a frame between two ticks averages two
    quantisation errors, one on a tick keeps its own) by more than the noise allows."""
    out = q.copy()
    breaks = np.nonzero(np.diff(t) > 1.5 / fs)[0] + 1
    for run in np.split(np.arange(len(t)), breaks):
        if len(run) >= SMOOTH_TICKS:
            out[run] = savgol_filter(q[run], SMOOTH_TICKS, 3)
    return out


def integrated_autocorrelation(r: Array) -> float:
    """τ = 1 + 2 Σ ρk over the initial positive lags (Geyer), of a residual series (N,)."""
    r = r - r.mean()
    var = float(r @ r)
    if var <= 0.0 or len(r) < 4:
        return 1.0
    tau = 1.0
    for k in range(1, max(2, len(r) // 10)):
        rho = float(r[:-k] @ r[k:]) / var
        if rho <= 0.0:
            break
        tau += 2.0 * rho
    return tau


def fit_camera(log: TrialLog) -> CameraFit:
    cam = log.channel(S.TOPIC_CAMERA, "the camera fit")
    enc = log.channel(S.TOPIC_ENCODER, "the camera fit")
    cfg = log.config
    fs = cfg.rates.control_hz
    l1, l2 = cfg.robot.l
    valid = np.asarray(cam["valid"], dtype=bool)
    xs = np.asarray(cam["xs"], dtype=np.float64)[valid]
    arrival = np.asarray(cam["tick"], dtype=np.float64)[valid] / fs
    t_enc = np.asarray(enc["t"], dtype=np.float64)
    q_enc = np.asarray(enc["counts"], dtype=np.float64) * (2 * math.pi / cfg.encoder.cpr)
    keep = (arrival - MAX_LATENCY_S > t_enc[0]) & (arrival < t_enc[-1])
    xs, arrival = xs[keep], arrival[keep]
    if len(xs) < 20:
        raise AnalysisError(f"{log.path}: {len(xs)} usable camera frames; the camera fit "
                            "needs at least 20")

    q_enc = smooth_encoder(t_enc, q_enc, fs)

    def base_points_many(latencies: Array) -> Array:
        """f(q(arrival − L)) for each L: (G, N, 2)."""
        t = (arrival[None, :] - latencies[:, None]).ravel()
        q = np.column_stack([np.interp(t, t_enc, q_enc[:, j]) for j in range(2)])
        xb = forward_kinematics_array(l1, l2, q)
        return np.asarray(xb.reshape(len(latencies), len(arrival), 2), dtype=np.float64)

    def base_points(latency: float) -> Array:
        xb: Array = base_points_many(np.array([latency]))[0]
        return xb

    xb_mid = base_points(0.5 * MAX_LATENCY_S)
    if np.ptp(xb_mid[:, 0]) < 1e-3 and np.ptp(xb_mid[:, 1]) < 1e-3:
        raise AnalysisError(f"{log.path}: the landmark barely moves; the camera cannot be "
                            "fitted")

    # the profile on the grid, then the minimum refined between its grid neighbours
    step = GRID_TICKS / fs
    grid = np.arange(0.0, MAX_LATENCY_S + 0.5 * step, step)
    parts = np.array_split(grid, max(1, len(grid) * len(xs) // 400_000))  # bounded memory
    prof = np.concatenate([profile_rss(base_points_many(part), xs) for part in parts])
    k = int(np.argmin(prof))

    def rss_at(lat: float) -> float:
        return similarity_fit(base_points(lat), xs).rss

    lo_k, hi_k = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    ref_x, ref_fun = minimize_bounded(rss_at, float(lo_k), float(hi_k), xatol=1e-7)
    lat = ref_x if ref_fun <= prof[k] else float(grid[k])
    best = similarity_fit(base_points(lat), xs)
    alpha, theta = math.hypot(best.a, best.b), math.atan2(best.b, best.a)
    n = len(xs)
    resid = project_array(alpha, theta, best.beta, base_points(lat)) - xs
    sigma2 = best.rss / max(1, 2 * n - 5)
    tau = max(integrated_autocorrelation(resid[:, 0]), integrated_autocorrelation(resid[:, 1]))

    def interval(chi2: float) -> tuple[float, float, bool]:
        """Where the profile stays within σ²τχ² of its minimum; False if not one piece."""
        thr = best.rss + chi2 * sigma2 * tau
        under = prof <= thr
        under[k] = True
        ends = []
        for direction in (-1, 1):
            i = k
            while 0 <= i + direction < len(grid) and under[i + direction]:
                i += direction
            j = i + direction
            if not 0 <= j < len(grid):
                ends.append(float(grid[i]))
                continue
            inner = lat if i == k else float(grid[i])
            outer = float(grid[j])
            f_in, f_out = rss_at(inner) - thr, rss_at(outer) - thr
            ends.append(bracketed_root(lambda x: rss_at(x) - thr, inner, outer)
                        if f_in < 0.0 < f_out else inner)
        lo, hi = min(ends), max(ends)
        connected = not bool(np.any(under & ((grid < lo - step) | (grid > hi + step))))
        return lo, hi, connected

    lo68, hi68, _ = interval(CHI2_68)
    lo95, hi95, connected = interval(CHI2_95)
    lat_err = 0.5 * (hi68 - lo68)

    # covariance of all five at the optimum (Gauss–Newton, residual correlation included)
    jac = _jacobian(alpha, theta, base_points, lat)
    cov = np.linalg.pinv(jac.T @ jac) * sigma2 * tau
    err = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    stderr = {name: float(e) for name, e in zip(NAMES, err, strict=True)}
    stderr["latency_s"] = max(lat_err, float(err[4]))
    corr = float(cov[1, 4] / math.sqrt(cov[1, 1] * cov[4, 4])) if cov[1, 1] * cov[4, 4] > 0 \
        else math.nan
    th_lo = _theta_at(base_points(lo95), xs)
    th_hi = _theta_at(base_points(hi95), xs)
    dtheta = (th_hi - th_lo) / (hi95 - lo95) if hi95 > lo95 else math.nan

    warnings: list[str] = []
    tol = LATENCY_TOLERANCE_TICKS / fs
    edge = lo95 <= grid[0] + 0.5 * step or hi95 >= grid[-1] - 0.5 * step
    wide = 0.5 * (hi95 - lo95) > tol or not abs(corr) <= MAX_THETA_CORR
    if not connected:
        warnings.append(f"more than one camera latency fits the frames within the noise "
                        f"(profile minima outside {1e3 * lo95:.1f}–{1e3 * hi95:.1f} ms): the "
                        "latency is not determined")
    if edge:
        warnings.append(f"the camera latency fit reaches the end of the searched "
                        f"0–{1e3 * MAX_LATENCY_S:.0f} ms: not determined")
    if wide:
        warnings.append(f"this trajectory does not separate the camera latency from the "
                        f"camera rotation θ (correlation {corr:+.2f}; 95 % interval "
                        f"{1e3 * lo95:.1f}–{1e3 * hi95:.1f} ms, θ moving {1e-3 * dtheta:+.2e} "
                        "rad per ms of latency): the latency is not determined (a trial with "
                        "speed changes, e.g. the PD initialisation, separates them)")
    configured = cfg.camera.latency_s
    if not (lo95 <= configured <= hi95) and connected and not edge:
        warnings.append(f"the configured camera.latency_s = {1e3 * configured:.1f} ms lies "
                        f"outside the fitted 95 % interval {1e3 * lo95:.1f}–{1e3 * hi95:.1f} "
                        "ms")
    rms = float(np.sqrt(np.mean(resid**2) * 2))
    return CameraFit(alpha, theta, best.beta, lat, stderr, rms, n,
                     latency_interval_s=(lo95, hi95),
                     latency_determined=connected and not edge and not wide,
                     latency_search_s=(float(grid[0]), float(grid[-1])),
                     latency_theta_corr=corr, theta_per_latency=dtheta, residual_tau=tau,
                     configured_latency_s=configured, warnings=tuple(warnings))


def _theta_at(xb: Array, xs: Array) -> float:
    f = similarity_fit(xb, xs)
    return math.atan2(f.b, f.a)


def _jacobian(alpha: float, theta: float, base_points: Any, lat: float) -> Array:
    """∂(residual)/∂(α, θ, βu, βv, L), rows u then v; ∂/∂L by a central difference of f(q)."""
    xb = base_points(lat)
    h = 1e-5
    dxb = (base_points(lat + h) - base_points(lat - h)) / (2 * h)
    c, s = math.cos(theta), math.sin(theta)
    n = len(xb)
    jac = np.zeros((2 * n, 5))
    jac[:n, 0] = c * xb[:, 0] - s * xb[:, 1]
    jac[n:, 0] = s * xb[:, 0] + c * xb[:, 1]
    jac[:n, 1] = alpha * (-s * xb[:, 0] - c * xb[:, 1])
    jac[n:, 1] = alpha * (c * xb[:, 0] - s * xb[:, 1])
    jac[:n, 2] = 1.0
    jac[n:, 3] = 1.0
    jac[:n, 4] = alpha * (c * dxb[:, 0] - s * dxb[:, 1])
    jac[n:, 4] = alpha * (s * dxb[:, 0] + c * dxb[:, 1])
    return jac
