"""The plant apart from the firmware: plant files, and the two configurations of a trial run on
another plant than the one its configuration describes (docs/configuration.md, "Plant and
firmware").

A trial re-run on a plant file keeps everything the firmware knows from its configuration (the
log's, with the user's ``-c`` files and ``--set`` overrides) and takes the plant — the arm,
friction, camera and drive disturbances of :func:`vsctl.config.schema.plant_keys` — from the
file. The firmware is built from :attr:`Rig.firmware`, the simulator from :attr:`Rig.plant`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from vsctl.config.load import (
    MISSING,
    config_from_table,
    config_to_table,
    get_key,
    load_config,
    read_toml,
)
from vsctl.config.schema import (
    PLANT_SIM_KEYS,
    PLANT_TABLES,
    RigConfig,
    key_role,
    plant_keys,
)
from vsctl.errors import ConfigError

PLANT_FORMAT = "vsctl-plant/1"
CALIBRATION_TABLE = "calibration"
_ALLOWED = f"[{'], ['.join(PLANT_TABLES)}], [sim] ({', '.join(PLANT_SIM_KEYS)}) and " \
           f"[{CALIBRATION_TABLE}]"


@dataclass(frozen=True)
class PlantFile:
    """A plant file read and checked: ``plant`` holds every plant key (tables ``robot``,
    ``friction``, ``camera`` and the plant keys of ``sim``); ``calibration`` the file's
    ``[calibration]`` record, if it has one (metadata the simulator never reads)."""

    path: Path
    plant: dict[str, Any]
    calibration: dict[str, Any] | None

    @property
    def calibrated(self) -> bool:
        return self.calibration is not None

    @property
    def logs(self) -> tuple[str, ...]:
        """The logs it was calibrated from (their file names)."""
        logs = self.calibration.get("logs", []) if self.calibration else []
        if not isinstance(logs, list):
            return ()
        return tuple(str(x.get("name", "?")) if isinstance(x, dict) else str(x) for x in logs)

    @property
    def missing(self) -> tuple[str, ...]:
        """The plant keys the file leaves out (a calibration that did not determine them)."""
        return tuple(key for key in plant_keys() if get_key(self.plant, key) is MISSING)


def read_plant_file(path: Path) -> PlantFile:
    """Read a plant file; anything but plant keys and a ``[calibration]`` record is refused
    with one :class:`ConfigError` line. Keys it leaves out are :attr:`PlantFile.missing`."""
    table = read_toml(path)
    what = f"plant file {path}"
    for name, value in table.items():
        if name == CALIBRATION_TABLE or name in PLANT_TABLES or name == "sim":
            if not isinstance(value, dict):
                raise ConfigError(f"{what}: {name} is not a table")
            continue
        side = key_role(name)
        kind = "a firmware table" if side == "firmware" else f"a {side} table"
        raise ConfigError(f"{what}: holds [{name}], {kind}; a plant file holds only {_ALLOWED}")
    for name in table.get("sim", {}):
        if name not in PLANT_SIM_KEYS:
            raise ConfigError(f"{what}: holds sim.{name}, a {key_role('sim.' + name)} key; a "
                              f"plant file holds only {_ALLOWED}")
    calibration = table.get(CALIBRATION_TABLE)
    if calibration is not None and calibration.get("format") != PLANT_FORMAT:
        raise ConfigError(f"{what}: [{CALIBRATION_TABLE}] format is "
                          f"{calibration.get('format')!r}, expected {PLANT_FORMAT!r}")
    plant = {name: table[name] for name in (*PLANT_TABLES, "sim") if name in table}
    return PlantFile(path, plant, calibration)


@dataclass(frozen=True)
class PlantSource:
    """Which plant a prediction ran on: a plant file (``calibrated`` when it carries a
    vsctl-plant/1 record), the log's nominal plant (its ``rig_config``) or the configuration's
    (no log); ``modified`` lists the plant keys ``-c`` files or ``--set`` changed on top,
    ``nominal`` the plant keys a plant file leaves out (they keep the nominal value)."""

    kind: Literal["file", "log", "config"]
    path: Path | None = None
    calibrated: bool = False
    logs: tuple[str, ...] = ()
    modified: tuple[str, ...] = ()
    fitted: tuple[str, ...] = ()  # plant keys fitted from the log (check-sliding's camera)
    nominal: tuple[str, ...] = ()  # plant keys the plant file leaves out: nominal values

    def describe(self) -> str:
        """One line: ``plant: ...``."""
        if self.kind == "file":
            what = (f"calibrated plant {self.path}" if self.calibrated
                    else f"plant file {self.path} (no calibration record)")
            if self.logs:
                what += f", calibrated from {len(self.logs)} log{'s' * (len(self.logs) != 1)}"
        elif self.kind == "log":
            what = "the log's nominal plant (its rig_config), not calibrated"
        else:
            what = "the configuration's nominal plant, not calibrated"
        if self.nominal:
            what += f"; not in the file, nominal: {', '.join(self.nominal)}"
        if self.fitted:
            what += f"; fitted from the log: {', '.join(self.fitted)}"
        if self.modified:
            what += f"; changed on top: {', '.join(self.modified)}"
        return f"plant: {what}"

    def as_dict(self) -> dict[str, Any]:
        return {"source": self.kind, "file": None if self.path is None else str(self.path),
                "name": None if self.path is None else self.path.name,
                "calibrated": self.calibrated, "calibrated_from": list(self.logs),
                "modified_keys": list(self.modified), "fitted_keys": list(self.fitted),
                "nominal_keys": list(self.nominal)}


@dataclass(frozen=True)
class Rig:
    """The two configurations of a trial: ``firmware`` builds the controller (and is what the
    written log's ``rig_config`` holds), ``plant`` the simulated rig; they differ only in
    plant keys."""

    firmware: RigConfig
    plant: RigConfig
    source: PlantSource


def build_rig(base: Mapping[str, Any] | None, config_files: Sequence[Path] = (),
              overrides: Sequence[str] = (), plant_file: Path | None = None,
              kind: Literal["log", "config"] = "log") -> Rig:
    """The firmware: ``base`` (a log's ``rig_config``; None: the shipped reference rig) with
    ``-c`` files and ``--set`` overrides; the plant: the same, with every plant key
    ``plant_file`` holds when given (the others keep the nominal value: listed in
    :attr:`PlantSource.nominal`), then the plant keys the files and overrides changed (a
    what-if of the plant, :attr:`PlantSource.modified`)."""
    nominal = load_config(base=base)
    firmware = load_config(config_files, overrides, base=base)
    fw_table = config_to_table(firmware)
    nominal_table = config_to_table(nominal)
    modified = tuple(k for k in plant_keys() if get_key(fw_table, k) != get_key(nominal_table, k))
    if plant_file is None:
        return Rig(firmware, firmware, PlantSource(kind, modified=modified))
    pf = read_plant_file(plant_file)
    table = with_plant(fw_table, pf.plant)
    for key in modified:
        _set(table, key, get_key(fw_table, key))
    try:
        plant = config_from_table(table)
    except ConfigError as err:
        raise ConfigError(f"plant file {plant_file}: {err}") from None
    return Rig(firmware, plant, PlantSource("file", plant_file, pf.calibrated, pf.logs,
                                            modified, nominal=pf.missing))


def with_plant(table: Mapping[str, Any], plant: Mapping[str, Any]) -> dict[str, Any]:
    """A configuration table with every plant key ``plant`` (a plant file's) holds taken from
    it."""
    out = {name: dict(value) if isinstance(value, dict) else value
           for name, value in table.items()}
    for key in plant_keys():
        value = get_key(plant, key)
        if value is not MISSING:
            _set(out, key, value)
    return out


def _set(table: dict[str, Any], key: str, value: Any) -> None:
    *path, name = key.split(".")
    node = table
    for part in path:
        node = node.setdefault(part, {})
    node[name] = value


def plant_toml(config: RigConfig, comment: str = "") -> str:
    """A plant file (no ``[calibration]`` record) holding the plant of ``config``: what the
    simulator took as its plant, e.g. a configuration's nominal plant."""
    table = config_to_table(config)
    lines = [f"# {line}" for line in comment.splitlines()]
    for name in (*PLANT_TABLES, "sim"):
        keys = [k for k in plant_keys() if k.split(".")[0] == name]
        lines += ["", f"[{name}]"]
        lines += [f"{k.split('.', 1)[1]} = {toml_value(get_key(table, k))}" for k in keys]
    return "\n".join(lines).lstrip("\n") + "\n"


def toml_value(value: Any) -> str:
    """A value as TOML text (the plant files and the sweep's ``--set`` overrides write it)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(float(value)) if isinstance(value, float) else repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML form for {type(value).__name__}")
