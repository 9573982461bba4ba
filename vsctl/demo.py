"""The demo: the main job end to end on the built-in simulated rig, into a new folder
``<out>/demo-<time>/`` marked :data:`INCOMPLETE` until the demo ends and removed when it is
stopped or fails (its steps: :data:`PHASES`; docs/cli.md, "vsctl demo" and "A second core";
docs/twin.md, "The demo's twin"). With a free core (:func:`friction_beside`) the
friction branch runs in a forked process (:class:`vsctl.processes.Forked`) beside the circles,
and the twin's phases beside the report; this process alone prints, in the one-process run's
order.
"""

from __future__ import annotations

import datetime as dt
import resource
import shutil
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vsctl import progress
from vsctl.errors import AnalysisError, VsctlError
from vsctl.logio import schemas as S
from vsctl.outputs import atomic_output
from vsctl.processes import Forked

if TYPE_CHECKING:
    from vsctl.analysis.friction import Estimate, FrictionResult
    from vsctl.calibration.calibrate import Calibration
    from vsctl.calibration.twin_gate import LogVerdict
    from vsctl.config.schema import RigConfig
    from vsctl.logio.reader import TrialLog
    from vsctl.report import Computed

Send = Callable[[tuple[Any, ...]], None]  # tells the process that shows the bar a phase's news


def _folder(out_dir: Path) -> Path:
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    folder = out_dir / f"demo-{stamp}"
    n = 1
    while folder.exists():
        n += 1
        folder = out_dir / f"demo-{stamp}-{n}"
    try:
        folder.mkdir(parents=True)
        (folder / INCOMPLETE).write_text(INCOMPLETE_TEXT, "utf-8")
    except OSError as err:
        raise VsctlError(f"{folder}: cannot create the demo folder ({err.strerror})") from None
    return folder


INCOMPLETE = "INCOMPLETE"
INCOMPLETE_TEXT = ("This demo did not finish: its process was killed before the end. What is "
                   "here is partial and was all simulated; remove the folder and run the demo "
                   "again.\n")

JOBS_ENV = "VSCTL_DEMO_JOBS"  # 1: one process; 2: the friction branch beside; unset: the load


def friction_beside() -> bool:
    """Whether the friction branch runs in a second process: ``VSCTL_DEMO_JOBS`` if set (1 or
    2), else when a core is free (:func:`vsctl.processes.worth_forking`)."""
    from vsctl.processes import worth_forking

    return worth_forking(JOBS_ENV, "the demo in one process",
                    "the friction experiments in a second one, whatever the load")


# ``short``: the same steps on shorter experiments (8 s circles, a 5-speed sweep, 2 s ramps) —
# for tests of the pipeline, not for the figures (plateaus keep their 150 counts: the settling
# skip takes up to 60 of them)
SHORT_CIRCLE_S = 8.0
SHORT = ["experiments.friction_sweep.speeds=5", "experiments.presliding.ramp_s=2.0"]

FRICTION_TOPICS = (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_EVENTS)
# the friction branch's experiments, in its order: phase → (experiment, file)
FRICTION_LOGS = {"friction sweep": ("friction-sweep", "friction-sweep.mcap"),
                 "pre-sliding ramps": ("presliding", "presliding.mcap")}

PHASES = ("circle with sosm-friction", "circle with sosm", "open-loop replay",
          "sliding condition", "friction sweep", "pre-sliding ramps", "friction identification",
          "rig calibration", "bristle sines", "calibration with σ1", "twin validation",
          "report")

# the drawn plant's seed unless --seed says otherwise (the README's figures): one whose
# identified friction, with the nominal σ1 the experiments cannot identify, is passive, so that
# friction.toml is written (on many drawn plants it is not, and the demo says so)
DEFAULT_SEED = 28
# the nominal plant's runs of the twin (the gate's least: its floor is not shown); the calibrated
# plant's are validate-twin's default, so that the demo's verdict is the command's
NOMINAL_SEEDS = 2


