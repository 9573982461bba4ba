"""The γs2 that would make the sliding mode exist, predicted by what-if closed-loop trials
(docs/sliding.md, "The prediction, by what-if trials"): from a log, the simulated rig
(:func:`vsctl.sweep.sliding_whatif.what_if_rig`) runs short trials, each judged by
:func:`vsctl.analysis.sliding.judge` — a replica at the log's γs2, a search over γs2 up to the
torque-limited ceiling (a log-spaced grid, then rounds of log-scale bisection, as many points a
round as there are workers), confirmation trials as long as the log's servoing, and the what-if
toggles. Trials run on worker processes (``concurrent.futures``), or on Dask when a scheduler
address is given, as ``vsctl sweep`` does.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vsctl import progress
from vsctl.analysis.camera_fit import CameraFit
from vsctl.analysis.sliding import (
    CameraModel,
    SlidingCheck,
    Verdict,
    check_sliding,
    default_cutoff,
    judge,
    signals_from_log,
)
from vsctl.config.plant import PlantSource
from vsctl.config.schema import RigConfig
from vsctl.errors import AnalysisError, ConfigError, VsctlError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog
from vsctl.sweep.sliding_whatif import (
    BASELINE,
    OTHER_SEED,
    TOGGLES,
    WhatIfTrial,
    gamma_ceiling,
    run_whatif,
    toggled,
    what_if_rig,
)

LOW_RATIO = 64.0  # the search starts at G_max / 64
MAX_CONFIRM_S = 30.0  # confirmation trials are as long as the log's servoing, at most this
CONFIRM_STEP = math.sqrt(2.0)  # γs2 steps of the confirmation trials
CONFIRM_ROUNDS = 2
Task = tuple[str, float, float]  # (scenario, γs2, duration incl. PD initialisation, s)


@dataclass(frozen=True)
class PredictOptions:
    trial_s: float = 4.0  # circle seconds per trial, after the log's PD initialisation
    grid: int = 3  # log-spaced points of the first round
    rounds: int = 2  # bisection rounds after the grid
    gamma_max: float | None = None  # default: the torque-limited ceiling
    search_limits: bool = False  # search every toggle too (instead of one trial each)
    confirm_s: float | None = None  # confirmation trial length (default: the log's), 0: none
    limits: bool = True  # the what-if toggles (False: only the search)
    workers: int | None = None  # default: every core
    scheduler: str | None = None  # a Dask scheduler address

    def __post_init__(self) -> None:
        if not self.trial_s >= 1.0:
            raise VsctlError(f"trial length {self.trial_s:g} s: at least 1 s of circle")
        if self.grid < 2 or self.rounds < 0:
            raise VsctlError("the search needs a grid of ≥ 2 points and ≥ 0 rounds")
        if self.confirm_s is not None and not self.confirm_s >= 0:
            raise VsctlError(f"confirmation length {self.confirm_s:g} s: expected ≥ 0")
        if self.gamma_max is not None and not self.gamma_max > 0:
            raise VsctlError(f"G_max {self.gamma_max:g}: expected a positive γs2 in px/s²")


@dataclass(frozen=True)
class Search:
    """The search on one scenario: every trial, the smallest γs2 that held and the largest
    below it that did not."""

    scenario: str
    trials: tuple[WhatIfTrial, ...]
    gamma_star: float | None  # smallest γs2 that held (None: none up to gamma_max)
    below: float | None  # largest γs2 below gamma_star that did not hold
    gamma_max: float

    def as_dict(self) -> dict[str, Any]:
        return {"scenario": self.scenario, "gamma_star": self.gamma_star, "below": self.below,
                "gamma_max": self.gamma_max, "trials": [t.as_dict() for t in self.trials]}


@dataclass(frozen=True)
class Limit:
    """One limiting factor, measured: the toggle's trial at ``gamma_s2`` against the baseline's
    trial at the same γs2, and (with ``search_limits``) the γs2 the toggled rig needs."""

    toggle: str
    what: str
    gamma_s2: float
    baseline_sup_norm: float
    sup_norm: float
    holds: bool
    search: Search | None
    spread: float  # the trial-to-trial spread of sup ‖ε4‖ (relative), from another seed

    @property
    def significant(self) -> bool:
        """The change is more than twice the spread between two noise seeds of the baseline
        (one extra seed only estimates the spread roughly)."""
        return abs(self.reduction) > 2.0 * self.spread

    @property
    def reduction(self) -> float:
        """The share of sup ‖ε4‖ the factor accounts for (1 − toggled / baseline)."""
        return 1.0 - self.sup_norm / self.baseline_sup_norm if self.baseline_sup_norm else 0.0

    def as_dict(self) -> dict[str, Any]:
        return {"toggle": self.toggle, "what": self.what, "gamma_s2": self.gamma_s2,
                "baseline_sup_norm": self.baseline_sup_norm, "sup_norm": self.sup_norm,
                "reduction": self.reduction, "significant": self.significant,
                "holds": self.holds,
                "gamma_star": self.search.gamma_star if self.search else None,
                "search": self.search.as_dict() if self.search else None}


@dataclass(frozen=True)
class Prediction:
    """What γs2 the simulated rig of a log needs, and what limits it."""

    trial_s: float
    pd_init_s: float
    gamma_max: float
    gamma_max_basis: str
    camera: CameraFit
    config_files: tuple[str, ...]
    replica: WhatIfTrial  # at the log's γs2
    other_seed: WhatIfTrial  # the replica with other sensor noise
    spread: float  # trial-to-trial spread of sup ‖ε4‖: |other seed / replica − 1|
    search: Search  # short trials
    limits: tuple[Limit, ...]
    gamma_star: float | None  # the prediction: held on a confirmation trial (or the search's)
    confirm_s: float | None  # circle seconds of the confirmation trials (None: none run)
    confirm: tuple[WhatIfTrial, ...]
    workers: int
    trials: int
    wall_s: float
    plant: PlantSource  # which plant the what-if trials ran on
    notes: tuple[str, ...] = field(default=())

    def as_dict(self) -> dict[str, Any]:
        return {"trial_s": self.trial_s, "pd_init_s": self.pd_init_s,
                "gamma_max": self.gamma_max, "gamma_max_basis": self.gamma_max_basis,
                "gamma_star": self.gamma_star, "search_gamma_star": self.search.gamma_star,
                "search_below": self.search.below, "confirm_s": self.confirm_s,
                "confirm": [t.as_dict() for t in self.confirm],
                "camera_fit": self.camera.as_dict(), "config_files": list(self.config_files),
                "plant": self.plant.as_dict(),
                "replica": self.replica.as_dict(), "other_seed": self.other_seed.as_dict(),
                "spread": self.spread, "search": self.search.as_dict(),
                "limits": [x.as_dict() for x in self.limits], "workers": self.workers,
                "trials": self.trials, "wall_s": self.wall_s, "notes": list(self.notes)}


class _Runner:
    """Runs batches of (scenario, γs2, duration) trials on ``pool`` (processes or Dask's
    executor; None: in this process), reporting each."""

    def __init__(self, configs: dict[str, RigConfig], cutoff_hz: float, workers: int,
                 pool: Executor | None, bar: progress.Task) -> None:
        self.configs, self.cutoff_hz, self.workers = configs, cutoff_hz, workers
        self.pool, self.bar = pool, bar
        self.done: dict[Task, WhatIfTrial] = {}
        self.planned = 0

    def run(self, tasks: Sequence[Task], planned_more: int = 0) -> list[WhatIfTrial]:
        todo = [t for t in dict.fromkeys(tasks) if t not in self.done]
        self.planned = max(self.planned, len(self.done) + len(todo) + planned_more)
        self.bar.set_total(self.planned)
        fc = self.cutoff_hz
        if self.pool is None:
            for s, g, d in todo:
                self._finish((s, g, d), run_whatif(self.configs[s], s, g, d, fc))
        else:
            pending = {self.pool.submit(run_whatif, self.configs[s], s, g, d, fc): (s, g, d)
                       for s, g, d in todo}
            for fut in as_completed(pending):
                self._finish(pending[fut], fut.result())
        return [self.done[t] for t in tasks]

    def _finish(self, task: Task, trial: WhatIfTrial) -> None:
        self.done[task] = trial
        v = trial.verdict
        self.bar.advance(1)
        self.bar.describe(f"{trial.scenario}, γs2 {trial.gamma_s2:.0f}, "
                          f"{trial.duration_s:g} s: "
                          + ("holds" if v.holds else
                             f"no (sup {v.eps4_sup[0]:.0f}, {v.eps4_sup[1]:.0f})"))

    def trials(self, scenario: str, duration_s: float) -> list[WhatIfTrial]:
        return sorted((v for (s, _, d), v in self.done.items()
                       if s == scenario and d == duration_s), key=lambda t: t.gamma_s2)


def _bracket(trials: Sequence[WhatIfTrial]) -> tuple[float | None, float | None]:
    held = sorted(t.gamma_s2 for t in trials if t.verdict.holds)
    if not held:
        return None, None
    star = held[0]
    failed = [t.gamma_s2 for t in trials if not t.verdict.holds and t.gamma_s2 < star]
    return star, (max(failed) if failed else None)


def _search(runner: _Runner, scenario: str, g_max: float, duration_s: float,
            opts: PredictOptions, first: Sequence[Task] = ()) -> Search:
    """Grid, then rounds of log-scale bisection with ``runner.workers`` points a round."""
    width = max(1, runner.workers)
    grid = [(scenario, float(g), duration_s)
            for g in np.geomspace(g_max / LOW_RATIO, g_max, opts.grid)]
    runner.run([*first, *grid], planned_more=opts.rounds * width)
    for _ in range(opts.rounds):
        star, below = _bracket(runner.trials(scenario, duration_s))
        if star is None or below is None:
            break
        inner = np.geomspace(below, star, width + 2)[1:-1]
        runner.run([(scenario, float(g), duration_s) for g in inner])
    trials = runner.trials(scenario, duration_s)
    return Search(scenario, tuple(trials), *_bracket(trials), g_max)


def _confirm(runner: _Runner, g_short: float, g_max: float, duration_s: float
             ) -> tuple[float | None, tuple[WhatIfTrial, ...]]:
    """Trials as long as the log's at γs2 = g_short·√2^i (one per worker a round, at most
    CONFIRM_ROUNDS rounds, capped at g_max): the smallest that holds is the prediction."""
    width = max(1, runner.workers)
    for r in range(CONFIRM_ROUNDS):
        gs = sorted({min(g_max, g_short * CONFIRM_STEP ** (r * width + i)) for i in range(width)})
        runner.run([(BASELINE, g, duration_s) for g in gs],
                   planned_more=(CONFIRM_ROUNDS - r - 1) * width)
        if _bracket(runner.trials(BASELINE, duration_s))[0] is not None or gs[-1] >= g_max:
            break
    trials = tuple(runner.trials(BASELINE, duration_s))
    return _bracket(trials)[0], trials


def predict(log: TrialLog, opts: PredictOptions = PredictOptions(),
            config_files: Sequence[Path] = (), overrides: Sequence[str] = (),
            fit: CameraFit | None = None, plant: Path | None = None) -> Prediction:
    """Predict the smallest γs2 for which the sliding condition holds on the log's rig
    (``fit``: the camera already fitted from the log; ``plant``: a plant file to run the
    what-if trials on instead, :func:`~vsctl.sweep.sliding_whatif.what_if_rig`). Reports
    each trial through :mod:`vsctl.progress` as the task "what-if trials"."""
    start = time.perf_counter()
    base, fit, source = what_if_rig(log, config_files, overrides, fit, plant)
    g_trial = float(max(base.controller.gamma_s2))
    notes: list[str] = []
    if base.controller.gamma_s2[0] != base.controller.gamma_s2[1]:
        notes.append(f"the log's γs2 differs per axis {list(base.controller.gamma_s2)}; the "
                     f"replica and the toggles run at {g_trial:g} on both")
    if not fit.latency_determined and plant is None:
        lo, hi = fit.latency_interval_s
        notes.append(f"the camera fit did not determine the latency (95 % {1e3 * lo:.1f}–"
                     f"{1e3 * hi:.1f} ms); the simulated rig uses its best estimate "
                     f"{1e3 * base.camera.latency_s:.1f} ms")
    if opts.gamma_max is not None:
        g_max, basis = opts.gamma_max, "given"
    else:
        g_max = gamma_ceiling(base)
        basis = ("torque limits: the sign term alone as image acceleration reaches τmax at "
                 "some pose of the circle")
    if not math.isfinite(g_max):
        raise AnalysisError("the torque-limited γs2 ceiling is not finite; give --g-max")
    configs = {BASELINE: base, **{k: toggled(base, k) for k in (OTHER_SEED, *TOGGLES)}}
    pd = base.trajectory.pd_init_s
    short = pd + opts.trial_s
    confirm_s = _log_servo_s(log) if opts.confirm_s is None else opts.confirm_s
    confirm_s = min(confirm_s, MAX_CONFIRM_S)
    workers = opts.workers or os.cpu_count() or 1
    toggles = tuple(TOGGLES) if opts.limits else ()
    first = [(BASELINE, g_trial, short), (OTHER_SEED, g_trial, short),
             *([] if opts.search_limits else [(k, g_trial, short) for k in toggles])]
    with _workers(opts, workers) as pool, progress.task("what-if trials", None, "trial") as bar:
        runner = _Runner(configs, default_cutoff(base.rates.camera_hz), workers, pool, bar)
        search = _search(runner, BASELINE, g_max, short, opts, first)
        limit_searches = ({k: _search(runner, k, g_max, short, opts, [(k, g_trial, short)])
                           for k in toggles} if opts.search_limits else {})
        confirm: tuple[WhatIfTrial, ...] = ()
        confirmed = search.gamma_star  # without confirmation trials, the search's
        if search.gamma_star is not None and confirm_s > opts.trial_s:
            confirmed, confirm = _confirm(runner, search.gamma_star, g_max, pd + confirm_s)
    replica = runner.done[(BASELINE, g_trial, short)]
    other = runner.done[(OTHER_SEED, g_trial, short)]
    sup0 = replica.verdict.eps4_sup_norm
    spread = abs(other.verdict.eps4_sup_norm / sup0 - 1.0) if sup0 > 0 else 0.0
    limits = tuple(
        Limit(k, TOGGLES[k], g_trial, sup0, runner.done[(k, g_trial, short)].verdict.eps4_sup_norm,
              runner.done[(k, g_trial, short)].verdict.holds, limit_searches.get(k), spread)
        for k in toggles)
    return Prediction(opts.trial_s, pd, g_max, basis, fit,
                      tuple(str(p) for p in config_files), replica, other, spread, search, limits,
                      confirmed, confirm_s if confirm else None, confirm, workers,
                      len(runner.done), time.perf_counter() - start, source, tuple(notes))


def _log_servo_s(log: TrialLog) -> float:
    """Seconds of visual servoing in the log."""
    mode = log.channel(S.TOPIC_STATE)["mode"]
    return float((mode == "visual-servo").sum()) / log.config.rates.control_hz


@contextlib.contextmanager
def _workers(opts: PredictOptions, workers: int) -> Iterator[Executor | None]:
    """A process pool (``workers`` > 1), in-process (1: None), or a Dask client's executor
    (``scheduler``)."""
    if opts.scheduler:
        from vsctl.sweep.runner import dask_client

        with dask_client(opts.scheduler, opts.workers) as client:
            yield client.get_executor(pure=False)
    elif workers > 1:
        pool = ProcessPoolExecutor(max_workers=workers)
        try:
            yield pool
        finally:
            pool.shutdown(cancel_futures=True)
    else:
        yield None


@dataclass(frozen=True)
class SlidingResult:
    """What ``vsctl check-sliding`` reports (and the report's sliding page renders): the
    verdict on the logged trial, an optional static re-reading against another γs2 (labelled:
    not a prediction), and the prediction by what-if trials (None with ``--no-predict``)."""

    check: SlidingCheck
    static: Verdict | None
    prediction: Prediction | None

    @property
    def holds(self) -> bool:
        return self.check.holds

    @property
    def suggested_gamma_s2(self) -> float | None:
        """The predicted γs2 (None when not predicted or none held up to G_max)."""
        return self.prediction.gamma_star if self.prediction is not None else None

    def as_dict(self) -> dict[str, Any]:
        return {"verdict": self.check.as_dict(),
                "static_check": self.static.as_dict() if self.static is not None else None,
                "prediction": self.prediction.as_dict() if self.prediction is not None
                else None,
                "suggested_gamma_s2": self.suggested_gamma_s2}


def check_and_predict(log: TrialLog, *, static_gamma_s2: tuple[float, float] | None = None,
                      predict_opts: PredictOptions | None = None,
                      config_files: Sequence[Path] = (), overrides: Sequence[str] = (),
                      plant: Path | None = None) -> SlidingResult:
    """The verdict on the log, a static re-reading if asked, and (unless ``predict_opts`` is
    None) the prediction. ``config_files``/``overrides``/``plant`` set the what-if rig only."""
    if predict_opts is None and (config_files or overrides or plant is not None):
        raise ConfigError("-c/--set/--plant change the simulated rig of the prediction; they "
                          "have no effect with --no-predict")
    if predict_opts is not None and log.window is not None and not log.window.whole:
        raise ConfigError("the prediction's what-if trials are whole trials built from the "
                          "whole log (camera fit, servo length): with --from/--to give "
                          "--no-predict, for the verdict on the window")
    check = check_sliding(log)
    static = None
    if static_gamma_s2 is not None:
        sig = signals_from_log(log)
        static, _ = judge(sig, CameraModel(check.camera.alpha, check.camera.theta,
                                           check.camera.beta), static_gamma_s2)
    pred = (predict(log, predict_opts, config_files, overrides, check.camera, plant)
            if predict_opts is not None else None)
    return SlidingResult(check, static, pred)
