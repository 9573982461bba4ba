"""The fixed choices the command line offers, kept here so that ``--help`` does not import the
library that defines them (tests/cli/test_choices.py holds each equal to its source)."""

# vsctl.control.trial.EXPERIMENTS
EXPERIMENTS = ("visual-servo", "friction-sweep", "presliding", "bristle", "pd-hold")
# vsctl.analysis.velocity.METHODS
VELOCITY_METHODS = ("rig", "zero-phase", "kalman", "savgol")
# vsctl.sweep.batch.COMMANDS
BATCH_COMMANDS = ("info", "identify-friction", "check-sliding", "replay")
