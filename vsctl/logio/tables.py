"""Plain tables out of vsctl: CSV written atomically (or to stdout), floats as Python's repr
(the shortest text that reads back to the same double), columns named as docs/cli.md
(*Tables*) says: a pair ``x`` becomes ``x_1``, ``x_2``; a unit is in brackets, ``qd_1 [rad/s]``.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from vsctl.logio import schemas as S
from vsctl.outputs import atomic_output

_UNIT = re.compile(r"\[([^\]]+)\]$")


def field_units(topic: str) -> dict[str, str]:
    """Field name → unit of a vsctl-log/1 channel, from its schema ("" when unitless)."""
    props = S.SCHEMAS[topic][1].get("properties", {}) if topic in S.SCHEMAS else {}
    found = {name: _UNIT.search(str(p.get("description", ""))) for name, p in props.items()}
    return {name: m.group(1) if m else "" for name, m in found.items()}


def with_units(frame: pd.DataFrame, units: dict[str, str]) -> pd.DataFrame:
    """Rename ``x`` and ``x_1``, ``x_2`` columns to ``x [unit]``, ``x_1 [unit]``."""
    def name(col: str) -> str:
        base = re.sub(r"_\d+$", "", col)
        unit = units.get(col) or units.get(base)
        return f"{col} [{unit}]" if unit else col

    return frame.rename(columns={c: name(str(c)) for c in frame.columns})


def write_csv(path: Path, frame: pd.DataFrame, *, force: bool) -> None:
    """Write a DataFrame as CSV (``-`` is stdout); floats as Python's repr: the shortest text
    that reads back to the same double."""
    if str(path) == "-":
        frame.to_csv(sys.stdout, index=False)
        return
    with atomic_output(path, force) as tmp:
        frame.to_csv(tmp, index=False)


def write_velocity_csv(path: Path, tick: NDArray[np.int64], t: NDArray[np.float64],
                       qd: NDArray[np.float64], *, force: bool) -> None:
    """``tick, t [s], qd_1 [rad/s], qd_2 [rad/s]``."""
    write_csv(path, pd.DataFrame({"tick": tick, "t [s]": t, "qd_1 [rad/s]": qd[:, 0],
                                  "qd_2 [rad/s]": qd[:, 1]}), force=force)
