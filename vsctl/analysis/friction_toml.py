"""The ``[friction]`` TOML fragment written by ``vsctl identify-friction -o``."""

from __future__ import annotations

import math

from vsctl.analysis.friction import FrictionResult
from vsctl.errors import AnalysisError
from vsctl.logio.reader import TrialLog

KEYS = ("sigma0", "sigma1", "sigma2", "fc", "fs", "vs")


def friction_fragment(result: FrictionResult, log: TrialLog, sources: list[str]) -> str:
    """Both joints' values: identified (or bound/assumed, marked) for the joints fitted, the
    log's configuration for the others. Refuses non-finite values."""
    fitted = {j.joint: j for j in result.joints}
    config = log.rig_config_table.get("friction", {})
    lines = [f"# LuGre friction identified by vsctl identify-friction from {', '.join(sources)}",
             "# status per joint and parameter: identified, bound (a lower bound), assumed",
             "[friction]"]
    for key in KEYS:
        values, notes = [], []
        for joint in (1, 2):
            if joint in fitted:
                est = fitted[joint].params[key]
                value, note = est.value, est.status
                if not math.isfinite(value):
                    try:
                        value = float(config[key][joint - 1])
                    except (KeyError, IndexError, TypeError, ValueError):
                        raise AnalysisError(f"joint {joint}: {key} was not identified and the "
                                            "log's configuration has no value for it; cannot "
                                            "write a complete friction section") from None
                    note = "from the log's configuration (not identified)"
            else:
                try:
                    value = float(config[key][joint - 1])
                except (KeyError, IndexError, TypeError, ValueError):
                    raise AnalysisError(f"joint {joint} was not identified and the log's "
                                        f"configuration has no friction.{key}") from None
                note = "from the log's configuration (joint not identified)"
            values.append(value)
            notes.append(f"joint {joint}: {note}")
        lines.append(f"{key} = [{values[0]!r}, {values[1]!r}]  # {'; '.join(notes)}")
    return "\n".join(lines) + "\n"
