"""What the ``vsctl`` program does to its own process for speed — and nothing else does.

Importing vsctl changes nothing outside vsctl. The program (:func:`vsctl.cli.main.program`)
calls :func:`set_up` before anything imports numba, and :func:`finish_compiling` after a
command that did its work: a compile cache keyed by the text of the kernels' modules
(``ContentKeyedLocator``), compiling once and saying so, and at numba's first compiled call
scipy's BLAS loaded alone and ``gc.freeze()``. What each does and buys: docs/speed.md.
"""

from __future__ import annotations

import functools
import gc
import os
import re
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import click

LOCATOR_ENV = "NUMBA_CACHE_LOCATOR_CLASSES"
# numba's own locators, in numba's order, after ours: a function outside vsctl is cached
# exactly as it would be without vsctl
LOCATORS = ("vsctl.cli.speedups.ContentKeyedLocator", "UserProvidedCacheLocator",
            "InTreeCacheLocator", "UserWideCacheLocator", "IPythonCacheLocator",
            "ZipCacheLocator")
COMPLETE = "complete"  # the marker file of a key's folder once every kernel is in it
BLAS = "scipy.linalg.cython_blas"
# the estimate: an empty cache compiled on a 2-core machine (docs/speed.md)
COMPILING = "vsctl: compiling vsctl's kernels, once: about 50 s (longer on a busy machine)"

PACKAGE_ROOT = Path(__file__).resolve().parent.parent  # the vsctl package as imported
_IMPORT = re.compile(r"^[ \t]*(?:from[ \t]+(vsctl[\w.]*)[ \t]+import[ \t]+\(?([\w \t,]*)"
                     r"|import[ \t]+(vsctl[\w.]*))", re.M)  # a vsctl import, for kernel_sources


def set_up() -> None:
    """The program's process set up for speed (see the module's docstring). Leaves alone
    what the user has set: ``NUMBA_CACHE_LOCATOR_CLASSES``, ``NUMBA_DISABLE_JIT``."""
    if LOCATOR_ENV not in os.environ:
        os.environ[LOCATOR_ENV] = ",".join(LOCATORS)
    if _jit_on() and "numba.np.arraymath" not in sys.modules:
        sys.meta_path.insert(0, _BlasFirst())


def kernel_sources(root: Path = PACKAGE_ROOT) -> list[Path]:
    """The modules of vsctl that its kernels are made of: every module that imports
    :mod:`vsctl.jit`, and every vsctl module those import (at their top or in a function),
    transitively, with their packages' ``__init__``: what numba may compile or inline."""
    modules = {  # "vsctl.models.lugre": its file
        ".".join(p.relative_to(root.parent).with_suffix("").parts).removesuffix(".__init__"): p
        for p in root.rglob("*.py")}
    texts = {name: path.read_text("utf-8") for name, path in modules.items()}

    def uses(name: str) -> set[str]:  # the vsctl modules ``name`` imports, and its packages
        found = {name.rsplit(".", i)[0] for i in range(1, name.count(".") + 1)}
        for m in _IMPORT.finditer(texts[name]):
            module = m.group(1) or m.group(3)
            found.add(module)
            found.update(f"{module}.{n.split()[0]}" for n in (m.group(2) or "").split(",")
                         if n.strip())
        return found & modules.keys()

    todo = [name for name, text in texts.items()  # the substring test first: it is cheaper
            if ("vsctl.jit" in text or "import jit" in text) and "vsctl.jit" in uses(name)]
    seen: set[str] = set()
    while todo:
        name = todo.pop()
        if name not in seen:
            seen.add(name)
            todo.extend(uses(name))
    return sorted((modules[name] for name in seen), key=lambda p: p.relative_to(root).as_posix())


@functools.cache
def content_key(root: Path = PACKAGE_ROOT) -> str:
    """A hash of the text of the kernels' modules (:func:`kernel_sources`: relative path and
    bytes) and of the numba, llvmlite and Python versions: the same for a reinstall of the same
    source, different after any change of a kernel, of what a kernel uses, or of the compiler;
    a change elsewhere in vsctl (the command line, the report) keeps it. Asked for by numba's
    cache or to compile, so numba (and llvmlite, which it imports) is imported by then."""
    import hashlib

    import llvmlite  # type: ignore[import-untyped]
    import numba

    h = hashlib.blake2b(digest_size=10)
    h.update(f"numba {numba.__version__}; llvmlite {llvmlite.__version__}; "
             f"python {sys.version_info[:3]}; {sys.implementation.cache_tag}\n".encode())
    for path in kernel_sources(root):
        h.update(f"{path.relative_to(root).as_posix()}\0".encode())
        h.update(hashlib.blake2b(path.read_bytes(), digest_size=16).digest())
    return h.hexdigest()


def key_folder() -> Path:
    """This source's compiled kernels' folder (named by :func:`content_key`), in
    ``$NUMBA_CACHE_DIR`` if set, else in ``$XDG_CACHE_HOME`` or ``~/.cache``: ``vsctl/numba``."""
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "vsctl", "numba")
    return Path(base) / content_key()


