"""The configure contract is the configuration's field table, written once: the generated
schema and C header are up to date, and the schema refuses exactly what the field table
refuses at every numeric key's bounds."""

from __future__ import annotations

import copy
from collections.abc import Iterator
from typing import Any

import pytest

from tests.riglink.rigtools import trial_spec
from vsctl.config.load import config_from_table
from vsctl.errors import ConfigError
from vsctl.riglink import contract


def test_the_schema_and_the_c_header_are_generated_from_the_field_table_as_checked_in():
    assert contract.SCHEMA_JSON.read_text("utf-8") == contract.schema_text(), \
        "run python -m vsctl.riglink.contract"
    assert contract.C_HEADER.read_text("utf-8") == contract.c_header_text(), \
        "run python -m vsctl.riglink.contract"
    assert contract.main(["--check"]) == 0


def _numeric_keys(schema: dict[str, Any], path: tuple[str, ...] = ()
                  ) -> Iterator[tuple[tuple[str, ...], dict[str, Any], bool]]:
    """(key path, the schema of its numbers, whether the key holds a list)."""
    for name, sub in schema.get("properties", {}).items():
        types = sub["type"] if isinstance(sub["type"], list) else [sub["type"]]
        if "object" in types:
            yield from _numeric_keys(sub, (*path, name))
        elif "array" in types and sub["items"]["type"] in ("number", "integer"):
            yield (*path, name), sub["items"], True
        elif types[0] in ("number", "integer"):
            yield (*path, name), sub, False


RIG_KEYS = list(_numeric_keys(contract.trial_schema()["properties"]["rig_config"]))


def _with(table: dict[str, Any], path: tuple[str, ...], value: float, is_list: bool,
          current: Any) -> dict[str, Any]:
    out = copy.deepcopy(table)
    node = out
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = [value] * len(current) if is_list else value
    return out


def _outside(number: dict[str, Any]) -> list[float]:
    """Values just beyond each bound (integers by 1, other numbers by a relative 1e-9)."""
    if number["type"] == "integer":
        low = [number["minimum"] - 1] if "minimum" in number else []
        return [*low, *([number["exclusiveMinimum"]] if "exclusiveMinimum" in number else []),
                number["maximum"] + 1]
    out = []
    if "minimum" in number:
        out.append(number["minimum"] - 1e-9 * max(1.0, abs(number["minimum"])))
    if "exclusiveMinimum" in number:
        out.append(number["exclusiveMinimum"])
    out.append(number["maximum"] + 1e-9 * max(1.0, abs(number["maximum"])))
    return out


@pytest.mark.parametrize("path, number, is_list", RIG_KEYS,
                         ids=[".".join(k[0]) for k in RIG_KEYS])
def test_the_schema_and_the_field_table_refuse_the_same_values_beyond_each_bound(
        path: tuple[str, ...], number: dict[str, Any], is_list: bool):
    table = trial_spec(1.0, 2.0)["rig_config"]
    node: Any = table
    for part in path:
        node = node[part]
    for value in _outside(number):
        bad = _with(table, path, value, is_list, node)
        with pytest.raises(contract.ContractError, match=r"\.".join(path)):
            contract.check({"rig_config": bad})
        with pytest.raises(ConfigError, match=r"\.".join(path)):
            config_from_table(bad)


def test_the_contract_names_the_key_the_value_and_what_was_expected():
    spec = trial_spec(1.0, 2.0)
    spec["rig_config"]["robot"]["inertia"] = [0, 0]
    with pytest.raises(contract.ContractError) as err:
        contract.check(spec)
    assert str(err.value) == ("trial.rig_config.robot.inertia[0]: got 0, expected a number > 0 "
                              "kg·m²")
    spec = trial_spec(1.0, 2.0)
    spec["duration_s"] = "10"
    with pytest.raises(contract.ContractError, match=r'trial.duration_s: got "10", expected a '
                                                     r'number'):
        contract.check(spec)
