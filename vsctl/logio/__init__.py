"""vsctl-log/1 input and output: the only code that touches MCAP."""

from vsctl.logio.reader import ChannelData, TrialLog, read_log
from vsctl.logio.writer import LogWriter, TrialMetadata, write_trial

__all__ = ["ChannelData", "LogWriter", "TrialLog", "TrialMetadata", "read_log", "write_trial"]
