"""Compile (or load from the cache) every kernel the commands use, for the argument types they
use: once after installing, or before timed work (the test session does it first). Kept apart
from :mod:`vsctl.jit`, which every kernel module imports, so that ``jit`` imports none of them.
"""

from __future__ import annotations


def warm_up() -> None:
    """Compile (or load from the cache) the kernels the commands use (see the module's
    docstring)."""
    import io

    import numpy as np

    from vsctl.analysis.friction.joint_sim import simulate_joint, simulate_joint_sens
    from vsctl.config import load_config
    from vsctl.config.params import arm_params_from_config, lugre_params_from_config
    from vsctl.control import sosm
    from vsctl.control import sosm_kernel as K
    from vsctl.control.trial import make_controller
    from vsctl.logio import schemas as S
    from vsctl.logio.writer import LogWriter, TrialMetadata
    from vsctl.models.lugre import (
        friction_force,
        steady_friction_array,
        step_z,
        stribeck_array,
        stribeck_g,
    )
    from vsctl.riglink.protocol import BlockEncoder
    from vsctl.sim import loop
    from vsctl.sim.log_blocks import trial_blocks
    from vsctl.sim.plant import Plant, PlantState, substeps
    from vsctl.sim.rig import simulate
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
    stribeck_array(p.fc, p.fs, p.vs, np.zeros(2))
    steady_friction_array(p.sigma2, p.fc, p.fs, p.vs, np.zeros(2))
    warm_up_reader()
    q = np.cumsum(np.full((8, 2), 1e-3), axis=0)
    rig_velocity(rig_filter(2, 20.0, 1000.0), q)
    kalman_rts(q, 1000.0)
    # the compiled trial loop (:func:`vsctl.sim.loop.run_block`; the visual servo's runs in
    # the writer's trial below) and open-loop replay (:func:`vsctl.sim.loop.replay_block`)
    for _ in simulate(config, 0.003, make_controller(config, "pd-hold")):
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
    # the bulk writer's kernels (:mod:`vsctl.logio.bulk_kernels`) and the simulated rig's
    # block encoder, which packs with them, on a few ticks
    writer = LogWriter(io.BytesIO(), TrialMetadata("visual-servo", "sim", "", {}, started_at_ns=1),
                       topics=tuple(S.SCHEMAS))
    encoder = BlockEncoder()
    for block in trial_blocks(config, 0.003):
        writer.take(block)
        encoder.encode(block)
    writer.finish()
    # the friction identification's joint simulator and its sensitivities
    simulate_joint(p, 0.1, np.zeros(2), 1e-3, 0.0, substeps=2)
    simulate_joint_sens(p, 0.1, np.zeros(2), 1e-3, 0.0, 0.0, substeps=2)


def warm_up_reader() -> None:
    """The reader's kernels (:mod:`vsctl.logio.kernels`) for the argument types it uses."""
    import numpy as np

    from vsctl.logio.columns import compiled_columns
    from vsctl.logio.kernels import MESSAGE_OPCODE, frame_messages

    record = bytes([MESSAGE_OPCODE]) + (22 + 2).to_bytes(8, "little") + bytes(22) + b"{}"
    z = [np.empty(2, dtype=np.int64) for _ in range(6)]
    frame_messages(np.frombuffer(record, dtype=np.uint8), *z)
    compiled_columns("/rig/encoder", [b'{"tick":0,"t":0.0,"counts":[0,0],"q":[0.5,0.0],'
                                      b'"qd":[0.0,-1e-300]}'])
