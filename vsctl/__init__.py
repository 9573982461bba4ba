"""vsctl: record, replay and analyse visual-servoing trials (vsctl-log/1).

The Python API (:mod:`vsctl.api`, docs/python-api.md) is reachable from here:
``vsctl.read_log``, ``vsctl.simulate``, ``vsctl.replay_open_loop``, ... each imported on first
use, so ``import vsctl`` loads nothing else and changes nothing outside vsctl.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:
    from vsctl.api import (
        calibrate_rig,
        check_sliding,
        identify_friction,
        load_config,
        read_log,
        replay_open_loop,
        simulate,
    )

__all__ = ["__version__", "calibrate_rig", "check_sliding", "identify_friction", "load_config",
           "read_log", "replay_open_loop", "simulate"]


def __getattr__(name: str) -> Any:  # the API's functions (__version__ is defined above)
    if name in __all__:
        return getattr(importlib.import_module("vsctl.api"), name)
    raise AttributeError(f"module 'vsctl' has no attribute {name!r}")
