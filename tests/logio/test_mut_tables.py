"""Plain tables out of vsctl (:mod:`vsctl.logio.tables`): every field's unit against the format's
channel table (the schema written out in tests/logio/test_mut_schemas.py), the renaming of
columns with units, and the CSV writers read back by Python's ``csv`` and ``float``. Written
for a mutation run (docs/testing.md)."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vsctl.errors import VsctlError
from vsctl.logio import schemas as S
from vsctl.logio.tables import field_units, with_units, write_csv, write_velocity_csv

from .test_mut_schemas import SPEC


@pytest.mark.parametrize("topic", list(SPEC))
def test_every_fields_unit_is_the_formats(topic):
    want = {key: str(spec[-1]) for key, spec in SPEC[topic][1].items()}
    assert field_units(topic) == want


def test_a_channel_the_format_lacks_has_no_units(monkeypatch):
    assert field_units("/other") == {}
    monkeypatch.setitem(S.SCHEMAS, "/made", ("x", {}))
    assert field_units("/made") == {}
    monkeypatch.setitem(S.SCHEMAS, "/made", ("x", {"properties": {
        "a": {"description": "speed [m/s]"}, "b": {}, "c": {"description": "[x] y"},
        "d": {"description": "a [b] c [rad]"}, "e": {"description": "no unit []"}}}))
    assert field_units("/made") == {"a": "m/s", "b": "", "c": "", "d": "rad", "e": ""}


def test_columns_with_units_are_renamed_and_others_kept():
    frame = pd.DataFrame({"t": [0.0], "qd_1": [1.0], "qd_2": [2.0], "qd_10": [3.0],
                          "tick": [1], "other_1": [5], "q": [7.0], "x_y": [8], "dac_2x": [9]})
    units = {"t": "s", "qd": "rad/s", "tick": "", "q": "rad", "x": "m", "dac": "code"}
    got = with_units(frame, units)
    assert list(got.columns) == ["t [s]", "qd_1 [rad/s]", "qd_2 [rad/s]", "qd_10 [rad/s]",
                                 "tick", "other_1", "q [rad]", "x_y", "dac_2x"]
    assert got.iloc[0].tolist() == frame.iloc[0].tolist()
    assert frame.columns[0] == "t"  # a new frame: the caller's is not renamed
    # a column named like a field with a unit of its own wins over its base's
    assert list(with_units(pd.DataFrame({"a_1": [1]}), {"a_1": "N", "a": "m"}).columns) == [
        "a_1 [N]"]


def test_a_csv_table_is_written_atomically_and_needs_force(tmp_path):
    path = tmp_path / "t.csv"
    frame = pd.DataFrame({"a [s]": [0.1, 1 / 3], "b": [1, -2]})
    write_csv(path, frame, force=False)
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert rows == [["a [s]", "b"], [repr(0.1), "1"], [repr(1 / 3), "-2"]]
    assert [p.name for p in tmp_path.iterdir()] == ["t.csv"]  # no temporary file left
    with pytest.raises(VsctlError, match="exists"):
        write_csv(path, pd.DataFrame({"x": [1]}), force=False)
    assert path.read_text().startswith("a [s],b")
    write_csv(path, pd.DataFrame({"x": [1]}), force=True)
    assert path.read_text().splitlines() == ["x", "1"]


def test_a_csv_table_to_stdout(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_csv(Path("-"), pd.DataFrame({"a": [1.5]}), force=False)
    assert capsys.readouterr().out.splitlines() == ["a", "1.5"]
    assert list(tmp_path.iterdir()) == []  # no file named "-"


def test_the_velocity_table(tmp_path):
    path = tmp_path / "v.csv"
    tick = np.array([3, 4, 5], dtype=np.int64)
    t = np.array([0.003, 0.004, 0.005])
    qd = np.array([[1.5, -2.25], [0.1, 2.0 ** -30], [-0.0, 7.0]])
    write_velocity_csv(path, tick, t, qd, force=False)
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["tick", "t [s]", "qd_1 [rad/s]", "qd_2 [rad/s]"]
    assert [int(r[0]) for r in rows[1:]] == [3, 4, 5]
    assert [float(r[1]) for r in rows[1:]] == t.tolist()
    assert [[float(r[2]), float(r[3])] for r in rows[1:]] == qd.tolist()  # joint 2's column 2
    with pytest.raises(VsctlError, match="exists"):
        write_velocity_csv(path, tick, t, qd, force=False)
    write_velocity_csv(path, tick[:1], t[:1], qd[:1], force=True)
    assert len(io.StringIO(path.read_text()).readlines()) == 2


def test_force_is_given_by_name_only(tmp_path):
    # an overwrite is never a positional True slipped in by accident
    one = np.zeros(1)
    with pytest.raises(TypeError):
        write_velocity_csv(tmp_path / "v.csv", one.astype(np.int64), one, np.zeros((1, 2)),
                           True)  # type: ignore[misc]
    with pytest.raises(TypeError):
        write_csv(tmp_path / "t.csv", pd.DataFrame({"a": [1]}), True)  # type: ignore[misc]
    assert list(tmp_path.iterdir()) == []
