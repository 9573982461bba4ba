"""numba compilation of vsctl's numeric kernels, in one place.

A kernel is a plain Python function (scalars, flat arguments, the paper's equations written out)
decorated with :func:`kernel`: compiled in nopython mode with ``cache=True``, kept where
:mod:`vsctl.cli.speedups` says for the ``vsctl`` program and where numba chooses for a library
user (importing this module changes nothing outside vsctl).

Under ``NUMBA_DISABLE_JIT=1`` the same functions run as plain Python and give the same numbers:
they use ``math`` (the C library, as compiled code does), not numpy's vectorised ``exp``, which
differs from it in the last bit for some arguments.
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
