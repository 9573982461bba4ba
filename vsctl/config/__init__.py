"""Rig configuration: schema, shipped defaults, loading and overrides."""

from vsctl.config.load import (
    config_from_table,
    config_to_table,
    default_config_text,
    load_config,
)
from vsctl.config.schema import RigConfig, n_rigid_parameters

__all__ = [
    "RigConfig",
    "config_from_table",
    "config_to_table",
    "default_config_text",
    "load_config",
    "n_rigid_parameters",
]
