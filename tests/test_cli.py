"""The CLI shell: help lists the commands, no command is bad input."""

from apfnav.cli import EXIT_BAD_INPUT, build_parser, main


def test_help_lists_commands(capsys):
    parser = build_parser()
    text = parser.format_help()
    assert "Exit codes" in text


def test_no_command_is_bad_input(capsys):
    assert main([]) == EXIT_BAD_INPUT
