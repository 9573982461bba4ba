"""Plain tables out of vsctl: CSV written atomically at full double precision."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from vsctl.outputs import atomic_output


def write_csv(path: Path, frame: pd.DataFrame, *, force: bool) -> None:
    """Write a DataFrame as CSV; floats with 17 significant digits (round-trip exact)."""
    with atomic_output(path, force) as tmp:
        frame.to_csv(tmp, index=False, float_format="%.17g")


def write_velocity_csv(path: Path, tick: NDArray[np.int64], t: NDArray[np.float64],
                       qd: NDArray[np.float64], *, force: bool) -> None:
    write_csv(path, pd.DataFrame({"tick": tick, "t": t, "qd1": qd[:, 0], "qd2": qd[:, 1]}),
              force=force)
