"""Rig configuration: schema, shipped defaults, loading and overrides."""

from vsctl.config.load import (
    config_from_table,
    config_to_table,
    load_config,
)
from vsctl.config.schema import RigConfig

__all__ = [
    "RigConfig",
    "config_from_table",
    "config_to_table",
    "load_config",
]
