"""Loading a configuration: shipped defaults, then files (``-c``), then ``--set`` overrides."""

from __future__ import annotations

import copy
import re
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from vsctl.config.fields import build_section, did_you_mean, section_to_dict
from vsctl.config.schema import RigConfig
from vsctl.errors import ConfigError
from vsctl.inputs import NotRegularFile, open_regular

_BARE_WORD = re.compile(r"^[A-Za-z_][A-Za-z0-9_.-]*$")


def default_config_text() -> str:
    """The shipped reference-rig configuration file, as text."""
    return resources.files("vsctl.config").joinpath("reference_rig.toml").read_text("utf-8")


def default_table() -> dict[str, Any]:
    return tomllib.loads(default_config_text())


MAX_CONFIG_BYTES = 1 << 20  # a rig configuration is a few kB; refuse to parse more than 1 MiB
MAX_DEPTH = 8  # the configuration nests tables 2 deep (experiments.friction_sweep)


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file, turning every failure into one ConfigError line. Only a regular file
    of at most :data:`MAX_CONFIG_BYTES` is read (``-c /dev/zero`` or a FIFO is refused, not
    read nor waited on)."""
    try:
        with open_regular(path) as stream:
            data = stream.read(MAX_CONFIG_BYTES + 1)
    except FileNotFoundError:
        raise ConfigError(f"config file {path}: not found") from None
    except NotRegularFile as err:
        what = "is a directory" if err.kind == "a directory" else f"not a regular file ({err.kind})"
        raise ConfigError(f"config file {path}: {what}") from None
    except OSError as err:
        raise ConfigError(f"config file {path}: cannot be read ({err.strerror})") from None
    if len(data) > MAX_CONFIG_BYTES:
        raise ConfigError(f"config file {path}: larger than {MAX_CONFIG_BYTES} bytes; a rig "
                          "configuration is a few kB")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"config file {path}: not a UTF-8 text file") from None
    return parse_toml(text, f"config file {path}")


def parse_toml(text: str, what: str) -> dict[str, Any]:
    """``tomllib.loads`` with its failures, and tables nested deeper than :data:`MAX_DEPTH`,
    as one ConfigError line starting with ``what``."""
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{what}: not valid TOML ({err})") from None
    except RecursionError:
        raise ConfigError(f"{what}: values nested too deep to parse") from None
    depth = _depth(table)
    if depth > MAX_DEPTH:
        raise ConfigError(f"{what}: tables or lists nested {depth} deep; the configuration "
                          f"nests at most {MAX_DEPTH}")
    return table


def _depth(value: object) -> int:
    """How deep tables and lists nest (iterative: a hostile file must not exhaust the stack)."""
    deepest = 0
    stack: list[tuple[object, int]] = [(value, 0)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, Mapping):
            children: Iterable[object] = node.values()
        elif isinstance(node, list):
            children = node
        else:
            continue
        deepest = max(deepest, depth + 1)
        if deepest > MAX_DEPTH:
            return deepest  # no need to walk further
        stack.extend((child, depth + 1) for child in children)
    return deepest


MISSING = object()  # what :func:`get_key` gives for a key a table does not hold


def get_key(table: Mapping[str, Any], key: str) -> Any:
    """The value at the dotted ``key`` of a nested table, or :data:`MISSING`."""
    node: Any = table
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return MISSING
        node = node[part]
    return node


def merge(base: Mapping[str, Any], top: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Deep-merge ``top`` onto ``base``: tables merge, any other value replaces."""
    out = copy.deepcopy(dict(base))
    for key, value in top.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge(out[key], value, f"{prefix}{key}.")
        elif isinstance(value, Mapping) and key in out:
            raise ConfigError(f"config key {prefix}{key}: got a table, expected a value")
        elif key in out and isinstance(out[key], Mapping):
            raise ConfigError(f"config key {prefix}{key}: got {value!r}, expected a table")
        else:
            out[key] = copy.deepcopy(value)
    return out