@dataclass(frozen=True)
class Lab:
    """The demo's simulated rig: the plant drawn with ``seed`` (a configuration fragment,
    :func:`vsctl.calibration.draw.draw_plant`) under the nominal configuration's firmware."""

    seed: int
    drawn: dict[str, Any]

    @classmethod
    def draw(cls, seed: int) -> Lab:
        import numpy as np

        from vsctl.calibration.draw import draw_plant

        return cls(seed, draw_plant(np.random.default_rng(seed)))

    def rig(self, overrides: list[str]) -> tuple[RigConfig, RigConfig]:
        """(firmware, plant): the nominal configuration with ``overrides``, and the same with
        the drawn plant over it."""
        from vsctl.config.load import config_from_table, config_to_table, load_config, merge

        firmware = load_config(overrides=overrides)
        return firmware, config_from_table(merge(config_to_table(firmware), self.drawn))

    def record(self) -> dict[str, Any]:
        """What a log's ``experiment_params.plant`` says of it (the values are in its truth
        record only)."""
        return {"source": "drawn", "seed": self.seed,
                "drawn_by": "vsctl.calibration.draw.draw_plant"}

    def describe(self) -> str:
        cam, r = self.drawn["camera"], self.drawn["robot"]
        return (f"the simulated rig: a plant drawn with seed {self.seed} (α {cam['alpha']:.0f} "
                f"px/m, θ {cam['theta']:.3f} rad, latency {1e3 * cam['latency_s']:.0f} ms, "
                f"l {r['l'][0]:.3f} / {r['l'][1]:.3f} m, ...), unlike the nominal "
                "configuration its firmware runs from and every log carries; the calibration "
                "does not see it")


class _Phases:
    """The demo's bar: the phases running now (one per branch) beside it, each phase's wall
    time as the process that ran it measured it."""

    def __init__(self, bar: progress.Task) -> None:
        self.bar = bar
        self.running: dict[str, float] = {}  # phase → its start, s
        self.seconds: dict[str, float] = {}

    def on_event(self, event: tuple[Any, ...]) -> None:
        """("begin", phase) or ("end", phase, seconds), from either branch."""
        if event[0] == "begin":
            self.running[event[1]] = time.perf_counter()
        else:
            self.running.pop(event[1], None)
            self.seconds[event[1]] = event[2]
            self.bar.advance()
        self.bar.describe(" · ".join(self.running))

    @contextmanager
    def phase(self, name: str, send: Send | None = None) -> Iterator[None]:
        """One phase of this process (``send``: told to the process that shows the bar)."""
        report = send or self.on_event
        report(("begin", name))
        start = time.perf_counter()
        yield
        report(("end", name, time.perf_counter() - start))


@dataclass(frozen=True)
class FrictionBranch:
    """What the friction branch hands back: the identification, the logs it was made from
    (as read), the lines it prints."""

    result: FrictionResult
    logs: list[TrialLog]
    lines: list[str]
    cpu_s: float  # CPU time of the branch's work (of its process when it has one), s


def run_demo(out_dir: Path, *, echo: Callable[[str], None], short: bool = False,
             warn: Callable[[str], None] | None = None, vsctl: str = "vsctl",
             seed: int = DEFAULT_SEED) -> dict[str, Any]:
    """The demo (see the module's docstring); ``echo`` prints its lines, ``warn`` the one that
    says its folder was removed when it is stopped or fails, ``vsctl``: the command as the
    user runs it, for the closing hint; ``seed``: the simulated rig's plant's."""
    beside = friction_beside()
    lab = Lab.draw(seed)
    folder = _folder(out_dir)
    try:
        with progress.task("demo", len(PHASES), "phase") as bar:
            results = _run(folder, echo, _Phases(bar), short, beside, vsctl, lab)
    except BaseException:
        # every process that wrote into it has ended (the branch and the drawing processes
        # are stopped and waited for on the way out of _run)
        shutil.rmtree(folder, ignore_errors=True)
        if warn is not None:
            warn(f"vsctl demo: stopped before the end; removed its folder {folder}/ (all "
                 "simulated: run the demo again)")
        raise
    (folder / INCOMPLETE).unlink()
    return results


