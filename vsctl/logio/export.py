"""``vsctl export``: one table per channel, CSV or Parquet, for pandas and spreadsheets."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path

from vsctl import progress
from vsctl.errors import VsctlError
from vsctl.logio.reader import TrialLog
from vsctl.logio.tables import field_units, with_units
from vsctl.outputs import atomic_outputs, write_failure


@dataclass(frozen=True)
class ExportResult:
    files: dict[str, Path]  # topic → file
    rows: dict[str, int]


def table_name(topic: str) -> str:
    """``/rig/encoder`` → ``rig_encoder``."""
    return topic.strip("/").replace("/", "_") or "root"


def export_log(log: TrialLog, out_dir: Path, fmt: str, *, force: bool = False) -> ExportResult:
    """Write every non-empty channel of ``log`` as ``<out_dir>/<topic>.csv|parquet``; array
    fields ``x[i]`` become columns ``x_1, x_2, …``, with the unit of the field in brackets
    (``qd_1 [rad/s]``); CSV floats in the shortest form that reads back exactly."""
    if fmt not in ("csv", "parquet"):
        raise VsctlError(f"export format {fmt!r}: expected csv or parquet")
    if fmt == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise VsctlError("Parquet export needs pyarrow: pip install 'vsctl[parquet]'"
                             ) from None
    if out_dir.exists() and not out_dir.is_dir():
        raise VsctlError(f"{out_dir}: exists and is not a folder")
    planned = {t: out_dir / f"{table_name(t)}.{fmt}" for t, ch in log.channels.items()
               if len(ch)}
    if not planned:
        raise VsctlError(f"{log.path}: no messages to export")
    if not force:
        clash = [p for p in planned.values() if p.exists()]
        if clash:
            raise VsctlError(f"{clash[0]}: exists; pass --force to overwrite it")
    created = [p for p in (out_dir, *out_dir.parents) if not p.exists()]  # deepest first
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise write_failure(out_dir, err) from None
    rows = {}
    try:
        # every table is written to a temporary file first; all are renamed into place only
        # when all were written, so a failure leaves no table (and no new folder) behind
        with atomic_outputs(list(planned.values()), force, suffix=f".partial.{fmt}") as tmps:
            pairs = zip(planned, tmps, strict=True)
            for topic, tmp in progress.tracked(pairs, "writing tables", len(planned), "table"):
                frame = with_units(log.channels[topic].frame(), field_units(topic))
                if fmt == "csv":
                    frame.to_csv(tmp, index=False)
                else:
                    frame.to_parquet(tmp, index=False)
                rows[topic] = len(frame)
    except BaseException:
        for folder in created:  # the folders made here, the folder's parents too
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise
    return ExportResult(planned, rows)
