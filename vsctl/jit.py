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


def warm_up() -> None:
    """Compile (or load from the cache) the kernels the commands use, for the argument types
    they use: once after installing, or before timed work (the test session does it first)."""
    import numpy as np

    from vsctl.config import load_config
    from vsctl.models.arm import arm_params_from_config
    from vsctl.models.lugre import (
        friction_force,
        lugre_params_from_config,
        steady_friction_array,
        steady_state_friction,
        step_z,
        stribeck_array,
        stribeck_g,
    )
    from vsctl.sim.plant import Plant, PlantState, substeps
    from vsctl.velocity.offline import kalman_rts
    from vsctl.velocity.rig import rig_filter, rig_velocity

    config = load_config()
    plant = Plant(arm_params_from_config(config.robot), lugre_params_from_config(config.friction))
    p = plant.friction[0]
    substeps(plant, PlantState((0.0, 1.0), (0.1, 0.0), (0.0, 0.0)), (0.1, 0.0), 1e-4, 2)
    for v in (0.1, 0.0):
        stribeck_g(p, v)
        friction_force(p, 0.0, v)
        step_z(p, 0.0, v, 1e-4)
        steady_state_friction(p, v)
    stribeck_array(p.fc, p.fs, p.vs, np.zeros(2))
    steady_friction_array(p.sigma2, p.fc, p.fs, p.vs, np.zeros(2))
    from vsctl.logio import kernels as reader_kernels

    reader_kernels.warm_up()
    q = np.cumsum(np.full((8, 2), 1e-3), axis=0)
    rig_velocity(rig_filter(2, 20.0, 1000.0), q)
    kalman_rts(q, 1000.0)
    warm_up_loops(config)


def warm_up_loops(config: Any) -> None:
    """The compiled trial loop (:func:`vsctl.sim.loop.run_block`, both controller kinds) and
    open-loop replay (:func:`vsctl.sim.loop.replay_block`), on a few ticks."""
    import numpy as np

    from vsctl.control import sosm
    from vsctl.control import sosm_kernel as K
    from vsctl.control.trial import make_controller
    from vsctl.sim import loop
    from vsctl.sim.rig import simulate

    for experiment in ("visual-servo", "pd-hold"):
        for _ in simulate(config, 0.003, make_controller(config, experiment)):
            pass
    params = sosm.controller_params(config)
    n = 2
    loop.replay_block(sosm.controller_vector(params),
                      sosm.state_vector(sosm.initial_state(params)),
                      np.zeros((2, K.MAX_THETA)), 1000.0, np.ones(7), np.zeros(n),
                      np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n, dtype=np.bool_),
                      np.zeros((n, 2)), np.zeros(n, dtype=np.bool_), np.zeros(n),
                      np.zeros((n, K.O_SIZE)), np.zeros((n, 2)),
                      np.zeros((n, 2), dtype=np.int64))
