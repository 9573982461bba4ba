"""What the ``vsctl`` program does to its own process for speed — and nothing else does.

Importing vsctl (a notebook, a test, a script) changes nothing outside vsctl: no environment
variable, no import hook, no module registered by hand, no collector setting. The program
(:func:`vsctl.cli.main.program`, the ``vsctl`` console script) calls :func:`set_up` first,
before anything imports numba, and that is the one place where the process is tuned:

* **A compile cache keyed by content** (:class:`ContentKeyedLocator`, chosen through numba's
  documented ``NUMBA_CACHE_LOCATOR_CLASSES``): vsctl's kernels are cached in
  ``$NUMBA_CACHE_DIR`` or ``~/.cache/vsctl/numba``, in a folder named by a hash of the
  *text* of the kernels' modules (:func:`kernel_sources`) and the numba, llvmlite and Python
  versions — not by the files' paths or modification times, so a reinstall of the same source
  (``pip install .`` then ``pip install -e .``) finds the kernels compiled before. The key
  covers every module a kernel may inline or read a constant from, so a kernel that inlines
  another module's kernel never keeps stale code.
* **Compiling once, said once** (:class:`_Compiles`): the first command that compiles a kernel
  with a key never marked complete says so on stderr, compiles what it needs as it runs, and at
  its end the rest (:func:`vsctl.warmup.warm_up`), marking the folder complete; later commands,
  and their Dask workers and forked processes (which inherit the environment), load them.
* **scipy's BLAS loaded alone** (:func:`load_blas_alone`) and **the start-up objects frozen out of
  the collector** (``gc.freeze``) at numba's first compiled call: what each buys is measured
  by ``benchmarks/speedups.py`` and quoted in docs/speed.md.
"""

from __future__ import annotations

import functools
import gc
import os
import re
import sys
import time
from collections.abc import Callable, Sequence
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
COMPILE_ESTIMATE_S = 50  # an empty cache on this 2-core machine at a load of 2-3 (docs/speed.md)

PACKAGE_ROOT = Path(__file__).resolve().parent.parent  # the vsctl package as imported


def set_up() -> None:
    """The program's process set up for speed (see the module's docstring). Leaves alone
    what the user has set: ``NUMBA_CACHE_LOCATOR_CLASSES``, ``NUMBA_DISABLE_JIT``."""
    if LOCATOR_ENV not in os.environ:
        os.environ[LOCATOR_ENV] = ",".join(LOCATORS)
    if _jit_on() and "numba.np.arraymath" not in sys.modules:
        sys.meta_path.insert(0, _BlasFirst())


def cache_base() -> Path:
    """Where vsctl's compiled kernels are kept: the user's ``NUMBA_CACHE_DIR`` if set, else
    ``$XDG_CACHE_HOME/vsctl/numba`` or ``~/.cache/vsctl/numba``."""
    chosen = os.environ.get("NUMBA_CACHE_DIR", "")
    if chosen:
        return Path(chosen)
    home = os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache")
    return Path(home) / "vsctl" / "numba"


_IMPORT = re.compile(r"^[ \t]*(?:from[ \t]+(vsctl[\w.]*)[ \t]+import[ \t]+\(?([\w \t,]*)"
                     r"|import[ \t]+(vsctl[\w.]*))", re.M)


