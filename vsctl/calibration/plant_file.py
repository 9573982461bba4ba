"""The plant file ``vsctl calibrate-rig -o`` writes: a configuration fragment of plant tables
that ``-c`` takes as it is, and its provenance.

Format ``vsctl-plant/1``: only plant tables of the configuration schema — ``[robot]`` (m, l,
lc, inertia, with plane, gravity, torque, joint and speed limits kept from the logs'
configuration), ``[friction]``, ``[camera]`` (width and height from the logs), ``[sim]``
(cogging_nm, cogging_cycles, torque_noise_nm only) — plus one ``[calibration]`` table:
``format``, ``logs`` (file name and sha256 of each log used) and
``[calibration.values."table.key"]`` entries ``{value, se, status}`` (plus ``side`` for
bounds, ``unit`` and ``note``) per calibrated value. Keys the data leave open are left out of
the plant tables, so the configuration the file is merged over keeps its value; the
``[calibration]`` table says so. ``vsctl.config.load`` sets ``[calibration]`` aside.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from vsctl.calibration.values import CalValue
from vsctl.config.load import config_from_table, merge, parse_toml, without_metadata
from vsctl.config.plant import PLANT_FORMAT
from vsctl.config.plant import toml_value as _value
from vsctl.config.schema import PLANT_SIM_KEYS
from vsctl.config.schema import PLANT_TABLES as _TABLES
from vsctl.errors import AnalysisError, ConfigError

PLANT_TABLES = (*_TABLES, "sim")


@dataclass(frozen=True)
class LogRef:
    name: str
    sha256: str
    experiment: str


def plant_text(plant: Mapping[str, Mapping[str, Any]], logs: Sequence[LogRef],
               values: Sequence[CalValue], header: Sequence[str] = ()) -> str:
    """The plant file's TOML text (tables in :data:`PLANT_TABLES` order)."""
    unknown = set(plant) - set(PLANT_TABLES)
    if unknown:
        raise ValueError(f"not plant tables: {sorted(unknown)}")
    extra = set(plant.get("sim", {})) - set(PLANT_SIM_KEYS)
    if extra:
        raise ValueError(f"[sim] keys beyond the plant's: {sorted(extra)}")
    lines = [f"# {h}" for h in header]
    for name in PLANT_TABLES:
        table = plant.get(name)
        if not table:
            continue
        lines += ["", f"[{name}]"] + [f"{k} = {_value(v)}" for k, v in table.items()]
    lines += ["", "[calibration]", f"format = {_value(PLANT_FORMAT)}",
              "logs = [" + ", ".join(f"{{ name = {_value(r.name)}, sha256 = {_value(r.sha256)}"
                                     f", experiment = {_value(r.experiment)} }}"
                                     for r in logs) + "]"]
    for v in values:
        lines += ["", f"[calibration.values.{_value(v.key)}]"]
        lines += [f"value = {_value(v.value)}", f"se = {_value(v.se)}",
                  f"status = {_value(v.status)}"]
        lines += [f"side = {_value(v.side)}"] if v.side else []
        lines += [f"unit = {_value(v.unit)}"] if v.unit else []
        lines += [f"note = {_value(v.note)}"] if v.note else []
    return "\n".join(lines) + "\n"


def check_plant(text: str, base: Mapping[str, Any]) -> None:
    """The text parses, is ``vsctl-plant/1``, and merged over ``base`` (the logs'
    configuration) is a valid configuration; AnalysisError otherwise (a bug, not bad input)."""
    try:
        table = parse_toml(text, "the plant file")
        if table.get("calibration", {}).get("format") != PLANT_FORMAT:
            raise AnalysisError("the plant file lacks its format line")
        config_from_table(merge(base, without_metadata(table)))
    except ConfigError as err:
        raise AnalysisError(f"the calibrated plant is not a valid configuration ({err})") from None
