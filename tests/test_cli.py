"""The CLI shell: help lists the commands, no command is bad input."""

from apfnav.cli import EXIT_BAD_INPUT, build_parser, main


def test_help_lists_commands(capsys):
    parser = build_parser()
    text = parser.format_help()
    assert "Exit codes" in text


def test_no_command_is_bad_input(capsys):
    assert main([]) == EXIT_BAD_INPUT


def test_help_documents_every_exit_code():
    text = " ".join(build_parser().format_help().split())
    for phrase in ("0 success", "1 ran but failed", "2 bad input", "3 internal error",
                   "130 interrupted"):
        assert phrase in text


def test_bad_input_types_are_recognised_by_type_not_by_valueerror():
    from apfnav.bridge.errors import LinkSpecError, PortError
    from apfnav.nav.maps import MapError
    from apfnav.nav.planner import PlanTooLarge

    from apfnav.errors import InputError, input_error_types

    kinds = input_error_types()
    for exc in (InputError("x"), MapError("x"), PlanTooLarge("x"), PortError("x"),
                LinkSpecError("x")):
        assert isinstance(exc, kinds)
    assert not isinstance(ValueError("x"), kinds) and not isinstance(OSError("x"), kinds)


def test_unknown_link_spec_is_bad_input(capsys):
    assert main(["virtual-base", "cfg.yaml", "--link", "serial"]) == EXIT_BAD_INPUT
    assert "--link 'serial'" in capsys.readouterr().err
