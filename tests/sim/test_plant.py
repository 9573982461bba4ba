import os
import subprocess
import sys

import numpy as np

from vsctl.config import load_config
from vsctl.config.params import arm_params_from_config, lugre_params_from_config
from vsctl.models.arm import forward_dynamics
from vsctl.models.lugre import friction_force, step_z
from vsctl.sim.plant import Plant, PlantState, substeps


def _plant(vertical: bool = False) -> Plant:
    c = load_config(overrides=['robot.plane="vertical"'] if vertical else [])
    return Plant(arm_params_from_config(c.robot), lugre_params_from_config(c.friction))


def plant_substep(plant: Plant, s: PlantState, tau: tuple[float, float], h: float
                  ) -> PlantState:
    """The reference step: the plant h seconds on under the motor torque tau (N·m), written
    with the model kernels (eq. 1, 35) — velocity first, then position with the new velocity,
    then the exact bristle update at the new velocity."""
    f1 = friction_force(plant.friction[0], s.z[0], s.qd[0])
    f2 = friction_force(plant.friction[1], s.z[1], s.qd[1])
    acc = forward_dynamics(plant.arm, s.q, s.qd, (tau[0] - f1, tau[1] - f2))
    v1 = s.qd[0] + h * acc[0]
    v2 = s.qd[1] + h * acc[1]
    return PlantState((s.q[0] + h * v1, s.q[1] + h * v2), (v1, v2),
                      (step_z(plant.friction[0], s.z[0], v1, h),
                       step_z(plant.friction[1], s.z[1], v2, h)))


def test_fused_substeps_equal_the_reference_step():
    for vertical in (False, True):
        plant = _plant(vertical)
        s_ref = s_fast = PlantState((0.1, 1.0), (0.3, -0.2), (0.001, -0.002))
        for k in range(50):
            tau = (0.4 * np.sin(k / 7), -0.1 * np.cos(k / 5))
            for _ in range(10):
                s_ref = plant_substep(plant, s_ref, tau, 1e-4)
            s_fast = substeps(plant, s_fast, tau, 1e-4, 10)
        assert np.allclose(np.concatenate(s_ref), np.concatenate(s_fast), rtol=1e-12, atol=1e-15)


def test_the_default_step_has_converged():
    """100 µs against 25 µs over 2 s of a stick-slip prone torque profile."""
    plant = _plant()
    coarse = fine = PlantState((0.0, 1.0), (0.0, 0.0), (0.0, 0.0))
    for k in range(2000):
        tau = (0.6 * np.sin(2 * np.pi * k / 1000), 0.25 * np.sin(2 * np.pi * k / 700))
        coarse = substeps(plant, coarse, tau, 1e-4, 10)
        fine = substeps(plant, fine, tau, 2.5e-5, 40)
    assert np.allclose(coarse.q, fine.q, atol=2e-4)  # well below one encoder count (7.7e-4)


def test_static_friction_holds_the_arm_below_breakaway():
    """Below Coulomb friction the joint only creeps by pre-sliding (LuGre's bristles, a few
    Fs/σ0) and comes to rest; above static friction it slides away."""
    plant = _plant()
    p1 = plant.friction[0]
    held = slid = PlantState((0.0, 1.0), (0.0, 0.0), (0.0, 0.0))
    for _ in range(2000):
        held = substeps(plant, held, (0.8 * p1.fc, 0.0), 1e-4, 10)
        slid = substeps(plant, slid, (1.5 * p1.fs, 0.0), 1e-4, 10)
    assert abs(held.q[0]) < 5 * p1.fs / p1.sigma0
    assert abs(held.qd[0]) < 0.01
    assert slid.q[0] > 50 * p1.fs / p1.sigma0


# The plant's state after 3 s of a fixed torque profile (below), from (0.1, 1.0) at rest, as the
# pure-Python substeps computed it before they were compiled (float.hex: every bit pinned).
PINNED = {
    False: ['0x1.6d8e19a2bc9e9p-4', '0x1.0a1a625c3386cp+0', '-0x1.0f164eb756dadp-3',
            '0x1.13d58757947dcp-2', '-0x1.cad92248ae8b7p-9', '0x1.eb632363850f5p-9'],
    True: ['-0x1.c90f68d054e80p-1', '0x1.0a8339719d6d6p-2', '0x1.c3c0d8a18a114p+0',
           '0x1.3bd11448d91aap+0', '0x1.cac083126e974p-9', '0x1.eb851eb851eacp-9'],
}

PINNED_RUN = """
import numpy as np
from vsctl.config import load_config
from vsctl.config.params import arm_params_from_config, lugre_params_from_config
from vsctl.sim.plant import Plant, PlantState, substeps
for vertical in (False, True):
    c = load_config(overrides=['robot.plane="vertical"'] if vertical else [])
    plant = Plant(arm_params_from_config(c.robot), lugre_params_from_config(c.friction))
    s = PlantState((0.1, 1.0), (0.0, 0.0), (0.0, 0.0))
    for k in range(3000):
        tau = (0.6 * np.sin(2 * np.pi * k / 1000) + 0.01 * np.cos(k / 3),
               0.25 * np.sin(2 * np.pi * k / 700))
        s = substeps(plant, s, tau, 1e-4, 10)
    print(vertical, *[float(x).hex() for x in np.concatenate(s)])
"""


def _pinned_run(env: dict[str, str]) -> dict[bool, list[str]]:
    out = subprocess.run([sys.executable, "-c", PINNED_RUN], env={**os.environ, **env},
                         capture_output=True, text=True, check=True).stdout
    return {line.split()[0] == "True": line.split()[1:] for line in out.splitlines()}


def test_compiled_substeps_reproduce_the_python_plant_bit_for_bit():
    assert _pinned_run({}) == PINNED


def test_the_plant_gives_the_same_bits_with_the_jit_disabled():
    assert _pinned_run({"NUMBA_DISABLE_JIT": "1"}) == PINNED
