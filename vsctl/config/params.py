"""The configuration's sections as the models' plain parameters, called at each source's edge
(the simulated rig, replay, the analyses' entry points): models/ never reads the TOML schema."""

from __future__ import annotations

from vsctl.config.schema import Camera, Friction, RigConfig, Robot, TaskCamera
from vsctl.models.arm import ArmParams
from vsctl.models.camera import CameraParams
from vsctl.models.lugre import LugreParams
from vsctl.models.sensors import DacParams


def arm_params_from_config(r: Robot) -> ArmParams:
    """Build :class:`ArmParams` from a ``[robot]`` configuration section."""
    return ArmParams(r.m[0], r.m[1], r.l[0], r.l[1], r.lc[0], r.lc[1],
                     r.inertia[0], r.inertia[1], r.plane == "vertical", r.gravity)


def camera_params_from_config(c: Camera | TaskCamera) -> CameraParams:
    """A ``[camera]`` (the plant's) or ``[task_camera]`` (the firmware's model) section."""
    return CameraParams(c.alpha, c.theta, c.beta[0], c.beta[1])


def lugre_params_from_config(f: Friction) -> tuple[LugreParams, LugreParams]:
    """Each joint's LuGre parameters from the ``[friction]`` section."""
    return (LugreParams(f.sigma0[0], f.sigma1[0], f.sigma2[0], f.fc[0], f.fs[0], f.vs[0]),
            LugreParams(f.sigma0[1], f.sigma1[1], f.sigma2[1], f.fc[1], f.fs[1], f.vs[1]))


def dac_params_from_config(config: RigConfig) -> DacParams:
    """The DAC's LSB (V), code range and each joint's V/N·m from ``[dac]``."""
    d = config.dac
    return DacParams(2.0 * d.full_scale_v / 2**d.bits, -(2 ** (d.bits - 1)),
                     2 ** (d.bits - 1) - 1, d.volts_per_nm)
