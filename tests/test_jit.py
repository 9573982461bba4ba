"""The kernels' compile cache and what the vsctl program does to its own process for speed
(vsctl.cli.speedups): none of it at import."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import vsctl
from vsctl.cli import speedups

VSCTL = Path(vsctl.__file__).parent

UNTOUCHED = """
import gc, importlib, os, pkgutil, sys
import numba, numpy
before = (dict(os.environ), list(sys.meta_path), gc.isenabled(), gc.get_freeze_count(),
          gc.get_threshold(), numba.config.CACHE_DIR, numba.config.CACHE_LOCATOR_CLASSES)
modules = set(sys.modules)
import vsctl
for m in pkgutil.walk_packages(vsctl.__path__, "vsctl."):
    importlib.import_module(m.name)
from vsctl.models.lugre import stribeck
stribeck(1.0, 2.0, 0.1, 0.05)  # numba's first compiled call (its own imports follow)
after = (dict(os.environ), list(sys.meta_path), gc.isenabled(), gc.get_freeze_count(),
         gc.get_threshold(), numba.config.CACHE_DIR, numba.config.CACHE_LOCATOR_CLASSES)
names = ("os.environ", "sys.meta_path", "gc.isenabled", "gc.get_freeze_count",
         "gc.get_threshold", "numba.config.CACHE_DIR", "numba.config.CACHE_LOCATOR_CLASSES")
changed = [n for n, a, b in zip(names, before, after) if a != b]
# a module imported the normal way has its parent package imported
orphans = [m for m in set(sys.modules) - modules
           if "." in m and m.rpartition(".")[0] not in sys.modules]
print("changed:", changed, "orphans:", sorted(orphans))
"""


def test_importing_vsctl_changes_nothing_outside_vsctl():
    """Every module of vsctl imported and a kernel called: the environment, the import hooks,
    the collector's state and numba's cache settings are as they were, and every module that
    came in was imported the normal way (no module registered by hand)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_CACHE")}
    done = subprocess.run([sys.executable, "-c", UNTOUCHED], capture_output=True, text=True,
                          timeout=600, env=env)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split("\n")[-2] == "changed: [] orphans: []"


def _copy_vsctl(to: Path, mtime: float) -> Path:
    """vsctl's source installed at ``to`` (as pip would: new paths, new modification times)."""
    shutil.copytree(VSCTL, to / "vsctl", ignore=shutil.ignore_patterns("__pycache__"))
    for path in (to / "vsctl").rglob("*.py"):
        os.utime(path, (mtime, mtime))
    return to


CALL = """
from vsctl.cli import speedups
speedups.set_up()
from vsctl.models.lugre import stribeck
stribeck(1.0, 2.0, 0.1, 0.05)
print(stribeck.stats.cache_hits[stribeck.signatures[0]], speedups.content_key())
"""