def __getattr__(name: str) -> Any:
    """``ContentKeyedLocator``, made when numba first asks for it by name (through
    ``NUMBA_CACHE_LOCATOR_CLASSES``): it subclasses a locator of numba's, and this module does
    not import numba before :func:`set_up` has run."""
    if name != "ContentKeyedLocator":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from numba.core.caching import InTreeCacheLocator

    class ContentKeyedLocator(InTreeCacheLocator):
        """vsctl's kernels in :func:`key_folder`, a sub-folder per package, the content key
        as every index's freshness stamp; functions outside vsctl left to the next locator."""

        def __init__(self, py_func: Any, py_file: str) -> None:
            super().__init__(py_func, py_file)  # type: ignore[no-untyped-call]
            package = Path(os.path.realpath(py_file)).parent.relative_to(PACKAGE_ROOT.parent)
            self._cache_path = str(key_folder() / ".".join(package.parts))

        def get_cache_path(self) -> str:
            return self._cache_path

        def get_source_stamp(self) -> str:
            return content_key()

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            if not os.path.realpath(py_file).startswith(str(PACKAGE_ROOT) + os.sep):
                return None
            return super().from_function(py_func, py_file)  # type: ignore[no-untyped-call]

    globals()[name] = ContentKeyedLocator
    return ContentKeyedLocator


def _jit_on() -> bool:
    return os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0")


def compile_once() -> None:
    """Every kernel compiled now if this source and compiler never were here (the key's folder
    lacks its marker), saying so on stderr; nothing otherwise, with the JIT disabled, or when
    the cache folder cannot be written (the test session calls it first)."""
    if _jit_on() and not (key_folder() / COMPLETE).exists():
        click.echo(COMPILING, err=True)
        _complete(0.0)


def _complete(before_s: float) -> None:
    """The kernels not compiled yet, compiled (:func:`vsctl.warmup.warm_up`), and the key's
    folder marked complete; ``before_s``: compiling already done in this process, s."""
    start = time.perf_counter()
    folder = key_folder()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return  # numba falls back to its own locators; each process compiles what it needs
    from vsctl.warmup import warm_up

    warm_up()
    seconds = before_s + time.perf_counter() - start
    try:
        (folder / COMPLETE).write_text(f"{seconds:.1f} s\n", "utf-8")
    except OSError:
        return
    click.echo(f"vsctl: compiled in {seconds:.0f} s (kept in {folder})", err=True)


_watch: Any = None  # the numba:compile listener while the key's folder lacks its marker


def _watch_compiles() -> None:
    """At numba's first compiled call in the program's process (numba is imported): numba's
    event API times the compiles while the key's folder lacks its marker (numba's
    TimingListener: the seconds of top-level compiles), and the first says so, once."""
    global _watch
    if _watch is not None or not _jit_on() or (key_folder() / COMPLETE).exists():
        return
    from numba.core import event

    class Compiles(event.TimingListener):
        said = False

        def on_start(self, event: Any) -> None:
            if not self.said:
                click.echo(COMPILING, err=True)
                self.said = True
            super().on_start(event)  # type: ignore[no-untyped-call]

    _watch = Compiles()  # type: ignore[no-untyped-call]
    event.register("numba:compile", _watch)  # type: ignore[no-untyped-call]


def finish_compiling() -> None:
    """At the end of a command that compiled kernels (the cache had none for this source): the
    rest compiled and the folder marked, so that the next command compiles nothing. A command
    that stopped on bad input before it called a kernel compiled nothing and does nothing."""
    global _watch
    if _watch is not None and _watch.done:
        _complete(_watch.duration)
        _watch = None


def load_blas_alone() -> ModuleType | None:
    """scipy's Cython BLAS extension (``scipy.linalg.cython_blas``) loaded on its own, without
    running ``scipy/linalg/__init__``; None (and nothing changed) if anything fails. numba's
    first compiled call imports it to see whether BLAS is there and finds it in ``sys.modules``,
    loaded as the import system would (``PathFinder``, the extension's own loader); numba takes
    its BLAS function pointers from it (tests/test_jit.py)."""
    if BLAS in sys.modules or "scipy.linalg" in sys.modules:
        return None
    import importlib.machinery
    import importlib.util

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


class _BlasFirst:  # a sys.meta_path finder (importlib.abc.MetaPathFinder's one method)
    """Just before numba imports ``numba.np.arraymath`` (its first compiled call): compiles
    watched (:func:`_watch_compiles`), scipy's BLAS loaded alone (:func:`load_blas_alone`) and
    what is alive then (it lives as long as the process) frozen out of the collector
    (``gc.freeze``). If ``scipy.linalg`` is imported later, makes ``cython_blas`` its attribute
    as the import system would have. Finds nothing itself."""

    def __init__(self) -> None:
        self.loaded: ModuleType | None = None
        self.done = False

    def find_spec(self, fullname: str, path: Sequence[str] | None = None,
                  target: ModuleType | None = None) -> None:
        if self.done:
            return None
        if fullname == "numba.np.arraymath":
            _watch_compiles()
            self.loaded = load_blas_alone()
            gc.freeze()
            self.done = self.loaded is None
        elif self.loaded is not None and fullname.startswith("scipy.linalg."):
            parent = sys.modules.get("scipy.linalg")
            if parent is not None:
                if not hasattr(parent, "cython_blas"):
                    parent.cython_blas = self.loaded  # type: ignore[attr-defined]
                self.done = True
        return None
