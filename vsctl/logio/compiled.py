"""When the reader uses its compiled kernels (:mod:`vsctl.logio.kernels`): for a channel or a
chunk large enough to pay numba's import (``MIN_MESSAGES``), or once numba is loaded anyway;
never under ``NUMBA_DISABLE_JIT=1``, where the kernels would run as Python byte loops, slower
than the pure-Python paths. Every path gives the same result.
"""

from __future__ import annotations

import os
import sys

MIN_MESSAGES = 5000  # a 5 s channel at 1 kHz: where the compiled path saves its import


def jit_disabled() -> bool:
    if "numba" in sys.modules:
        from vsctl.jit import JIT_DISABLED

        return JIT_DISABLED
    return os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0")


def use_compiled(messages: int) -> bool:
    """Whether to decode ``messages`` messages with the compiled kernels."""
    if jit_disabled():
        return False
    return messages >= MIN_MESSAGES or "numba" in sys.modules
