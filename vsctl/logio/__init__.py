"""vsctl-log/1 input and output: the only code that touches MCAP.

The names below are imported on first use, so importing a light submodule (``schemas``,
``quality``) does not load numpy, mcap and the writer.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vsctl.logio.reader import ChannelData, TrialLog, read_log
    from vsctl.logio.writer import LogWriter, TrialMetadata, write_trial

__all__ = ["ChannelData", "LogWriter", "TrialLog", "TrialMetadata", "read_log", "write_trial"]

_HOME = {"ChannelData": "reader", "TrialLog": "reader", "read_log": "reader",
         "LogWriter": "writer", "TrialMetadata": "writer", "write_trial": "writer"}


def __getattr__(name: str) -> Any:
    module = _HOME.get(name)
    if module is None:
        raise AttributeError(f"module 'vsctl.logio' has no attribute {name!r}")
    return getattr(importlib.import_module(f"vsctl.logio.{module}"), name)
