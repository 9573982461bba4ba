"""Sweep specifications (TOML, docs/sweep.md): a base configuration, parameter grids and random
ranges, the metrics to collect; expanded into cases, each a set of ``--set`` overrides.
"""

from __future__ import annotations

import hashlib
import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from vsctl.config.load import read_toml
from vsctl.config.plant import PlantSource, build_rig, read_plant_file, toml_value
from vsctl.config.schema import key_role
from vsctl.errors import ConfigError

METRICS = ("rms_px", "rms_last10_px", "max_last10_px", "max_px", "convergence_s",
           "saturated_fraction", "max_abs_tau_1", "max_abs_tau_2", "reversal_peak_px")
SWEEP_KEYS = {"base", "plant", "duration_s", "samples", "seed", "metrics"}


@dataclass(frozen=True)
class Case:
    case_id: str
    params: dict[str, Any]  # dotted key → value

    def overrides(self) -> list[str]:
        return [f"{k}={toml_value(v)}" for k, v in self.params.items()]


@dataclass(frozen=True)
class SweepSpec:
    path: Path
    base: Path | None
    duration_s: float | None
    metrics: tuple[str, ...]
    cases: tuple[Case, ...]
    swept: tuple[str, ...]
    plant: Path | None = None  # a plant file every case runs on (None: its configuration's)

    def plant_source(self) -> PlantSource:
        """Which plant the cases run on; ``modified``: the swept plant keys."""
        swept = tuple(k for k in self.swept if key_role(k) == "plant")
        if self.plant is None:
            return PlantSource("config", modified=swept)
        pf = read_plant_file(self.plant)
        return PlantSource("file", self.plant, pf.calibrated, pf.logs, swept)


def case_id(params: dict[str, Any]) -> str:
    """A stable identifier of a case: its parameters, hashed."""
    blob = orjson.dumps(params, option=orjson.OPT_SORT_KEYS | orjson.OPT_SERIALIZE_NUMPY)
    return hashlib.sha256(blob).hexdigest()[:12]


def _draw(rng: np.random.Generator, key: str, rule: Any) -> Any:
    one = isinstance(rule, dict) and len(rule) == 1
    kind, bounds = next(iter(rule.items())) if one else (None, None)
    if kind not in ("uniform", "integers") or not isinstance(bounds, list) or len(bounds) != 2:
        raise ConfigError(f"sweep random.{key}: expected {{uniform = [lo, hi]}} or "
                          "{integers = [lo, hi]}")
    lo, hi = bounds
    if isinstance(lo, list):  # per element: [[lo1, lo2], [hi1, hi2]]
        if not isinstance(hi, list) or len(lo) != len(hi):
            raise ConfigError(f"sweep random.{key}: lists of bounds must have equal lengths")
        return [_draw(rng, key, {kind: [a, b]}) for a, b in zip(lo, hi, strict=True)]
    if not all(isinstance(x, int | float) and not isinstance(x, bool) for x in (lo, hi)) or (
            lo > hi):
        raise ConfigError(f"sweep random.{key}: bounds must be numbers with lo ≤ hi")
    if kind == "integers":
        return int(rng.integers(int(lo), int(hi) + 1))
    return float(rng.uniform(lo, hi))


def load_spec(path: Path) -> SweepSpec:
    table = read_toml(path)
    unknown = set(table) - {"sweep", "grid", "random"}
    if unknown:
        raise ConfigError(f"sweep spec {path}: unknown table(s) {', '.join(sorted(unknown))} "
                          "(expected [sweep], [grid], [random])")
    sweep = table.get("sweep", {})
    bad = set(sweep) - SWEEP_KEYS
    if bad:
        raise ConfigError(f"sweep spec key sweep.{sorted(bad)[0]}: unknown key (known keys: "
                          f"{', '.join(sorted(SWEEP_KEYS))})")
    metrics = tuple(sweep.get("metrics", ["rms_px", "rms_last10_px", "max_last10_px",
                                          "saturated_fraction"]))
    for m in metrics:
        if m not in METRICS:
            raise ConfigError(f"sweep spec metric {m!r}: expected one of {', '.join(METRICS)}")
    base = (path.parent / str(sweep["base"])).resolve() if "base" in sweep else None
    grid = table.get("grid", {})
    rand = table.get("random", {})
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"sweep grid.{key}: an empty grid (expected a non-empty list of "
                              "values)")
    if not grid and not rand:
        raise ConfigError(f"sweep spec {path}: an empty grid: give [grid] values or [random] "
                          "ranges")
    samples = int(sweep.get("samples", 1 if not rand else 10))
    if samples < 1:
        raise ConfigError(f"sweep spec key sweep.samples: got {samples}, expected ≥ 1")
    rng = np.random.default_rng(int(sweep.get("seed", 0)))
    keys = list(grid)
    cases: list[Case] = []
    draws = [{k: _draw(rng, k, rule) for k, rule in rand.items()} for _ in range(samples)]
    for combo in itertools.product(*(grid[k] for k in keys)):
        for draw in draws:
            params = {**dict(zip(keys, combo, strict=True)), **draw}
            cases.append(Case(case_id(params), params))
    duration = sweep.get("duration_s")
    plant = (path.parent / str(sweep["plant"])).resolve() if "plant" in sweep else None
    spec = SweepSpec(path, base, float(duration) if duration is not None else None, metrics,
                     tuple(cases), (*keys, *rand), plant)
    # every key and value must make a valid configuration: check the first case now
    try:
        build_rig(None, [base] if base else [], spec.cases[0].overrides(), plant)
    except ConfigError as err:
        raise ConfigError(f"sweep spec {path}: {err}") from None
    return spec
