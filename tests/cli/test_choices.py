"""The choices the command line offers without importing the library are the library's."""

from vsctl.cli import choices


def test_each_choice_list_equals_its_source_in_the_library():
    from vsctl.analysis.velocity import METHODS
    from vsctl.control.trial import EXPERIMENTS
    from vsctl.sweep.batch import COMMANDS

    assert choices.EXPERIMENTS == EXPERIMENTS
    assert choices.VELOCITY_METHODS == METHODS
    assert choices.BATCH_COMMANDS == COMMANDS
