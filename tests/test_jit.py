import os
import subprocess
import sys

from vsctl.jit import source_stamp


def test_the_cache_key_changes_when_any_module_changes(tmp_path):
    """A cached kernel that inlines another module's kernel must not outlive that module."""
    (tmp_path / "sub").mkdir()
    a, b = tmp_path / "a.py", tmp_path / "sub" / "b.py"
    a.write_text("x = 1\n")
    b.write_text("y = 2\n")
    first = source_stamp(str(tmp_path))
    assert source_stamp(str(tmp_path)) == first
    st = os.stat(b)
    os.utime(b, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    second = source_stamp(str(tmp_path))
    assert second != first
    (tmp_path / "notes.txt").write_text("not source")
    assert source_stamp(str(tmp_path)) == second


def test_kernels_are_cached_in_the_users_cache_directory(tmp_path):
    code = "import vsctl.jit, numba; print(numba.config.CACHE_DIR)"
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**env, "XDG_CACHE_HOME": str(tmp_path)}).stdout.strip()
    assert out.startswith(str(tmp_path / "vsctl" / "numba") + os.sep)
    mine = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, env={**env, "NUMBA_CACHE_DIR": str(tmp_path / "own")}
                          ).stdout.strip()
    assert mine.startswith(str(tmp_path / "own") + os.sep)


def _run(code: str, **env: str) -> list[str]:
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, check=True, env={**os.environ, **env})
    return done.stdout.split()


FIRST_CALL = """
import sys
import numpy as np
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


def test_with_the_jit_disabled_nothing_is_loaded_ahead():
    code = "import sys, vsctl.jit; print(any(type(f).__name__ == '_BlasFirst' " \
           "for f in sys.meta_path))"
    assert _run(code, NUMBA_DISABLE_JIT="1") == ["False"]
    assert _run(code) == ["True"]


def test_numbas_modules_are_left_out_of_the_collectors_full_passes():
    code = "import gc; n = gc.get_freeze_count(); import vsctl.jit; " \
           "print(n == 0, gc.get_freeze_count() > 20000)"
    assert _run(code) == ["True", "True"]
