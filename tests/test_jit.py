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
