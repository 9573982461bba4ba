"""The demo: the main job end to end on the built-in simulated rig.

Records the paper's circle with ``sosm-friction`` and with ``sosm``, replays one open loop to
show it reproduces the firmware, checks the sliding condition on it, records a friction sweep
and pre-sliding ramps and identifies the friction from them, and writes one comparison report.
Everything goes into a new folder ``<out>/demo-<time>/`` so nothing earlier is overwritten.
"""

from __future__ import annotations

import datetime as dt
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from vsctl import progress
from vsctl.analysis.friction import Estimate, friction_fragment, identify
from vsctl.analysis.sliding import check_sliding
from vsctl.analysis.tracking import reversal_errors, tracking_summary
from vsctl.config.load import load_config
from vsctl.errors import VsctlError
from vsctl.logio import schemas as S
from vsctl.logio.reader import read_log
from vsctl.replay import open_loop, replay_config
from vsctl.report import Computed, make_report
from vsctl.sim.trial import simulate_to_file


def _folder(out_dir: Path) -> Path:
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    folder = out_dir / f"demo-{stamp}"
    n = 1
    while folder.exists():
        n += 1
        folder = out_dir / f"demo-{stamp}-{n}"
    try:
        folder.mkdir(parents=True)
    except OSError as err:
        raise VsctlError(f"{folder}: cannot create the demo folder ({err.strerror})") from None
    return folder


# ``short``: the same steps on shorter experiments (8 s circles, a 5-speed sweep, 2 s ramps) —
# for tests of the pipeline, not for the figures (plateaus keep their 150 counts: the settling
# skip takes up to 60 of them)
SHORT_CIRCLE_S = 8.0
SHORT = ["experiments.friction_sweep.speeds=5", "experiments.presliding.ramp_s=2.0"]

FRICTION_TOPICS = (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_EVENTS)

PHASES = ("circle with sosm-friction", "circle with sosm", "open-loop replay",
          "sliding condition", "friction sweep", "pre-sliding ramps", "friction identification",
          "report")


def run_demo(out_dir: Path, *, echo: Callable[[str], None], short: bool = False
             ) -> dict[str, Any]:
    with progress.task("demo", len(PHASES), "phase") as bar:
        return _run(out_dir, echo, bar, short)