def kernel_sources(root: Path = PACKAGE_ROOT) -> list[Path]:
    """The modules of vsctl that its kernels are made of: every module that imports
    :mod:`vsctl.jit`, and every vsctl module those import (at their top or in a function),
    transitively, with their packages' ``__init__``: what numba may compile or inline."""
    files: set[str] = set()  # relative paths, "models/lugre.py"
    for folder, dirs, names in os.walk(root):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        rel = os.path.relpath(folder, root)
        prefix = "" if rel == "." else rel.replace(os.sep, "/") + "/"
        files.update(prefix + n for n in names if n.endswith(".py"))

    def file_of(module: str) -> str | None:
        base = "/".join(module.split(".")[1:])
        for rel in (f"{base}.py", f"{base}/__init__.py" if base else "__init__.py"):
            if rel in files:
                return rel
        return None

    def imports(rel: str) -> list[tuple[str, list[str]]]:
        found = []
        with open(os.path.join(root, rel), encoding="utf-8") as f:
            for m in _IMPORT.finditer(f.read()):
                names = [n.split()[0] for n in (m.group(2) or "").split(",") if n.strip()]
                found.append((m.group(1) or m.group(3), names))
        return found

    def imports_jit(rel: str) -> bool:
        with open(os.path.join(root, rel), "rb") as f:
            text = f.read()
        return (b"vsctl.jit" in text or b"import jit" in text) and any(
            module == "vsctl.jit" or (module == "vsctl" and "jit" in names)
            for module, names in imports(rel))

    todo = [rel for rel in files if imports_jit(rel)]
    seen: set[str] = set()
    while todo:
        rel = todo.pop()
        if rel in seen:
            continue
        seen.add(rel)
        parts = rel.split("/")[:-1]
        for depth in range(len(parts) + 1):
            init = "/".join([*parts[:depth], "__init__.py"])
            if init in files:
                todo.append(init)
        for module, names in imports(rel):
            for each in [module, *(f"{module}.{n}" for n in names)]:
                dependency = file_of(each)
                if dependency is not None:
                    todo.append(dependency)
    return [root / rel for rel in sorted(seen)]


def version(package: str) -> str:
    """An installed package's version, without importing it: from its ``*.dist-info`` folder's
    name beside it (importlib.metadata as the fallback, which costs some 20 ms of imports)."""
    import importlib.util

    spec = importlib.util.find_spec(package)
    if spec is not None and spec.origin:
        site = Path(spec.origin).parent.parent
        found = sorted(site.glob(f"{package}-*.dist-info"))
        if len(found) == 1:
            return found[0].name[len(package) + 1:-len(".dist-info")]
    from importlib.metadata import version as installed

    return installed(package)


@functools.cache
def content_key(root: Path = PACKAGE_ROOT) -> str:
    """A hash of the text of the kernels' modules (:func:`kernel_sources`: relative path and
    bytes) and of the numba, llvmlite and Python versions: the same for a reinstall of the same
    source, different after any change of a kernel, of what a kernel uses, or of the compiler;
    a change elsewhere in vsctl (the command line, the report) keeps it."""
    import hashlib

    h = hashlib.blake2b(digest_size=10)
    h.update(f"numba {version('numba')}; llvmlite {version('llvmlite')}; "
             f"python {sys.version_info[:3]}; {sys.implementation.cache_tag}\n".encode())
    for path in kernel_sources(root):
        h.update(f"{path.relative_to(root).as_posix()}\0".encode())
        h.update(hashlib.blake2b(path.read_bytes(), digest_size=16).digest())
    return h.hexdigest()


def key_folder() -> Path:
    return cache_base() / content_key()


def _make_locator() -> type:
    from numba.core.caching import InTreeCacheLocator

    class ContentKeyedLocator(InTreeCacheLocator):
        """numba's cache locator for vsctl's kernels: the folder of :func:`key_folder`, one
        sub-folder per package of vsctl, and the content key as every index's freshness
        stamp (numba's own stamp is the file's: its modification time, or with newer numba
        its text). Functions outside vsctl are left to numba's next locator."""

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

    ContentKeyedLocator.__module__ = __name__
    return ContentKeyedLocator


def __getattr__(name: str) -> Any:
    """``ContentKeyedLocator``, made on first use: numba imports it by name (through
    ``NUMBA_CACHE_LOCATOR_CLASSES``) when it makes a kernel's cache, and it subclasses a locator
    of numba's, so this module does not import numba before :func:`set_up` has run."""
    if name == "ContentKeyedLocator":
        made = _make_locator()
        globals()[name] = made
        return made
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _say(text: str) -> None:
    click.echo(text, err=True)