def _run(folder: Path, echo: Callable[[str], None], phases: _Phases, short: bool,
         beside: bool, vsctl: str, lab: Lab) -> dict[str, Any]:
    start = time.perf_counter()
    echo(f"vsctl demo: the paper's experiment on the built-in simulated rig → {folder}/")
    echo(f"  {lab.describe()}")
    _shared_start()
    branch = twin_branch = None
    if beside:
        # it hands back the identification and its lines; the logs, cheaper read again here
        branch = Forked("friction branch", lambda channel: replace(
            _friction_branch(folder, short, phases, channel.send, lab), logs=[],
            cpu_s=time.process_time()))  # the whole process's (a forked one starts at 0)
    try:
        results: dict[str, Any] = {"folder": str(folder), "parallel": branch is not None,
                                   "plant": lab.record()}
        logs, computed = _servo_branch(folder, short, echo, phases, results, branch, lab)
        from vsctl.report.drawer import drawing_process

        # started while the friction branch runs: it imports matplotlib meanwhile
        with drawing_process() as drawer:
            if branch is None:
                friction = _friction_branch(folder, short, phases, None, lab)
            else:
                friction = _meanwhile(branch, folder, phases)
            for line in friction.lines:
                echo(line)
            results["friction"] = friction.result.as_dict()
            # the twin (two calibrations, the bristle sines between, the validation) needs
            # nothing of the report nor the report of it: beside it when a core is free
            if branch is None:
                twin = _twin(folder, logs[1], phases, None, lab, short)
            else:
                twin_branch = Forked("twin branch", lambda channel: replace(
                    _twin(folder, logs[1], phases, channel.send, lab, short),
                    cpu_s=time.process_time()))  # the whole (forked) process's
            with phases.phase("report"):
                pdf, pages = _report(folder, logs, replace(
                    computed, friction=friction.result, friction_logs=friction.logs), drawer)
            if twin_branch is not None:
                twin = twin_branch.result(phases.on_event)
            for line in twin.lines:
                echo(line)
            results["twin"] = twin.result
    finally:
        for forked in (branch, twin_branch):
            if forked is not None:
                forked.stop()
    results["report"] = str(pdf)
    results["phase_s"] = {name: phases.seconds[name] for name in PHASES}
    results["cpu_s"] = _cpu(beside, friction, twin)
    results["wall_s"] = time.perf_counter() - start
    echo(f"  wrote the comparison report: {pdf} ({pages} pages)")
    echo(f"done in {time.perf_counter() - start:.0f} s. Open {pdf}; inspect a log with "
         f"{vsctl} info {folder}/circle-sosm.mcap")
    return results


