"""``vsctl batch``: one analysis over many logs in parallel, into one table."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pandas as pd

from vsctl import progress
from vsctl.errors import VsctlError
from vsctl.logio.quality import notice
from vsctl.sweep.runner import _safe, check_results_path, dask_client, flatten, write_results

COMMANDS = ("info", "identify-friction", "check-sliding", "replay")
_QUALITY = "_read_quality"


def analyse(command: str, path: str) -> dict[str, Any]:
    """Run one analysis on one log (on a worker); a flat row of its JSON result."""
    from vsctl.logio.reader import read_log

    log = read_log(Path(path))
    doc: dict[str, Any]
    if command == "info":
        from vsctl.analysis.info import log_info
        from vsctl.replay import torque_terms
        doc = log_info(log, torque_terms=torque_terms).as_dict()
        doc.pop("topics", None)
    elif command == "identify-friction":
        from vsctl.analysis.friction import identify
        doc = {f"joint{j['joint']}": {k: j[k]["value"] if isinstance(j[k], dict) else j[k]
                                      for k in ("fc", "fs", "vs", "sigma0", "sigma1", "sigma2",
                                                "plateaus_used", "plateaus_rejected")}
               for j in identify([log]).as_dict()["joints"]}
    elif command == "check-sliding":
        from vsctl.analysis.sliding import check_sliding
        doc = check_sliding(log).as_dict()
    else:  # replay (run_batch has checked the command)
        from vsctl.replay import open_loop, replay_config
        doc = open_loop(log, replay_config(log)).as_dict()
        doc.pop("divergence", None)
    row: dict[str, Any] = {"damage": log.damage or ""}
    flatten("", doc, row)
    row[_QUALITY] = log.quality  # told to the user by run_batch, then dropped
    return row


def run_batch(command: str, logs: list[Path], out: Path, *, scheduler: str | None = None,
              workers: int | None = None, force: bool = False) -> pd.DataFrame:
    if command not in COMMANDS:
        raise VsctlError(f"batch command {command!r}: expected one of {', '.join(COMMANDS)}")
    check_results_path(out, resume=False, force=force)
    missing = [p for p in logs if not p.exists()]
    if missing:
        raise VsctlError(f"{missing[0]}: no such file")
    start = time.perf_counter()
    rows = []
    with dask_client(scheduler, workers) as client:
        from dask.distributed import as_completed  # dask_client has checked it is there

        futures = client.map(_safe, [analyse] * len(logs), [command] * len(logs),
                             [str(p.resolve()) for p in logs], pure=False)
        with progress.task(f"batch {command}", len(logs), "log") as bar:
            for _ in as_completed(futures):  # type: ignore[no-untyped-call]
                bar.advance()
        for p, fut in zip(logs, futures, strict=True):
            result = fut.result()
            quality = result.pop(_QUALITY, None)
            if quality is not None:
                notice(quality)  # a damaged input is told as if read here
            rows.append({"log": str(p), **result})
    table = pd.DataFrame(rows)
    table["wall_s"] = time.perf_counter() - start
    write_results(out, table)
    return table