def parse_override(text: str) -> tuple[list[str], Any]:
    """Parse ``dotted.key=value``; the value is TOML (a bare word is taken as a string)."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    raw = raw.strip()
    if not sep or not key or not raw:
        raise ConfigError(f"--set {text!r}: expected dotted.key=value, e.g. controller.kd=[10,1]")
    parts = key.split(".")
    if any(not p for p in parts):
        raise ConfigError(f"--set {text!r}: the key {key!r} has an empty part")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except RecursionError:
        raise ConfigError(f"--set {key}: the value is nested too deep to parse") from None
    except tomllib.TOMLDecodeError:
        if not _BARE_WORD.match(raw):
            raise ConfigError(f"--set {key}={raw}: the value is not valid TOML "
                              "(quote strings, write lists as [a, b])") from None
        value = raw
    if _depth(value) > MAX_DEPTH:
        raise ConfigError(f"--set {key}: the value nests lists {_depth(value)} deep")
    return parts, value


def apply_overrides(table: Mapping[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    out = copy.deepcopy(dict(table))
    for text in overrides:
        parts, value = parse_override(text)
        node: dict[str, Any] = out
        for depth, part in enumerate(parts[:-1]):
            child = node.get(part)
            if not isinstance(child, dict):
                where = ".".join(parts[: depth + 1])
                tables = sorted(k for k, v in node.items() if isinstance(v, dict))
                inside = f" in {'.'.join(parts[:depth])}" if depth else ""
                raise ConfigError(f"--set {'.'.join(parts)}: {where} is not a configuration "
                                  f"table{did_you_mean(part, tables)} (tables{inside}: "
                                  f"{', '.join(tables) or 'none'})")
            node = child
        if parts[-1] not in node:
            where = ".".join(parts[:-1]) or "the top level"
            raise ConfigError(f"config key {'.'.join(parts)}: unknown key"
                              f"{did_you_mean(parts[-1], node)} (known keys in "
                              f"{where}: {', '.join(sorted(node))})")
        node[parts[-1]] = value
    return out


# Keys added after vsctl 0.1.0, each with the value (or behaviour) the code had before it: a
# table without one, a log written before, is read with it, so it replays as it ran
# (docs/log-format.md). A new key that changes behaviour must be added here.
ADDED_KEYS: dict[str, Any] = {
    "controller.viscous_regressor": False,
    "controller.gamma_v": [0.5],
    "controller.adaptation_law": "gradient",
    "controller.adaptation_nu": 1.0,
    "controller.adaptation_sigma": 0.0,
    "controller.calibration_p0": 0.05,
    "controller.calibration_min_px": 0.5,
    "controller.pd_ramp_fraction": 0.75,
    "experiments.move_s": 2.0,
    "experiments.settle_after_move_s": 0.5,
    "experiments.transition_torque_share": 0.5,
    "experiments.integral_limit_share": 0.5,
    # the bristle experiment's design, a set of constants before it was a table
    "experiments.bristle": {"deflection": 0.8, "torque_fraction": 0.8, "band": [0.6, 1.5],
                            "steps": 10, "cycles": 6, "min_step_s": 1.5, "settle_s": 1.0,
                            "min_cycle_ticks": 20},
}


# Tables added after vsctl 0.1.0 whose values an older table holds under another name: (new
# table, old table, keys); an older log's task camera is its [camera] (docs/log-format.md).
MOVED_KEYS: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("task_camera", "camera", ("alpha", "theta", "beta")),
)


def with_added_keys(table: Mapping[str, Any]) -> dict[str, Any]:
    """``table`` with every key of :data:`ADDED_KEYS` it lacks filled in, and every table of
    :data:`MOVED_KEYS` it lacks taken from its old place (tables it lacks otherwise are left
    missing, so an incomplete table is still refused)."""
    out = copy.deepcopy(dict(table))
    for new, old, keys in MOVED_KEYS:
        source = out.get(old)
        if new not in out and isinstance(source, dict):
            out[new] = {key: copy.deepcopy(source[key]) for key in keys if key in source}
    for dotted, value in ADDED_KEYS.items():
        head, _, name = dotted.rpartition(".")
        node = get_key(out, head)
        if isinstance(node, dict) and name not in node:
            node[name] = copy.deepcopy(value)
    return out


def config_from_table(table: Mapping[str, Any]) -> RigConfig:
    """Validate a complete configuration table (e.g. a log's ``rig_config``); keys added after
    the table was written take their :data:`ADDED_KEYS` values."""
    return build_section(RigConfig, with_added_keys(table), "")


# A plant file (``vsctl calibrate-rig -o``) carries its provenance in a ``[calibration]``
# table beside the plant tables: metadata, not configuration, so it is set aside on loading.
METADATA_TABLES = ("calibration",)


def without_metadata(table: Mapping[str, Any]) -> dict[str, Any]:
    """``table`` without the :data:`METADATA_TABLES` a plant file carries."""
    return {k: v for k, v in table.items() if k not in METADATA_TABLES}


def load_config(paths: Sequence[Path] = (), overrides: Iterable[str] = (),
                base: Mapping[str, Any] | None = None) -> RigConfig:
    """Build the configuration: ``base`` (default: the shipped reference rig), each file in
    ``paths`` merged on top in order (a plant file's ``[calibration]`` table set aside), then
    each ``--set`` override."""
    table = with_added_keys(base) if base is not None else default_table()
    for path in paths:
        table = merge(table, without_metadata(read_toml(path)))
    table = apply_overrides(table, overrides)
    return config_from_table(table)


def config_to_table(config: RigConfig) -> dict[str, Any]:
    return section_to_dict(config)
