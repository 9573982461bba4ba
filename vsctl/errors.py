"""The one error hierarchy of vsctl.

The command line catches :class:`VsctlError` only and prints one line
``vsctl: error: <message>``; anything else is a bug. Every error exits 2 (docs/cli.md: 1 is
kept for an analysis that says no, 3 for damaged input read in part).
"""


class VsctlError(Exception):
    """Base of every error vsctl reports to a user. ``exit_code`` is the process status."""

    exit_code = 2


class ConfigError(VsctlError):
    """A configuration file, a ``--set`` override or a configuration value is invalid."""


class LogError(VsctlError):
    """A log file is missing, empty, truncated beyond use, foreign, or lacks what is needed."""


class OutputExistsError(VsctlError):
    """An output file exists and ``--force`` was not given."""


class AnalysisError(VsctlError):
    """An analysis cannot produce a trustworthy answer from the data given."""
