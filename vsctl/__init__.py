"""vsctl: record, replay and analyse visual-servoing trials (vsctl-log/1)."""

__version__ = "0.1.0"
