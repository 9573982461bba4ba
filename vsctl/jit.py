"""numba compilation of vsctl's numeric kernels, in one place.

A kernel is a plain Python function (scalars, flat arguments, the paper's equations written out)
decorated with :func:`kernel`: compiled in nopython mode with ``cache=True`` — the machine code is
kept in the user's cache directory (``NUMBA_CACHE_DIR``, set by ``vsctl/__init__`` unless the
user set it), so it is compiled once per installed source, not once per process, trial or Dask
task. Under ``NUMBA_DISABLE_JIT=1`` the same functions run as plain Python (debugging, coverage)
and give the same numbers: they use ``math`` (the C library, as compiled code does), not numpy's
own vectorised ``exp``, which differs from it in the last bit for some arguments.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

F = TypeVar("F", bound=Callable[..., Any])

_config: Any = numba.config
if not _config.CACHE_DIR and os.environ.get("NUMBA_CACHE_DIR"):
    # numba was imported before vsctl set the variable: point it at vsctl's cache all the same
    _config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]

JIT_DISABLED: bool = bool(_config.DISABLE_JIT)


def kernel(fn: F) -> F:
    """Compile ``fn`` with numba (nopython, cached); the function itself when the JIT is off."""
    return cast(F, numba.njit(cache=True)(fn))