def test_a_reinstall_of_the_same_source_keeps_the_compiled_kernels(tmp_path):
    """The same source at another path with other modification times (pip install . then
    pip install -e .) loads the kernels the first install compiled."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")
    runs = []
    for name, mtime in (("first", 1.7e9), ("second", 1.8e9)):
        root = _copy_vsctl(tmp_path / name, mtime)
        done = subprocess.run([sys.executable, "-c", CALL], capture_output=True, text=True,
                              timeout=600, env={**env, "PYTHONPATH": str(root)},
                              cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        runs.append(done.stdout.split())
    assert runs[0][0] == "0" and runs[1][0] == "1", runs  # compiled, then loaded
    assert runs[0][1] == runs[1][1]
    assert (tmp_path / "cache" / runs[0][1] / "vsctl.models").is_dir()


def test_the_key_follows_the_kernels_text_not_file_stamps(tmp_path):
    root = _copy_vsctl(tmp_path, 1.7e9) / "vsctl"
    key = speedups.content_key.__wrapped__
    first = key(root)
    for path in root.rglob("*.py"):
        os.utime(path, (1.9e9, 1.9e9))
    assert key(root) == first  # new stamps, same text
    main = root / "cli" / "main.py"
    main.write_text(main.read_text() + "# a comment\n")
    assert key(root) == first  # the command line is no kernel's
    schema = root / "config" / "schema.py"  # the kernels' parameters are read from it
    schema.write_text(schema.read_text() + "# a comment\n")
    second = key(root)
    assert second != first
    lugre = root / "models" / "lugre.py"
    lugre.write_text(lugre.read_text().replace("return fc + (fs - fc)", "return fc + (fs - fc)"
                                               " * 1.0", 1))
    assert key(root) != second
    sources = {p.relative_to(root).as_posix() for p in speedups.kernel_sources(root)}
    assert {"jit.py", "models/lugre.py", "sim/plant.py", "logio/kernels.py"} <= sources
    assert not any(s.startswith(("cli/", "report/")) for s in sources)


COMPILE_ONCE = """
import sys
from vsctl.cli import speedups
speedups.set_up()
import vsctl.warmup
vsctl.warmup.warm_up = lambda: print("warm_up", file=sys.stderr)
speedups.compile_once()
speedups.compile_once()
"""


def test_the_first_command_says_it_compiles_once(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["NUMBA_CACHE_DIR"] = str(tmp_path)
    lines = []
    for _ in range(2):
        done = subprocess.run([sys.executable, "-c", COMPILE_ONCE], capture_output=True,
                              text=True, timeout=300, env=env, check=True)
        lines.append(done.stderr.splitlines())
    assert lines[0][0] == speedups.COMPILING
    assert lines[0][0].startswith("vsctl: compiling vsctl's kernels, once: about ")
    assert lines[0][1] == "warm_up" and lines[0][2].startswith("vsctl: compiled in ")
    assert len(lines[0]) == 3 and lines[1] == []


def _run(code: str, **env: str) -> list[str]:
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, check=True, env={**os.environ, **env})
    return done.stdout.split()


FIRST_CALL = """
import sys
import numpy as np
from vsctl.cli import speedups
speedups.set_up()
import vsctl.jit
from vsctl.logio.kernels import frame_messages, MESSAGE_OPCODE
record = bytes([MESSAGE_OPCODE]) + (22 + 2).to_bytes(8, "little") + bytes(22) + b"{}"
z = [np.empty(2, dtype=np.int64) for _ in range(6)]
status, n, _ = frame_messages(np.frombuffer(record, dtype=np.uint8), *z)
import numba.np.arraymath
blas = sys.modules["scipy.linalg.cython_blas"]
print(status, n, "scipy.linalg" in sys.modules, numba.np.arraymath._HAVE_BLAS,
      blas.__file__.endswith(".so") and "dgemm" in blas.__pyx_capi__)
"""


def test_a_cached_kernel_loads_without_importing_scipy_linalg():
    """numba's first call finds scipy's BLAS extension loaded on its own: the kernel runs,
    numba sees BLAS, and scipy.linalg's package was never imported."""
    assert _run(FIRST_CALL) == ["0", "1", "False", "True", "True"]


NP_DOT = """
import sys
import numba
import numpy as np
from vsctl.cli import speedups
speedups.set_up()
import vsctl.jit

@numba.njit
def products(a, b, x):
    return np.dot(a, b), np.dot(a, x), np.dot(x, x)

rng = np.random.default_rng(3)
a, b, x = rng.normal(size=(40, 30)), rng.normal(size=(30, 20)), rng.normal(size=30)
ab, ax, xx = products(a, b, x)
linalg_then = "scipy.linalg" in sys.modules
import scipy.linalg
blas = sys.modules["scipy.linalg.cython_blas"]
print(linalg_then, np.allclose(ab, a @ b, rtol=1e-13, atol=1e-13),
      np.allclose(ax, a @ x, rtol=1e-13, atol=1e-13), np.isclose(xx, x @ x, rtol=1e-13),
      scipy.linalg.cython_blas is blas, float(scipy.linalg.solve([[2.0]], [1.0])[0]))
"""


def test_np_dot_in_compiled_code_calls_blas_through_the_module_loaded_alone():
    """np.dot in an njit function (BLAS dgemm, dgemv, ddot through numba's helpers) gives
    numpy's products; scipy.linalg imported afterwards works and holds the same extension."""
    assert _run(NP_DOT) == ["False", "True", "True", "True", "True", "0.5"]


FAILING = """
import importlib.util
def broken(spec):  # the import system's own imports do not call this name
    raise ImportError("cannot load " + spec.name)
importlib.util.module_from_spec = broken
""" + FIRST_CALL


def test_if_loading_blas_alone_fails_numba_imports_scipy_linalg_as_before():
    assert _run(FAILING) == ["0", "1", "True", "True", "True"]


