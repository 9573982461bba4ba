"""docs/cli.md's flags table is the one the click commands generate."""

from vsctl.cli.flags_doc import DOC, flags_table, render_doc


def test_the_flags_table_in_the_docs_matches_the_commands():
    text = DOC.read_text("utf-8")
    assert render_doc(text) == text, "run: python -m vsctl.cli.flags_doc"


def test_the_flags_table_lists_every_option_of_a_command():
    table = flags_table()
    section = table.split("### `vsctl velocity LOG`")[1].split("###")[0]
    for flag in ("-c, --config FILE", "--set KEY=VALUE", "-o, --output", "--json", "--force",
                 "-q, --quiet", "-v, --verbose", "--method"):
        assert flag in section, flag