def compile_once(echo: Callable[[str], None] | None = None) -> None:
    """Compile every kernel the commands use now if this source and compiler have never been
    compiled here (its folder lacks the marker), saying so on stderr; nothing otherwise, and
    nothing when the JIT is disabled or the cache folder cannot be written (the test session
    calls it first)."""
    say = echo or _say
    folder = key_folder()
    if not _jit_on() or (folder / COMPLETE).exists():
        return
    say(COMPILING)
    _complete(folder, time.perf_counter(), 0.0, say)


COMPILING = (f"vsctl: compiling vsctl's kernels, once: about {COMPILE_ESTIMATE_S} s "
             "(longer on a busy machine)")


def _jit_on() -> bool:
    return os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0")


def _complete(folder: Path, start: float, before_s: float, say: Callable[[str], None]) -> None:
    """The kernels not compiled yet, compiled (:func:`vsctl.warmup.warm_up`), and ``folder``
    marked complete; ``before_s``: compiling already done in this process, s."""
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
    say(f"vsctl: compiled in {seconds:.0f} s (kept in {folder})")


class _Compiles:
    """Watches numba compile in the program's process (numba's event API, ``numba:compile``)
    while the cache's folder lacks its marker: the first compile says so, once; at the end of
    the command :func:`finish_compiling` compiles what it did not need and marks the folder.
    A command that stops on bad input before it calls a kernel compiles nothing."""

    def __init__(self) -> None:
        self.depth = 0
        self.started: float | None = None
        self.seconds = 0.0  # top-level compiles so far

    def on_start(self, event: Any) -> None:
        if self.started is None:
            _say(COMPILING)
        if self.depth == 0:
            self.started = time.perf_counter()
        self.depth += 1

    def on_end(self, event: Any) -> None:
        self.depth -= 1
        if self.depth == 0 and self.started is not None:
            self.seconds += time.perf_counter() - self.started


_watch: _Compiles | None = None


def _watch_compiles() -> None:
    """Called at numba's first compiled call in the program's process (numba is imported)."""
    global _watch
    if _watch is not None or not _jit_on() or (key_folder() / COMPLETE).exists():
        return
    from numba.core import event

    listener = type("CompileListener", (_Compiles, event.Listener), {})()
    event.register("numba:compile", listener)  # type: ignore[no-untyped-call]
    _watch = listener


def finish_compiling() -> None:
    """At the end of a command that compiled kernels (the cache had none for this source): the
    rest compiled and the folder marked, so that the next command compiles nothing."""
    if _watch is not None and _watch.started is not None and _watch.depth == 0:
        _complete(key_folder(), time.perf_counter(), _watch.seconds, _say)
        _watch.started = None


BLAS = "scipy.linalg.cython_blas"


def load_blas_alone() -> ModuleType | None:
    """scipy's Cython BLAS extension (``scipy.linalg.cython_blas``) loaded on its own, without
    running ``scipy/linalg/__init__``; None (and nothing changed) if anything fails.

    numba's first compiled call (cached or not) imports ``numba.np.arraymath``, which asks at
    module level whether BLAS is there (``import scipy.linalg.cython_blas``). That import runs
    ``scipy.linalg``'s package first, which imports most of scipy.linalg and scipy's array-API
    layer, which no vsctl kernel needs. Found and loaded here the way the import system would
    (``PathFinder`` on scipy/linalg, the same extension file and loader) and registered under
    its full name, numba's import finds it in ``sys.modules``; numba's C helpers fetch the BLAS
    function pointers from that module object, so ``np.dot`` in compiled code calls the same
    BLAS (tests/test_jit.py)."""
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
    """Just before numba imports ``numba.np.arraymath`` (numba's first compiled call: a command
    that never calls a kernel does not pay for it): scipy's BLAS loaded alone
    (:func:`load_blas_alone`), and what is alive then — numpy's, numba's and scipy's modules,
    classes and functions, which live as long as the process — frozen out of the collector's
    generations (``gc.freeze``), so that its full collections no longer walk them. If
    ``scipy.linalg`` is imported later, makes ``scipy.linalg.cython_blas`` its attribute as the
    import system would have. Finds nothing itself."""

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