def _cpu(beside: bool, friction: FrictionBranch, twin: TwinBranch) -> dict[str, float]:
    """CPU time, s: of this process, of the friction branch and of the twin's phases (each its
    process's when ``beside``, or its work's in this one) and of the processes that drew the
    report (0 when it was drawn here)."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)  # the ones ended and waited for
    others = children.ru_utime + children.ru_stime
    if beside:
        others -= friction.cpu_s + twin.cpu_s
    return {"this process": me.ru_utime + me.ru_stime, "friction branch": friction.cpu_s,
            "twin": twin.cpu_s, "drawing processes": max(0.0, others)}


def _shared_start() -> None:
    """Before the fork, so that each is paid once, not once per process: the modules both
    branches use and the friction branch's own (the drawing process unpickles the
    identification's classes), and numba's first compiled call (its typing registries)."""
    import vsctl.analysis.friction
    import vsctl.logio.reader
    import vsctl.sim.trial  # noqa: F401
    from vsctl.config.load import load_config
    from vsctl.config.params import lugre_params_from_config
    from vsctl.models.lugre import stribeck_g

    stribeck_g(lugre_params_from_config(load_config().friction)[0], 0.0)


def _servo_branch(folder: Path, short: bool, echo: Callable[[str], None], phases: _Phases,
                  results: dict[str, Any], branch: Forked | None, lab: Lab
                  ) -> tuple[list[TrialLog], Computed]:
    """Both circles recorded and summarised, each replayed open loop and its sliding condition
    checked (the first one's figures printed; the second's are the report's): the logs, and
    the checks and the replays' torque terms as the report takes them."""
    import vsctl.replay as replay
    from vsctl.analysis.sliding import check_sliding
    from vsctl.analysis.tracking import reversal_errors
    from vsctl.report import Computed
    from vsctl.sim.trial import SIM_TOPICS, simulate_to_file

    def news() -> None:  # what the friction branch did meanwhile (its error raised here)
        if branch is not None:
            for event in branch.events():
                phases.on_event(event)

    watching = _Watching(progress.current(), news)
    logs = []
    for kind in ("sosm-friction", "sosm"):
        news()
        with phases.phase(f"circle with {kind}"), progress.reporting(watching):
            path = folder / f"circle-{kind}.mcap"
            config, plant = lab.rig([f"controller.kind={kind}"])
            sim = simulate_to_file(plant, path, duration_s=SHORT_CIRCLE_S if short else None,
                                   keep=SIM_TOPICS, firmware=config,
                                   plant_record=lab.record())
            log = sim.log  # the trial as written, kept in memory: not read back
            s = sim.tracking()
            assert log is not None and s is not None
            rev = reversal_errors(log)
            window = _window(log, sim.duration_s - config.trajectory.pd_init_s)
        logs.append(log)
        results[kind] = {**s.as_dict(), "reversal_peak_px": rev.mean_peak_px,
                         "window": asdict(window)}
        echo(f"  recorded the {sim.duration_s:g} s circle with {kind:<13} (simulated in "
             f"{sim.wall_s:.1f} s): RMS {s.rms_px:.2f} px over the tracking, "
             f"{window.rms_px:.2f} px over the {window.label}, mean peak at velocity reversals "
             f"{rev.mean_peak_px:.2f} px, max |τ| {s.max_abs_tau[0]:.2f} / "
             f"{s.max_abs_tau[1]:.2f} N·m, {progress.count(s.saturated_ticks, 'saturated tick')}")
    th2, th1 = results["sosm-friction"], results["sosm"]
    w2, w1 = th2["window"], th1["window"]
    echo(f"  friction compensation (Theorem 2 against Theorem 1), {w2['label']}: RMS "
         f"{w2['rms_px']:.2f} vs {w1['rms_px']:.2f} px ({_change(w2['rms_px'], w1['rms_px'])}),"
         f" worst {w2['max_px']:.2f} vs {w1['max_px']:.2f} px; mean peak at velocity "
         f"reversals {th2['reversal_peak_px']:.2f} vs {th1['reversal_peak_px']:.2f} px "
         f"({_change(th2['reversal_peak_px'], th1['reversal_peak_px'])})")
    news()
    # the second circle's replay and sliding check are the report's (it shows them and does
    # not compute them again): computed here, while the friction branch runs
    with phases.phase("open-loop replay"), progress.reporting(watching):
        replays = [replay.open_loop(one, replay.replay_config(one)) for one in logs]
    rep = replays[0]
    results["replay"] = rep.as_dict()
    echo(f"  replayed it open loop in {rep.wall_s:.1f} s: max torque difference "
         f"{max(rep.tau_max_abs_error):.1e} N·m — "
         + ("reproduces the firmware" if rep.divergence is None else
            f"diverges at tick {rep.divergence.tick}"))
    news()
    with phases.phase("sliding condition"), progress.reporting(watching):
        checks = [check_sliding(one) for one in logs]
    sl = checks[0]
    results["sliding"] = sl.as_dict()
    echo(f"  checked the sliding condition: camera fitted to {sl.camera.residual_rms_px:.2f} px "
         f"(α {sl.camera.alpha:.1f} px/m, θ {sl.camera.theta:.4f} rad, latency "
         f"{1e3 * sl.camera.latency_s:.1f} ms); {verdict_line(sl.verdict)}")
    news()
    return logs, Computed(sliding={one.path: c for one, c in zip(logs, checks, strict=True)},
                          terms={one.path: r.terms for one, r in zip(logs, replays, strict=True)})


@dataclass(frozen=True)
class _Window:
    """The pixel error over the end of a circle: the last 10 s, or on a circle too short for
    that (``--short``) the second half of its tracking, so that the transient after the PD
    initialisation — the same for both controllers — is left out."""

    seconds: float
    label: str
    rms_px: float
    max_px: float


WINDOW_S = 10.0


def _window(log: TrialLog, tracking_s: float) -> _Window:
    import numpy as np

    from vsctl.analysis.tracking import pixel_errors

    pe = pixel_errors(log)
    if tracking_s >= 2 * WINDOW_S:
        seconds, label = WINDOW_S, f"last {WINDOW_S:g} s"
    else:
        seconds = tracking_s / 2
        label = f"last {seconds:g} s (the second half of the tracking)"
    n = pe.norm[pe.t >= pe.t[-1] - seconds]
    return _Window(seconds, label, float(np.sqrt(np.mean(n**2))), float(n.max()))


def _change(ours: float, theirs: float) -> str:
    """How ``ours`` (sosm-friction's) compares with ``theirs`` (sosm's), in words."""
    if abs(ours - theirs) < 0.005:
        return "the same"
    return (f"{100 * abs(ours - theirs) / theirs:.0f} % "
            f"{'lower' if ours < theirs else 'higher'} with the compensation")


def verdict_line(v: Any) -> str:
    """The sliding condition's verdict (a :class:`vsctl.analysis.sliding.Verdict`) in one
    line that says what it means."""
    per_joint = ", ".join(
        f"{sup:.0f} {'<' if sup < g else '≥'} {g:g} (joint {j})"
        for j, (sup, g) in enumerate(zip(v.eps4_sup, v.gamma_s2, strict=True), start=1))
    layer = f"in the boundary layer {100 * v.sliding_fraction:.0f} % of the time"
    if v.holds:
        return (f"holds: sup |ε4| < γs2 after reaching, {per_joint} px/s², {layer}: the "
                "sliding variable stays on its surface (docs/sliding.md)")
    return (f"does not hold: sup |ε4| ≥ γs2 after reaching, {per_joint} px/s², {layer} — as "
            "expected for the reference rig's gains: no γs2 within its torque limits holds "
            "there; see docs/sliding.md")


def _friction_branch(folder: Path, short: bool, phases: _Phases, send: Send | None, lab: Lab
                     ) -> FrictionBranch:
    """The friction sweep and the pre-sliding ramps recorded and identified, the ``[friction]``
    fragment written; ``send``: this runs in a process of its own and tells the demo's
    process its phases."""
    from vsctl.sim.trial import simulate_to_file

    cpu = time.process_time()
    # designed from the nominal configuration (the firmware's), run on the drawn plant
    config, plant = lab.rig(SHORT if short else [])
    logs = []
    for phase, (experiment, name) in FRICTION_LOGS.items():
        with phases.phase(phase, send):
            # kept: what the identification and the report's friction pages read of them
            # (the simulated truth and the camera frames are most of a sweep's file)
            log = simulate_to_file(plant, folder / name, experiment=experiment,
                                   keep=FRICTION_TOPICS, firmware=config,
                                   plant_record=lab.record()).log
        assert log is not None  # kept in memory: not read back
        logs.append(log)
    with phases.phase("friction identification", send):
        from vsctl.analysis.friction import friction_fragment, identify

        friction = identify(logs)
        sources = [str(folder / name) for _, name in FRICTION_LOGS.values()]
        unwritten = []
        try:
            text = friction_fragment(friction, logs[0], sources)
        except AnalysisError as err:
            # a rig unlike its nominal configuration: the identified values with the
            # configured ones where the data leave a value open can be a non-passive set
            # (identify-friction refuses it too); any other reason is raised again here
            friction_fragment(friction, logs[0], sources, allow_nonpassive=True)
            unwritten.append(f"  friction.toml not written: {err} (plant.toml, below, "
                             "holds the calibrated friction)")
        else:
            with atomic_output(folder / "friction.toml", False) as tmp:
                tmp.write_text(text, "utf-8")
    lines = []
    for j in friction.joints:
        p = j.params
        truth = plant.friction  # the drawn plant's: the demo knows it, the fit does not
        i = j.joint - 1
        lines.append(f"  identified joint {j.joint} friction: Fc {_est(p['fc'], '.3f')} (true "
                     f"{truth.fc[i]:.3f}), Fs {_est(p['fs'], '.3f')} ({truth.fs[i]:.3f}), vs "
                     f"{_est(p['vs'], '.3f')} ({truth.vs[i]:.3f}), σ2 "
                     f"{_est(p['sigma2'], '.3f')} ({truth.sigma2[i]:.3f}), σ0 "
                     f"{_est(p['sigma0'], '.0f')} ({truth.sigma0[i]:.0f})")
    return FrictionBranch(friction, logs, lines + unwritten, time.process_time() - cpu)


TRAINING = ("circle-sosm-friction.mcap", "friction-sweep.mcap", "presliding.mcap")
BRISTLE = "bristle.mcap"
FIRST_PLANT = "plant-first.toml"  # the calibration before the bristle sines: their design


@dataclass(frozen=True)
class TwinBranch:
    """What the twin's phases hand back: the figures (``results["twin"]``), the lines they
    print, and the CPU time of their work (of its process when it has one), s."""

    result: dict[str, Any]
    lines: list[str]
    cpu_s: float


def _twin(folder: Path, validation: TrialLog, phases: _Phases, send: Send | None, lab: Lab,
          short: bool) -> TwinBranch:
    """The twin: calibrated from the first circle, the sweep and the ramps (their files, as
    ``vsctl calibrate-rig`` reads them) into ``plant-first.toml``; the bristle experiment
    recorded with that plant file as its ``-c`` (designed from the calibrated arm and
    friction, as a lab would: docs/twin.md) and the calibration made again with it, σ1 from
    its sines, written to ``plant.toml``; validated on the second circle, which the
    calibration did not see: its closed-loop replay on the log's nominal plant and on the
    calibrated one, against the noise floor."""
    from vsctl.calibration.calibrate import calibrate_rig
    from vsctl.calibration.twin_gate import gate_log
    from vsctl.config.load import load_config
    from vsctl.sim.trial import simulate_to_file

    cpu = time.process_time()
    lines: list[str] = []
    training = [folder / name for name in TRAINING]
    first_file, plant_file = folder / FIRST_PLANT, folder / "plant.toml"
    with phases.phase("rig calibration", send):
        first = calibrate_rig(training)
        with atomic_output(first_file, False) as tmp:
            tmp.write_text(first.text, "utf-8")
    with phases.phase("bristle sines", send):
        designed = load_config([first_file], SHORT if short else [])
        _, plant = lab.rig(SHORT if short else [])
        simulate_to_file(plant, folder / BRISTLE, experiment="bristle", firmware=designed,
                         rig_toml=first.text, plant_record=lab.record())
    with phases.phase("calibration with σ1", send):
        cal = calibrate_rig([*training, folder / BRISTLE])
        with atomic_output(plant_file, False) as tmp:
            tmp.write_text(cal.text, "utf-8")
    statuses = [s for v in cal.values for s in v.status]
    tally = ", ".join(f"{statuses.count(status)} {status}" for status in (
        "identified", "bound", "assumed", "not determined"))
    lines.append(f"  calibrated the rig's twin from {', '.join(TRAINING)} in "
                 f"{first.wall_s:.1f} s → {first_file}; recorded the bristle sines designed "
                 f"from it and calibrated again with {BRISTLE} in {cal.wall_s:.1f} s (values: "
                 f"{tally}; its [calibration] table says which) → {plant_file}")
    lines.append(f"  σ1 from the bristle sines, joint 1 / 2: {_sigma1(cal, plant)}")
    with phases.phase("twin validation", send):
        nominal, nominal_plant = gate_log(validation, None, seeds=NOMINAL_SEEDS)
        calibrated, calibrated_plant = gate_log(validation, plant_file)
    before = nominal.channel("joint_angle").gap_last.rms
    after = calibrated.channel("joint_angle")
    floor = after.floor_last.rms
    end_s = calibrated.ticks / validation.config.rates.control_hz
    window = (f"the servo phase ({end_s - calibrated.servo_from_s:g} s)"
              if calibrated.last_from_s <= calibrated.servo_from_s
              else f"the last {end_s - calibrated.last_from_s:g} s")
    lines.append(f"  validated the twin on {validation.path.name} (not used by the calibration), "
                 f"joint-angle gap RMS over {window}, joint 1 / 2: nominal plant "
                 f"{_mrad(before)}, calibrated plant {_mrad(after.gap_last.rms)}, noise floor "
                 f"{_mrad(floor)} mrad — {_verdict(calibrated)}")
    result = {"plant_file": str(plant_file), "trained_on": [*TRAINING, BRISTLE],
              "first_plant_file": str(first_file), "bristle_designed_from": FIRST_PLANT,
              "validated_on": validation.path.name, "window": window,
              "joint_angle_gap_rms_rad": {"nominal": list(before),
                                          "calibrated": list(after.gap_last.rms),
                                          "noise_floor": list(floor)},
              "predicts": calibrated.predicts,
              "predictions": {"nominal": {"plant": nominal_plant.as_dict(),
                                          "gate": nominal.as_dict()},
                              "calibrated": {"plant": calibrated_plant.as_dict(),
                                             "gate": calibrated.as_dict()}},
              "calibration": cal.as_dict(), "first_calibration": first.as_dict()}
    return TwinBranch(result, lines, time.process_time() - cpu)


def _sigma1(cal: Calibration, plant: RigConfig) -> str:
    """The calibration's σ1 per joint: the value ± its standard error and the drawn plant's
    (the demo knows it, the calibration does not), or its status and why."""
    out = []
    for fit in cal.friction.joints:
        e = fit.params["sigma1"]
        true = f"(true {plant.friction.sigma1[fit.joint - 1]:.3f})"
        if e.status == "identified" and e.value is not None and e.stderr is not None:
            out.append(f"{e.value:.3f} ± {e.stderr:.3f} N·m·s/rad {true}")
        else:
            out.append(f"{e.status} {true}: {e.note}")
    return " / ".join(out)


def _mrad(rms: tuple[float, ...]) -> str:
    return " / ".join(f"{1e3 * x:.2f}" for x in rms)


def _verdict(v: LogVerdict) -> str:
    """The replay gate's verdict on the calibrated twin, in words."""
    from vsctl.calibration.twin_gate import FACTOR

    if v.predicts:
        return (f"the twin predicts the circle (every gap within {FACTOR:g}× its noise floor: "
                "validate-twin's verdict)")
    return f"the twin does not predict the circle (validate-twin's verdict): {v.reasons[0]}"


def _meanwhile(branch: Forked, folder: Path, phases: _Phases) -> FrictionBranch:
    """The friction branch's result, with the logs it wrote as this process reads them, each
    once it is written (while the branch identifies): what the report's friction pages use."""
    from vsctl.logio.reader import read_log

    unread = {phase: folder / name for phase, (_, name) in FRICTION_LOGS.items()}
    logs: dict[str, TrialLog] = {}
    while unread:
        for name in [n for n in unread if n in phases.seconds or branch.done]:  # written
            logs[name] = read_log(unread.pop(name), topics=FRICTION_TOPICS)
        if unread:
            for event in branch.events(wait=True):
                phases.on_event(event)
    got: FrictionBranch = branch.result(phases.on_event)
    return replace(got, logs=[logs[phase] for phase in FRICTION_LOGS])


def _report(folder: Path, logs: list[TrialLog], computed: Computed, drawer: Any
            ) -> tuple[Path, int]:
    """The comparison report: it shows what was computed above (the replays' torque terms,
    the sliding checks, the friction) without computing it again."""
    from vsctl.report import make_report

    pdf = folder / "report.pdf"
    return pdf, len(make_report(logs, pdf, drawer=drawer, computed=computed).pages)


class _Watching:
    """This process's progress reporter, and each task it starts (``outer``: the task's
    handle), reading the friction branch's news at every step (a poll of its pipe), so that
    the bar names what both branches do now."""

    def __init__(self, outer: Any, news: Callable[[], None]) -> None:
        self.outer, self.news = outer, news

    def start(self, label: str, total: float | None, unit: str) -> Any:
        return _Watching(self.outer.start(label, total, unit), self.news)

    def advance(self, n: float = 1) -> None:
        self.outer.advance(n)
        self.news()

    def __getattr__(self, name: str) -> Any:  # describe, set_total, close: the handle's
        return getattr(self.outer, name)


def _est(e: Estimate, spec: str) -> str:
    """A friction estimate as the demo prints it: the value, its status unless identified."""
    if e.value is None:
        return e.status
    text = format(e.value, spec)
    side = f", {e.side}" if e.side else ""
    return text if e.status == "identified" else f"{text} [{e.status}{side}]"
