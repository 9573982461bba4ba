from pathlib import Path

import pytest

from vsctl.config import load_config
from vsctl.config.fields import iter_field_docs
from vsctl.config.schema import RigConfig
from vsctl.errors import ConfigError

DOCS = Path(__file__).resolve().parents[2] / "docs" / "configuration.md"


def test_shipped_defaults_load_and_carry_table_i():
    c = load_config()
    assert c.robot.m == (6.72, 2.03) and c.robot.l == (0.4, 0.3)
    assert c.controller.kd == (20.0, 1.65) and c.controller.alpha == (5.0, 5.0)
    assert c.controller.gamma == (0.001,)
    assert c.rates.control_hz == 1000.0 and c.encoder.cpr == 8192


def test_set_parses_toml_values():
    c = load_config(overrides=["controller.kd=[10,1]", "controller.kind=sosm",
                               'rig.id="lab 3"', "trajectory.radius=0.05"])
    assert c.controller.kd == (10.0, 1.0)
    assert c.controller.kind == "sosm" and c.rig.id == "lab 3"
    assert c.trajectory.radius == 0.05


def test_files_merge_over_defaults_in_order(tmp_path: Path):
    a = tmp_path / "a.toml"
    a.write_text("[friction]\nfc = [0.2, 0.1]\n")
    b = tmp_path / "b.toml"
    b.write_text("[friction]\nfs = [0.4, 0.2]\n")
    c = load_config([a, b])
    assert c.friction.fc == (0.2, 0.1) and c.friction.fs == (0.4, 0.2)


@pytest.mark.parametrize("override, message", [
    ("robot.m=[-1, 2]", "config key robot.m[0]: got -1, expected a positive number (kg)"),
    ("rates.control_hz=0", "config key rates.control_hz: got 0, expected a number in [1, 100000] "
                           "(Hz)"),
    ("controller.gamma_s2=[nan, 1]", "config key controller.gamma_s2[0]: got nan, expected a "
                                     "finite number ≥ 0"),
    ("controller.kd=[1]", "config key controller.kd: got [1], expected a list of 2 values"),
    ("controller.kd=fast", "config key controller.kd: got 'fast', expected a list of 2"),
    ("robot.plane=sideways", "config key robot.plane: got 'sideways', expected one of "
                             "horizontal, vertical"),
    ("robot.mass=1", "config key robot.mass: unknown key"),
    ("encoder.cpr=8192.5", "config key encoder.cpr: got 8192.5, expected an integer"),
    ("friction.fs=[0.1, 0.22]", "config key friction.fs[0]: got 0.1, expected at least"),
    ("controller.gamma_f=[1, 2]", "config key controller.gamma_f: got [1.0, 2.0], expected one "
                                  "value or 4 values"),
    ("robot", "--set 'robot': expected dotted.key=value"),
    ("robot.m=[1,", "the value is not valid TOML"),
])
def test_bad_values_are_refused_with_one_line_naming_key_value_and_expectation(override, message):
    with pytest.raises(ConfigError) as err:
        load_config(overrides=[override])
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_bad_files_are_refused(tmp_path: Path):
    with pytest.raises(ConfigError, match="not found"):
        load_config([tmp_path / "missing.toml"])
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot\nm = 1")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config([bad])
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("[lasers]\npower = 1\n")
    with pytest.raises(ConfigError, match="config key lasers: unknown key"):
        load_config([unknown])


def test_every_configuration_key_is_documented():
    text = DOCS.read_text("utf-8")
    keys = [key for key, _unit, _doc in iter_field_docs(RigConfig, "")]
    assert len(keys) > 50
    for key in keys:
        assert f"`{key}`" in text, f"{key} is not in docs/configuration.md"


@pytest.mark.parametrize("override, message", [  # issue #17 item 11: each escaped validation
    ("rates.control_hz=1e300", "config key rates.control_hz: got 1e+300, expected a number in "
                               "[1, 100000] (Hz)"),
    ("rates.camera_hz=1e-300", "config key rates.camera_hz: got 1e-300, expected a number in "
                               "[0.1, 10000] (Hz)"),
    ("sim.seed=99999999999999999999", "config key sim.seed: got 99999999999999999999, expected "
                                      "an integer in [0, 4294967295]"),
    ("camera.latency_s=1e9", "config key camera.latency_s: got 1000000000.0, expected a number "
                             "≥ 0 ≤ 1 (s)"),
    ("camera.width=1000000000000", "config key camera.width: got 1000000000000, expected an "
                                   "integer in [1, 65536] (px)"),
    ("encoder.cpr=4611686018427387904", "config key encoder.cpr: got 4611686018427387904, "
                                        "expected an integer in [4, 67108864] (counts)"),
    ('rig.id="lab\\u0007\\u001b[2J"', "config key rig.id: got 'lab\\x07\\x1b[2J', expected "
                                     "printable text (no control characters)"),
    ("rig.id=" + "x" * 300, "expected at most 200 characters"),
    ("robot.m=[1e400, 1]", "config key robot.m[0]: got inf, expected a finite positive number"),
    ("controller.gamma=[" + ", ".join(["1"] * 100) + "]", "config key controller.gamma: got a "
                                                           "list of 100 values, expected at "
                                                           "most 64"),
    ("robot.m=[1, 1e9]", "config key robot.m[1]: got 1000000000.0, expected a positive number "
                         "≤ 1000 (kg)"),
    ("controller.kd=" + "[" * 600 + "]" * 600, "--set controller.kd: the value"),
])
def test_every_key_has_a_physical_range(override, message):
    with pytest.raises(ConfigError) as err:
        load_config(overrides=[override])
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_every_numeric_key_declares_a_bounded_range():
    import dataclasses
    import math
    import typing

    def walk(cls: type, prefix: str) -> typing.Iterator[tuple[str, object, object]]:
        hints = typing.get_type_hints(cls)
        for fld in dataclasses.fields(cls):  # type: ignore[arg-type]
            if dataclasses.is_dataclass(hints[fld.name]):
                yield from walk(hints[fld.name], f"{prefix}{fld.name}.")
            else:
                yield f"{prefix}{fld.name}", hints[fld.name], fld.metadata.get("check")

    numeric = [(k, check) for k, hint, check in walk(RigConfig, "")
               if hint not in (str, bool)]
    assert len(numeric) > 60
    for key, check in numeric:
        assert check is not None, key
        assert math.isfinite(check.lo) and math.isfinite(check.hi), key  # type: ignore[attr-defined]


def test_a_table_nested_600_deep_is_one_line(tmp_path: Path):
    deep = tmp_path / "deep.toml"
    deep.write_text("[" + ".".join(["a"] * 600) + "]\nx = 1\n")
    with pytest.raises(ConfigError, match=r"deep.toml: tables or lists nested 9 deep; the "
                                          r"configuration nests at most 8"):
        load_config([deep])
    inline = tmp_path / "inline.toml"
    inline.write_text("x = " + "[" * 600 + "]" * 600 + "\n")
    with pytest.raises(ConfigError, match=r"inline\.toml: "):
        load_config([inline])


def test_config_files_are_size_capped_before_parsing(tmp_path: Path):
    with pytest.raises(ConfigError, match="config file /dev/zero: not a regular file"):
        load_config([Path("/dev/zero")])
    big = tmp_path / "big.toml"
    big.write_bytes(b"# padding\n" * 200_000)
    with pytest.raises(ConfigError, match=r"big\.toml: larger than 1048576 bytes"):
        load_config([big])
    with pytest.raises(ConfigError, match="is a directory"):
        load_config([tmp_path])
