"""Outputs: a failing file system is one line and leaves nothing; export is all or nothing;
recover of a foreign file writes nothing; devices are never replaced."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import run
from vsctl.errors import LogError
from vsctl.logio.export import export_log
from vsctl.logio.reader import read_log
from vsctl.logio.recover import recover
from vsctl.outputs import OutputError, atomic_output

# Run the vsctl entry point with the file-size limit a full disk imposes: writes past
# LIMIT bytes fail with EFBIG ("File too large"), as they fail with ENOSPC on a full disk.
FULL_DISK = """
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))
from vsctl.cli.main import main
main(sys.argv[1:])
"""


def run_on_full_disk(args: list[str], limit: int = 20_000) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", FULL_DISK.format(limit=limit), *args],
                          capture_output=True, text=True, timeout=300)


def _left_in(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@pytest.mark.parametrize("command", [
    ["simulate", "--experiment", "pd-hold", "--duration", "1", "-o", "{out}/x.mcap"],
    ["export", "{log}", "-O", "{out}/tables"],
    ["velocity", "{log}", "--method", "savgol", "-o", "{out}/v.csv"],
    ["recover", "{log}", "-o", "{out}/r.mcap"],
], ids=lambda c: c[0])
def test_a_full_disk_is_one_line_and_leaves_nothing(command, short_log, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    args = [a.format(out=out, log=short_log) for a in command]
    done = run_on_full_disk(args)
    assert done.returncode == 2, done.stderr
    [line] = done.stderr.strip().splitlines()
    assert line.startswith("vsctl: error: ") and "File too large" in line, line
    assert str(out) in line
    assert "Traceback" not in done.stderr
    assert [n for n in _left_in(out) if n != "tables"] == []
    if (out / "tables").exists():
        assert _left_in(out / "tables") == []


def test_atomic_output_turns_a_read_only_file_system_into_one_line(tmp_path):
    target = tmp_path / "x.csv"
    with pytest.raises(OutputError) as err, atomic_output(target, force=False) as tmp:
        tmp.write_text("half of it")
        raise OSError(errno.EROFS, "Read-only file system", str(tmp))
    assert str(err.value) == f"{target}: cannot be written (Read-only file system)"
    assert _left_in(tmp_path) == []


def test_export_is_all_tables_or_none(short_log, tmp_path, monkeypatch):
    log = read_log(short_log)
    from vsctl.logio import reader

    real = reader.ChannelData.frame
    calls = []

    def failing_frame(self):  # type: ignore[no-untyped-def]
        calls.append(self.topic)
        if len(calls) == 3:  # two tables written, then the disk fills
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self)

    monkeypatch.setattr(reader.ChannelData, "frame", failing_frame)
    out = tmp_path / "tables"
    with pytest.raises(OutputError, match="No space left on device"):
        export_log(log, out, "csv")
    assert not out.exists()  # the folder it created is gone too
    existing = tmp_path / "kept"
    existing.mkdir()
    (existing / "notes.txt").write_text("mine")
    calls.clear()
    with pytest.raises(OutputError):
        export_log(log, existing, "csv")
    assert _left_in(existing) == ["notes.txt"]


def test_recover_of_a_foreign_file_leaves_no_output(tmp_path):
    from mcap.writer import Writer

    foreign = tmp_path / "other.mcap"
    with open(foreign, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("s", "jsonschema", b"{}")
        cid = w.register_channel("/x", "json", sid)
        w.add_message(cid, log_time=1, data=b"{}", publish_time=1)
        w.finish()
    out = tmp_path / "salvaged.mcap"
    with pytest.raises(LogError, match=r"not a vsctl-log/1 file .*nothing written"):
        recover(foreign, out)
    assert _left_in(tmp_path) == ["other.mcap"]


def test_a_device_is_never_replaced_even_with_force(short_log, tmp_path, capsys):
    tables = tmp_path / "tables"
    tables.mkdir()
    os.mkfifo(tables / "rig_encoder.csv")
    code, _, err = run(["export", str(short_log), "-O", str(tables), "--force"], capsys)
    assert code == 2 and "rig_encoder.csv: exists and is not a regular file" in err
    assert _left_in(tables) == ["rig_encoder.csv"] and (tables / "rig_encoder.csv").is_fifo()
    fifo = tmp_path / "x.mcap"
    os.mkfifo(fifo)
    for args in (["simulate", "--experiment", "pd-hold", "--duration", "1", "-o", str(fifo),
                  "--force"],
                 ["recover", str(short_log), "-o", str(fifo), "--force"]):
        code, _, err = run(args, capsys)
        assert code == 2, err
        assert err.strip() == (f"vsctl: error: {fifo}: exists and is not a regular file (a "
                               "device, pipe or socket); vsctl writes regular files only"), err
    assert fifo.is_fifo()
