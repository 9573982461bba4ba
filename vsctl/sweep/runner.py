"""Running sweeps and batches on Dask (dask.distributed): a local cluster on every core by
default, or an existing scheduler. Results are written as cases finish; ``--resume`` skips the
cases already in the results file; a failed case is recorded with its error.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from vsctl import progress
from vsctl.errors import VsctlError
from vsctl.sweep.spec import SweepSpec

Echo = Callable[[str], None]


def run_case(spec_base: str | None, overrides: list[str], duration_s: float | None,
             metrics: tuple[str, ...], plant: str | None = None) -> dict[str, Any]:
    """One closed-loop simulated trial scored with the library's metrics (runs on a worker);
    ``plant``: the plant file it runs on (the firmware is the case's configuration)."""
    from vsctl.analysis.tracking import reversal_errors
    from vsctl.config.plant import build_rig
    from vsctl.logio import schemas as S
    from vsctl.sim.trial import simulate_to_file

    start = time.perf_counter()
    rig = build_rig(None, [Path(spec_base)] if spec_base else [], overrides,
                    Path(plant) if plant else None, kind="config")
    with tempfile.TemporaryDirectory(prefix="vsctl-case-") as tmp:
        run = simulate_to_file(rig.plant, Path(tmp) / "case.mcap", duration_s=duration_s,
                               firmware=rig.firmware, keep=(S.TOPIC_CAMERA,))
        s, log = run.tracking(), run.log  # from the trial's blocks: the file is not read back
        assert s is not None and log is not None  # a visual servo, its frames kept
        values: dict[str, Any] = {**s.as_dict(), "max_abs_tau_1": s.max_abs_tau[0],
                                  "max_abs_tau_2": s.max_abs_tau[1]}
        if "reversal_peak_px" in metrics:
            values["reversal_peak_px"] = reversal_errors(log).mean_peak_px
    out = {m: values[m] for m in metrics}
    out["wall_s"] = time.perf_counter() - start
    out["worker_pid"] = os.getpid()
    return out


def _safe(fn: Callable[..., dict[str, Any]], *args: Any) -> dict[str, Any]:
    """Run on the worker; an exception becomes a recorded error, not a failed sweep."""
    try:
        return {**fn(*args), "error": ""}
    except VsctlError as err:
        return {"error": str(err)}
    except Exception as err:  # a bug in a case: record it with its type and place
        tb = traceback.extract_tb(err.__traceback__)[-1]
        return {"error": f"{type(err).__name__}: {err} ({Path(tb.filename).name}:{tb.lineno})"}


@contextlib.contextmanager
def dask_client(scheduler: str | None, workers: int | None) -> Iterator[Any]:
    """A connected dask.distributed Client: to ``scheduler``, or a new local cluster."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise VsctlError("sweeps need dask.distributed: pip install 'vsctl[dask]'") from None
    if scheduler:
        try:
            client = Client(scheduler, timeout="5s")  # type: ignore[no-untyped-call]
        except (OSError, TimeoutError) as err:
            raise VsctlError(f"cannot reach the Dask scheduler at {scheduler} ({err})"
                             ) from None
        with client:
            yield client
        return
    n = workers or os.cpu_count() or 1
    with LocalCluster(n_workers=n, threads_per_worker=1,  # type: ignore[no-untyped-call]
                      processes=True, dashboard_address=None, silence_logs=40) as cluster, \
            Client(cluster) as client:  # type: ignore[no-untyped-call]
        yield client


def read_results(path: Path) -> pd.DataFrame:
    """A results table (.csv or .parquet); empty when there is none yet."""
    if not path.exists():
        return pd.DataFrame()
    try:
        if path.suffix == ".parquet":
            return pd.read_parquet(path)
        return pd.read_csv(path)
    except Exception as err:
        raise VsctlError(f"{path}: cannot read the existing results ({err})") from None


def write_results(path: Path, frame: pd.DataFrame) -> None:
    """Write a results table atomically (beside it, then renamed into place)."""
    tmp = path.with_name(path.name + ".partial")
    if path.suffix == ".parquet":
        frame.to_parquet(tmp, index=False)
    else:
        frame.to_csv(tmp, index=False)  # floats as repr: shortest exact round trip
    os.replace(tmp, path)


def check_results_path(path: Path, resume: bool, force: bool) -> None:
    if path.suffix not in (".csv", ".parquet"):
        raise VsctlError(f"{path}: results are .csv or .parquet")
    if path.suffix == ".parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise VsctlError("Parquet results need pyarrow: pip install 'vsctl[parquet]'"
                             ) from None
    if not path.parent.exists():
        raise VsctlError(f"{path.parent}: output folder does not exist")
    if path.exists() and not (resume or force):
        raise VsctlError(f"{path}: exists; pass --resume to continue it or --force to "
                         "start over")


@dataclass(frozen=True)
class SweepOutcome:
    table: pd.DataFrame
    done: int
    skipped: int
    failed: int
    wall_s: float


def run_sweep(spec: SweepSpec, results: Path, *, scheduler: str | None = None,
              workers: int | None = None, resume: bool = False, force: bool = False,
              echo: Echo = lambda s: None) -> SweepOutcome:
    check_results_path(results, resume, force)
    table = read_results(results) if resume else pd.DataFrame()
    finished = set(table["case_id"]) if "case_id" in table else set()
    todo = [c for c in spec.cases if c.case_id not in finished]
    plan = (f"{len(spec.cases)} cases, {len(spec.cases) - len(todo)} already done, "
            f"{len(todo)} to run")
    rows: list[dict[str, Any]] = ([{str(k): v for k, v in r.items()}
                                   for r in table.to_dict("records")] if len(table) else [])
    start = time.perf_counter()
    failed = 0
    if todo:
        with dask_client(scheduler, workers) as client, \
                progress.task("sweep", len(todo), "case") as bar:
            from dask.distributed import as_completed  # dask_client has checked it is there

            echo(plan)
            futures = {client.submit(_safe, run_case,
                                     str(spec.base) if spec.base else None, c.overrides(),
                                     spec.duration_s, spec.metrics,
                                     str(spec.plant) if spec.plant else None,
                                     key=f"vsctl-case-{c.case_id}", pure=False): c
                       for c in todo}
            for fut in as_completed(futures):  # type: ignore[no-untyped-call]
                case = futures[fut]
                result = fut.result()
                failed += bool(result.get("error"))
                rows.append({"case_id": case.case_id, **_flat(case.params), **result})
                write_results(results, pd.DataFrame(rows))
                bar.advance()
                bar.describe(f"{failed} failed" if failed else "")
    else:
        echo(plan)
    frame = pd.DataFrame(rows)
    return SweepOutcome(frame, len(todo), len(spec.cases) - len(todo), failed,
                        time.perf_counter() - start)


def _flat(params: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in params.items():
        if isinstance(v, list):
            for i, x in enumerate(v):
                out[f"{k}_{i + 1}"] = x
        else:
            out[k] = v
    return out
