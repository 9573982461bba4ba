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

import hashlib
import os
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

F = TypeVar("F", bound=Callable[..., Any])


def source_stamp(root: str = os.path.dirname(os.path.abspath(__file__))) -> str:
    """A key of vsctl's source files as installed (path, size and mtime of every module).

    numba checks a cached kernel only against its own file: a kernel that calls (inlines) a
    kernel of another module would keep stale code after that module changed. Keeping the cache
    in a folder per source stamp makes any change of vsctl's source a fresh cache."""
    h = hashlib.blake2b(digest_size=8)
    for folder, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(files):
            if name.endswith(".py"):
                st = os.stat(os.path.join(folder, name))
                h.update(f"{folder}/{name}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()


_config: Any = numba.config
# numba read NUMBA_CACHE_DIR when it was imported (vsctl/__init__ sets it unless the user did)
_base = _config.CACHE_DIR or os.environ.get("NUMBA_CACHE_DIR", "")
if _base:
    _config.CACHE_DIR = os.path.join(_base, source_stamp())

JIT_DISABLED: bool = bool(_config.DISABLE_JIT)


def kernel(fn: F) -> F:
    """Compile ``fn`` with numba (nopython, cached); the function itself when the JIT is off."""
    return cast(F, numba.njit(cache=True)(fn))
