"""numba compilation of vsctl's numeric kernels, in one place.

A kernel is a plain Python function (scalars, flat arguments, the paper's equations written out)
decorated with :func:`kernel`: compiled in nopython mode with ``cache=True``, so its machine code
is compiled once and kept, not compiled once per process, trial or Dask task. Where it is kept
is numba's choice when vsctl is imported as a library (next to the source, or numba's user
cache); the ``vsctl`` program keys it by the content of vsctl's source instead
(:mod:`vsctl.cli.speedups`), so that a reinstall of the same source keeps it. Importing this
module changes nothing outside vsctl.

Under ``NUMBA_DISABLE_JIT=1`` the same functions run as plain Python (debugging, coverage) and
give the same numbers: they use ``math`` (the C library, as compiled code does), not numpy's own
vectorised ``exp``, which differs from it in the last bit for some arguments.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

F = TypeVar("F", bound=Callable[..., Any])

_config: Any = numba.config  # read only
JIT_DISABLED: bool = bool(_config.DISABLE_JIT)


def kernel(fn: F) -> F:
    """Compile ``fn`` with numba (nopython, cached); the function itself when the JIT is off."""
    return cast(F, numba.njit(cache=True)(fn))
