"""vsctl: record, replay and analyse visual-servoing trials (vsctl-log/1)."""

import os

__version__ = "0.1.0"

# Compiled kernels (vsctl.jit) are cached in the user's cache directory, once per installed
# source: set before numba is first imported, and only when the user has not chosen a place.
if "NUMBA_CACHE_DIR" not in os.environ:
    _cache_home = os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache")
    os.environ["NUMBA_CACHE_DIR"] = os.path.join(_cache_home, "vsctl", "numba")
