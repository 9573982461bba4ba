"""vsctl's Python API: the functions behind the commands, for notebooks and scripts.

Everything here is also reachable as ``vsctl.<name>`` (imported on first use, so
``import vsctl`` stays light). These names, their parameters and their results' documented
fields are the stable surface; the modules behind them may move. Errors are
:class:`vsctl.errors.VsctlError` subclasses with one-line messages: ``LogError`` for a log that
cannot be used, ``ConfigError`` for a configuration, ``AnalysisError`` for data an analysis
cannot use. docs/python-api.md shows each in use.

Conventions (as everywhere in vsctl): SI units and pixels; time on axis 0; joint order [1, 2],
image order [u, v]; log times in int nanoseconds, rig time ``t`` in float seconds.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from vsctl.analysis.friction.result import FrictionResult
    from vsctl.analysis.sliding import SlidingCheck
    from vsctl.calibration.calibrate import Calibration
    from vsctl.config.schema import RigConfig
    from vsctl.logio.trial import TrialLog
    from vsctl.replay import OpenLoopResult
    from vsctl.sim.trial import SimulationResult

__all__ = ["calibrate_rig", "check_sliding", "identify_friction", "load_config", "read_log",
           "replay_open_loop", "simulate"]

StrPath = str | PathLike[str]


def read_log(path: StrPath, topics: Iterable[str] | None = None) -> TrialLog:
    """Read a vsctl-log/1 file. ``topics`` (e.g. ``["/rig/encoder"]``) reads only those
    channels. The result's ``channel(topic)`` has each field as a numpy column
    (``log.channel("/rig/encoder")["q"]``, shape (n, 2)) and ``.frame()`` as a pandas table;
    ``config`` is the configuration the trial ran with, ``events()`` the rig's events and
    ``complete``/``damage`` say whether the whole file was intact."""
    from vsctl.logio.reader import read_log as _read

    return _read(Path(path), topics=None if topics is None else tuple(topics))


def load_config(files: Sequence[StrPath] = (), overrides: Iterable[str] = (),
                log: TrialLog | None = None) -> RigConfig:
    """A validated configuration: the shipped reference rig (or ``log``'s own configuration),
    each TOML file of ``files`` merged over it in order, then each override
    (``"controller.kd=[10, 1]"``, as ``--set`` takes them)."""
    from vsctl.config.load import load_config as _load

    base = None if log is None else log.rig_config_table
    return _load([Path(f) for f in files], list(overrides), base=base)


def simulate(output: StrPath, config: RigConfig | None = None, *,
             experiment: str = "visual-servo", duration_s: float | None = None,
             force: bool = False) -> SimulationResult:
    """Run a trial on the simulated rig and write it to ``output`` (atomically; an existing
    file needs ``force``). ``experiment`` is one of ``visual-servo``, ``friction-sweep``,
    ``presliding``, ``pd-hold``; ``duration_s`` defaults to the experiment's. For a visual
    servo, ``result.tracking()`` is the tracking summary."""
    from vsctl.sim.trial import simulate_to_file

    cfg = load_config() if config is None else config
    return simulate_to_file(cfg, Path(output), duration_s=duration_s, experiment=experiment,
                            force=force, speed=None)


def replay_open_loop(log: TrialLog, config: RigConfig | None = None, *,
           tolerance: float = 1e-6) -> OpenLoopResult:
    """Re-run the controller open loop on a logged visual-servo trial (its encoder angles and
    camera frames) with the log's configuration, or ``config``: the torques it computes, each
    torque term (``result.terms``) and the difference from the logged torques
    (``tau_max_abs_error``, ``tau_rms_error``; ``divergence`` names the first tick beyond
    ``tolerance`` N·m, None when every tick agrees)."""
    from vsctl.replay import open_loop, replay_config

    return open_loop(log, replay_config(log) if config is None else config,
                     tolerance=tolerance)


def identify_friction(logs: Sequence[TrialLog], *, fill_assumed: bool = False
                      ) -> FrictionResult:
    """LuGre parameters per joint from friction-sweep and pre-sliding logs. Each parameter is
    identified (with a standard error), a one-sided bound, or not determined; with
    ``fill_assumed`` the rest get assumed values, marked as such."""
    from vsctl.analysis.friction import identify

    return identify(list(logs), fill_assumed=fill_assumed)


def check_sliding(log: TrialLog) -> SlidingCheck:
    """The sliding condition of Theorems 1 and 2 on a logged visual-servo trial: the camera
    fitted from the log, sup |ε4| after reaching against the trial's γs2
    (``result.verdict.holds``)."""
    from vsctl.analysis.sliding import check_sliding as _check

    return _check(log)


def calibrate_rig(paths: Sequence[StrPath]) -> Calibration:
    """The plant identified from a lab's logs (a visual-servo trial, a friction sweep, the
    pre-sliding ramps): ``value("friction.fc")`` and the rest with their standard errors and
    statuses; ``text`` is the plant file (vsctl-plant/1) that ``-c`` takes."""
    from vsctl.calibration.calibrate import calibrate_rig as _calibrate

    return _calibrate([Path(p) for p in paths])
