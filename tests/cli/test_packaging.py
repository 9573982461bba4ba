"""The package's metadata: an MIT LICENSE file, an SPDX license, one source of the version."""

import tomllib
from pathlib import Path

import vsctl
from tests.helpers import run

ROOT = Path(__file__).parents[2]


def test_the_license_is_mit_as_a_file_and_an_spdx_expression():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    assert (ROOT / "LICENSE").read_text("utf-8").startswith("MIT License\n")


def test_the_version_has_one_source(capsys):
    doc = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))
    assert "version" not in doc["project"] and doc["project"]["dynamic"] == ["version"]
    assert doc["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "vsctl.__version__"}
    code, out, _ = run(["--version"], capsys)
    assert code == 0 and out == f"vsctl, version {vsctl.__version__}\n"


def test_every_help_ends_with_the_exit_codes(capsys):
    for args in (["--help"], ["info", "--help"], ["rig", "serve", "--help"]):
        code, out, _ = run(args, capsys)
        assert code == 0 and "Exit codes:" in out and "3  damaged input" in out, args
