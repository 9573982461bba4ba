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

import gc
import hashlib
import importlib.abc
import importlib.machinery
import importlib.util
import os
import sys
from collections.abc import Callable, Sequence
from types import ModuleType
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

BLAS = "scipy.linalg.cython_blas"


def load_blas_alone() -> ModuleType | None:
    """scipy's Cython BLAS extension (``scipy.linalg.cython_blas``) loaded on its own, without
    running ``scipy/linalg/__init__``; None (and nothing changed) if anything fails.

    numba's first compiled call (cached or not) imports ``numba.np.arraymath``, which asks at
    module level whether BLAS is there (``_HAVE_BLAS = _check_blas()``: ``import
    scipy.linalg.cython_blas``, then the LAPACK integer width from ``scipy.__config__``). That
    import runs ``scipy.linalg``'s package first, which imports most of scipy.linalg and scipy's
    array-API layer: 0.35-0.65 s of CPU that no vsctl kernel needs. Found and loaded here the
    way the import system would (``PathFinder`` on scipy/linalg, the same extension file and
    loader) and registered under its full name, numba's import finds it in ``sys.modules``;
    numba's C helpers fetch the BLAS function pointers from that same module object
    (``__pyx_capi__``), so ``np.dot`` in compiled code calls the same BLAS (tests/test_jit.py).
    """
    if BLAS in sys.modules or "scipy.linalg" in sys.modules:
        return None
    try:
        import scipy  # the package numba's ``import scipy.linalg.cython_blas`` binds anyway

        spec = importlib.machinery.PathFinder.find_spec(
            BLAS, [os.path.join(os.path.dirname(scipy.__file__ or ""), "linalg")])
        if spec is None or not isinstance(spec.loader, importlib.machinery.ExtensionFileLoader):
            return None
        module = importlib.util.module_from_spec(spec)
        sys.modules[BLAS] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[BLAS]
            raise
    except Exception:  # any failure: numba imports scipy.linalg as it always did
        return None
    return module


class _BlasFirst(importlib.abc.MetaPathFinder):
    """Loads scipy's BLAS extension on its own (:func:`load_blas_alone`) just before numba
    imports ``numba.np.arraymath`` (numba's first compiled call: a process that never calls a
    kernel does not pay for it); and, if ``scipy.linalg`` is imported later, makes
    ``scipy.linalg.cython_blas`` its attribute as the import system would have (on the first
    of its submodules that package imports). Finds nothing itself."""

    def __init__(self) -> None:
        self.loaded: ModuleType | None = None
        self.done = False

    def find_spec(self, fullname: str, path: Sequence[str] | None = None,
                  target: ModuleType | None = None) -> None:
        if self.done:
            return None
        if fullname == "numba.np.arraymath":
            self.loaded = load_blas_alone()
            self.done = self.loaded is None
        elif self.loaded is not None and fullname.startswith("scipy.linalg."):
            parent = sys.modules.get("scipy.linalg")
            if parent is not None:
                if not hasattr(parent, "cython_blas"):
                    parent.cython_blas = self.loaded  # type: ignore[attr-defined]
                self.done = True
        return None


if not JIT_DISABLED and "numba.np.arraymath" not in sys.modules:
    sys.meta_path.insert(0, _BlasFirst())

# What is alive now — numpy's, numba's and scipy's modules, classes and functions (about 50 000
# objects the collector tracks) — lives as long as the process: moved out of the collector's
# generations, so that its full collections no longer walk them (0.15-0.25 s of CPU a report,
# tests/test_jit.py). Objects made later are collected as before.
gc.freeze()


def kernel(fn: F) -> F:
    """Compile ``fn`` with numba (nopython, cached); the function itself when the JIT is off."""
    return cast(F, numba.njit(cache=True)(fn))
