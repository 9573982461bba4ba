"""A message of a vsctl-log/1 channel whose payload is not what the format says — not JSON, not
an object, a field of the wrong kind or length, a value too long to show — is refused with one
line naming the channel, the message and what was expected: branches of the field decoder no
other test reached under branch coverage (docs/testing.md, "Branch coverage"). The logs are
copies of the short simulated trial with one payload replaced (tests/coverage_logs.py)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from tests.coverage_logs import rewrite_log
from tests.helpers import run
from vsctl.errors import LogError
from vsctl.logio import read_log


def _raw_field(key: str, raw: str) -> Callable[[dict[str, Any]], bytes]:
    """The message with ``key``'s value replaced by the JSON text ``raw``."""
    def edit(m: dict[str, Any]) -> bytes:
        return json.dumps({**m, key: "@@"}).replace('"@@"', raw).encode()
    return edit


CASES: dict[str, tuple[str, int, Callable[[dict[str, Any]], Any], str]] = {
    "cut JSON": ("/rig/encoder", 100, lambda m: b'{"tick": 100, "t": 0.1,',
                 "message 100 (sequence 100) is not valid JSON"),
    "an array": ("/rig/encoder", 100, lambda m: b"[1, 2]",
                 "message 100 (sequence 100) is not a JSON object"),
    "an overflowing number": ("/rig/encoder", 100, _raw_field("t", "1e999"),
                              "message 100 (sequence 100) is not valid JSON"),
    "a long string": ("/rig/camera", 10, lambda m: {**m, "valid": "x" * 100},
                      "field 'valid' of message 10 (sequence 10) is \"" + "x" * 56
                      + "..., expected true or false"),
    "an integer for a boolean": ("/rig/camera", 10, lambda m: {**m, "valid": 1},
                                 "field 'valid' of message 10 (sequence 10) is 1, expected "
                                 "true or false"),
    "three joints": ("/rig/encoder", 100, lambda m: {**m, "q": [0.0, 0.0, 0.0]},
                     "field 'q' of message 100 (sequence 100) is [0.0,0.0,0.0], expected a "
                     "list of 2 numbers"),
    "a fractional tick": ("/rig/encoder", 100, lambda m: {**m, "tick": 100.5},
                          "field 'tick' of message 100 (sequence 100) is 100.5, expected an "
                          "integer"),
    "fractional counts": ("/rig/encoder", 100, lambda m: {**m, "counts": [1.5, 2]},
                          "field 'counts' of message 100 (sequence 100) is [1.5,2], expected a "
                          "list of 2 integers"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_foreign_payload_is_one_error_naming_it(short_log: Path, tmp_path: Path,
                                                  case: str) -> None:
    topic, k, change, why = CASES[case]
    path = rewrite_log(short_log, tmp_path / "foreign.mcap",
                       edit=lambda t, n, m: change(m) if (t, n) == (topic, k) else m)
    log = read_log(path)
    with pytest.raises(LogError) as refused:
        log.channels[topic].columns  # noqa: B018 — decoding is what is tested
    assert str(refused.value) == f"{path}: {topic}: {why}"


def test_a_command_reading_a_foreign_payload_exits_2_with_one_line(short_log: Path,
                                                                  tmp_path: Path,
                                                                  capsys) -> None:
    topic, k, change, why = CASES["cut JSON"]
    path = rewrite_log(short_log, tmp_path / "foreign.mcap",
                       edit=lambda t, n, m: change(m) if (t, n) == (topic, k) else m)
    assert run(["velocity", "--json", str(path)], capsys) == (
        2, "", f"vsctl: error: {path}: {topic}: {why}\n")