def _run(out_dir: Path, echo: Callable[[str], None], bar: progress.Task, short: bool
         ) -> dict[str, Any]:
    phases = iter(PHASES)
    phase_s: dict[str, float] = {}  # wall time of each phase, s
    current = [""]
    mark = [time.perf_counter()]

    def phase() -> None:
        """The previous phase is done, the next begins."""
        now = time.perf_counter()
        if current[0]:
            phase_s[current[0]] = now - mark[0]
            bar.advance()
        current[0], mark[0] = next(phases), now
        bar.describe(current[0])

    start = time.perf_counter()
    folder = _folder(out_dir)
    echo(f"vsctl demo: the paper's experiment on the built-in simulated rig → {folder}/")
    results: dict[str, Any] = {"folder": str(folder)}
    circles = {}
    for kind in ("sosm-friction", "sosm"):
        phase()
        path = folder / f"circle-{kind}.mcap"
        sim = simulate_to_file(load_config(overrides=[f"controller.kind={kind}"]), path,
                               duration_s=SHORT_CIRCLE_S if short else None)
        log = read_log(path)
        s = tracking_summary(log)
        rev = reversal_errors(log)
        circles[kind] = log
        results[kind] = {**s.as_dict(), "reversal_peak_px": rev.mean_peak_px}
        echo(f"  recorded the {sim.duration_s:g} s circle with {kind:<13} ({sim.wall_s:.1f} s): "
             f"RMS {s.rms_px:.2f} px, last 10 s {s.rms_last10_px:.2f} px, mean peak at velocity "
             f"reversals {rev.mean_peak_px:.2f} px, max |τ| {s.max_abs_tau[0]:.2f} / "
             f"{s.max_abs_tau[1]:.2f} N·m, {s.saturated_ticks} saturated ticks")
    th2, th1 = results["sosm-friction"], results["sosm"]
    echo("  friction compensation (Theorem 2 against Theorem 1): worst error of the last 10 s "
         f"{th2['max_last10_px']:.2f} vs {th1['max_last10_px']:.2f} px, mean peak at reversals "
         f"{th2['reversal_peak_px']:.2f} vs {th1['reversal_peak_px']:.2f} px, RMS of the last "
         f"10 s {th2['rms_last10_px']:.2f} vs {th1['rms_last10_px']:.2f} px")
    log = circles["sosm-friction"]
    phase()
    rep = open_loop(log, replay_config(log))
    results["replay"] = rep.as_dict()
    echo(f"  replayed it open loop ({rep.wall_s:.1f} s): max torque difference "
         f"{max(rep.tau_max_abs_error):.1e} N·m — "
         + ("reproduces the firmware" if rep.divergence is None else
            f"diverges at tick {rep.divergence.tick}"))
    phase()
    sl = check_sliding(log)
    results["sliding"] = sl.as_dict()
    echo(f"  checked the sliding condition: camera fitted to {sl.camera.residual_rms_px:.2f} px "
         f"(α {sl.camera.alpha:.1f} px/m, θ {sl.camera.theta:.4f} rad, latency "
         f"{1e3 * sl.camera.latency_s:.1f} ms); ε4 p99 {sl.eps4_p99[0]:.0f} / "
         f"{sl.eps4_p99[1]:.0f} px/s² against γs2 {sl.gamma_s2[0]:g} → "
         + ("holds" if sl.holds else f"does not hold (in the boundary layer "
                                      f"{100 * sl.sliding_fraction:.0f} % of the time)"))
    sweep = folder / "friction-sweep.mcap"
    pre = folder / "presliding.mcap"
    config = load_config(overrides=SHORT if short else [])
    phase()
    simulate_to_file(config, sweep, experiment="friction-sweep")
    phase()
    simulate_to_file(config, pre, experiment="presliding")
    phase()
    # what the identification and the report's friction pages read of them (the simulated
    # truth and the camera frames are most of a sweep's file)
    friction_logs = [read_log(path, topics=FRICTION_TOPICS) for path in (sweep, pre)]
    friction = identify(friction_logs)
    fragment = folder / "friction.toml"
    fragment.write_text(friction_fragment(friction, friction_logs[0], [str(sweep), str(pre)]),
                        "utf-8")
    results["friction"] = friction.as_dict()
    for j in friction.joints:
        p = j.params
        truth = config.friction
        i = j.joint - 1
        echo(f"  identified joint {j.joint} friction: Fc {_est(p['fc'], '.3f')} (true "
             f"{truth.fc[i]:g}), Fs {_est(p['fs'], '.3f')} ({truth.fs[i]:g}), vs "
             f"{_est(p['vs'], '.3f')} ({truth.vs[i]:g}), σ2 {_est(p['sigma2'], '.3f')} "
             f"({truth.sigma2[i]:g}), σ0 {_est(p['sigma0'], '.0f')} ({truth.sigma0[i]:g})")
    phase()
    pdf = folder / "report.pdf"
    # the report shows what was computed above (the replay's torque terms, the sliding check,
    # the friction) without computing it again
    made = make_report([circles["sosm-friction"], circles["sosm"]], pdf,
                       computed=Computed(sliding={log.path: sl}, terms={log.path: rep.terms},
                                         friction=friction, friction_logs=friction_logs))
    results["report"] = str(pdf)
    phase_s[current[0]] = time.perf_counter() - mark[0]
    bar.advance()
    results["phase_s"] = phase_s
    results["wall_s"] = time.perf_counter() - start
    echo(f"  wrote the comparison report: {pdf} ({len(made.pages)} pages)")
    echo(f"done in {time.perf_counter() - start:.0f} s. Open {pdf}; inspect a log with "
         f"vsctl info {folder}/circle-sosm.mcap")
    return results


def _est(e: Estimate, spec: str) -> str:
    """A friction estimate as the demo prints it: the value, its status unless identified."""
    if e.value is None:
        return e.status
    text = format(e.value, spec)
    side = f", {e.side}" if e.side else ""
    return text if e.status == "identified" else f"{text} [{e.status}{side}]"
