"""The table export's Parquet output and its refusals — branches no other test reached under
branch coverage (docs/testing.md, "Branch coverage")."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from vsctl.errors import VsctlError
from vsctl.logio import read_log
from vsctl.logio.export import export_log

from .test_cov_reader import TRIAL, write


def test_parquet_tables_hold_the_numbers_of_the_csv_tables(short_log, tmp_path):
    log = read_log(short_log)
    csv = export_log(log, tmp_path / "csv", "csv")
    parquet = export_log(log, tmp_path / "parquet", "parquet")
    assert sorted(p.name.rsplit(".", 1)[0] for p in (tmp_path / "parquet").iterdir()) == sorted(
        p.name.rsplit(".", 1)[0] for p in (tmp_path / "csv").iterdir())
    assert parquet.rows == csv.rows and set(parquet.files) == set(csv.files)
    a = pd.read_csv(tmp_path / "csv" / "rig_encoder.csv")
    b = pd.read_parquet(tmp_path / "parquet" / "rig_encoder.parquet")
    assert list(a.columns) == list(b.columns) and len(a) == 3000
    np.testing.assert_array_equal(a.to_numpy(dtype=float), b.to_numpy(dtype=float))


def test_an_unknown_format_is_refused(short_log, tmp_path):
    with pytest.raises(VsctlError, match="export format 'xlsx': expected csv or parquet"):
        export_log(read_log(short_log), tmp_path / "t", "xlsx")
    assert list(tmp_path.iterdir()) == []


def test_a_file_where_the_folder_should_be_is_refused(short_log, tmp_path):
    (tmp_path / "t").write_text("mine")
    with pytest.raises(VsctlError, match=r"/t: exists and is not a folder$"):
        export_log(read_log(short_log), tmp_path / "t", "csv")
    assert (tmp_path / "t").read_text() == "mine"


def test_a_log_without_messages_has_nothing_to_export(tmp_path):
    log = read_log(write(tmp_path / "empty.mcap", TRIAL, []))
    with pytest.raises(VsctlError, match=r"empty\.mcap: no messages to export$"):
        export_log(log, tmp_path / "t", "csv")
    assert not (tmp_path / "t").exists()


def test_an_existing_table_needs_force_and_is_kept_without_it(short_log, tmp_path):
    out = tmp_path / "t"
    out.mkdir()
    (out / "rig_torque.csv").write_text("mine")
    with pytest.raises(VsctlError, match=r"rig_torque\.csv: exists; pass --force to overwrite"):
        export_log(read_log(short_log), out, "csv")
    assert [p.name for p in out.iterdir()] == ["rig_torque.csv"]
    assert (out / "rig_torque.csv").read_text() == "mine"
    export_log(read_log(short_log), out, "csv", force=True)
    assert (out / "rig_torque.csv").read_text().startswith("log_time_ns,")
