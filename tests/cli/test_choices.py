"""The choices the command line offers without importing the library are the library's."""

from vsctl.cli import common


def test_each_choice_list_equals_its_source_in_the_library():
    from vsctl.analysis.velocity import METHODS
    from vsctl.control.trial import EXPERIMENTS
    from vsctl.sweep.batch import COMMANDS

    assert common.EXPERIMENTS == EXPERIMENTS
    assert common.VELOCITY_METHODS == METHODS
    assert common.BATCH_COMMANDS == COMMANDS