FIRST_COMMAND = """
import sys
from vsctl.cli import speedups
speedups.set_up()
import vsctl.warmup
vsctl.warmup.warm_up = lambda: print("warm_up", file=sys.stderr)
from vsctl.models.lugre import stribeck
stribeck(1.0, 2.0, 0.1, 0.05)
stribeck(1.0, 2.0, 0.1, 0.06)
print("the command's output", file=sys.stderr)
speedups.finish_compiling()
"""


def test_the_first_command_that_compiles_says_so_once_and_compiles_the_rest_at_its_end(
        tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["NUMBA_CACHE_DIR"] = str(tmp_path)
    runs = [subprocess.run([sys.executable, "-c", FIRST_COMMAND], capture_output=True,
                           text=True, timeout=300, env=env, check=True).stderr.splitlines()
            for _ in range(2)]
    assert runs[0][:3] == [speedups.COMPILING, "the command's output", "warm_up"]
    assert runs[0][3].startswith("vsctl: compiled in ") and len(runs[0]) == 4
    assert runs[1] == ["the command's output"]  # marked: nothing said, nothing compiled


def test_a_mistake_before_any_kernel_compiles_nothing(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["NUMBA_CACHE_DIR"] = str(tmp_path)
    done = subprocess.run([sys.executable, "-c", "from vsctl.cli.main import program; "
                           "program()", "simulate", "--set", "controler.kd=1", "-o",
                           str(tmp_path / "x.mcap")], capture_output=True, text=True,
                          timeout=300, env=env)
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert not list(tmp_path.rglob("*.nbi"))


def test_with_the_jit_disabled_nothing_is_loaded_ahead():
    code = "import sys; from vsctl.cli import speedups; speedups.set_up(); " \
           "print(any(type(f).__name__ == '_BlasFirst' for f in sys.meta_path))"
    assert _run(code, NUMBA_DISABLE_JIT="1") == ["False"]
    assert _run(code) == ["True"]


def test_the_program_freezes_numbas_modules_out_of_the_collectors_full_passes():
    code = "import gc; n = gc.get_freeze_count(); from vsctl.cli import speedups; " \
           "speedups.set_up(); from vsctl.models.lugre import stribeck; " \
           "stribeck(1.0, 2.0, 0.1, 0.05); print(n == 0, gc.get_freeze_count() > 20000)"
    assert _run(code) == ["True", "True"]


def test_the_program_compiles_the_rest_after_a_command_that_did_its_work(monkeypatch, capsys):
    """exit 0, 1 or 3 (the command did its work; the analysis may say no): the rest compiled;
    an error or an interruption: nothing more; Ctrl-C while compiling the rest: exit 130."""
    import pytest

    from vsctl.cli import main

    finished = []
    monkeypatch.setattr(speedups, "set_up", lambda: None)
    monkeypatch.setattr(speedups, "finish_compiling", lambda: finished.append(True))
    for code, finishes in ((0, True), (1, True), (3, True), (2, False), (130, False)):
        finished.clear()
        monkeypatch.setattr(main, "main", lambda code=code: sys.exit(code))
        with pytest.raises(SystemExit) as stop:
            main.program()
        assert (stop.value.code, finished) == (code, [True] if finishes else [])

    def interrupted() -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(main, "main", lambda: sys.exit(0))
    monkeypatch.setattr(speedups, "finish_compiling", interrupted)
    with pytest.raises(SystemExit) as stop:
        main.program()
    assert stop.value.code == 130
    assert capsys.readouterr().err == "vsctl: interrupted\n"


def test_a_file_system_error_while_compiling_the_rest_is_one_error_line(monkeypatch, capsys):
    """The rest is compiled under the command's error handling: a full disk there is one
    ``vsctl: error:`` line and exit 2, not a traceback; a closed pipe still exits 0."""
    import errno

    import pytest

    from vsctl.cli import main

    def full() -> None:
        raise OSError(errno.ENOSPC, "No space left on device", "/cache/vsctl/numba/key")

    def closed() -> None:
        raise BrokenPipeError

    monkeypatch.setattr(speedups, "set_up", lambda: None)
    monkeypatch.setattr(main, "main", lambda: sys.exit(0))
    for fails, code, err in ((full, 2, "vsctl: error: /cache/vsctl/numba/key: No space left on "
                              "device\n"), (closed, 0, "")):
        monkeypatch.setattr(speedups, "finish_compiling", fails)
        with pytest.raises(SystemExit) as stop:
            main.program()
        assert (stop.value.code, capsys.readouterr().err) == (code, err)
