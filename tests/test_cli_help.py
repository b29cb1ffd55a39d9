"""The command line explains itself: every argument and flag has a help text, and each help points to docs/cli.md."""

import argparse

import pytest

from shiproute_jax.cli import COMMANDS, main
from shiproute_jax.cli.parser import build_parser


def _walk(parser, prefix="shiproute"):
    """``(where, action)`` for every action of ``parser`` and of its subcommands, except -h/--help."""
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        name = "/".join(action.option_strings) or action.dest
        yield f"{prefix} {name}", action
        if isinstance(action, argparse._SubParsersAction):
            for pseudo in action._choices_actions:
                yield f"{prefix} {pseudo.dest} (command)", pseudo
            for command, sub in action.choices.items():
                yield from _walk(sub, f"{prefix} {command}")


def _missing_help(parser) -> list[str]:
    return [
        where
        for where, action in _walk(parser)
        if not isinstance(action.help, str) or not action.help.strip() or action.help == argparse.SUPPRESS
    ]


def test_every_argument_and_flag_of_every_command_has_a_help_text():
    parser = build_parser()
    walked = [where for where, _ in _walk(parser)]
    for command in COMMANDS:  # the walk reaches every command and its arguments
        assert any(where.startswith(f"shiproute {command} ") for where in walked), command
    assert "shiproute solve scenario" in walked and "shiproute evaluate route" in walked
    assert _missing_help(parser) == []


def test_the_check_finds_an_option_without_help():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    sub.choices["solve"].add_argument("--undocumented")
    sub.choices["evaluate"].add_argument("--hidden", help=argparse.SUPPRESS)
    assert _missing_help(parser) == ["shiproute solve --undocumented", "shiproute evaluate --hidden"]


def test_every_help_text_expands():  # a stray % in a help text would break --help
    formatter = argparse.HelpFormatter("shiproute")
    for _, action in _walk(build_parser()):
        formatter._expand_help(action)


@pytest.mark.parametrize("command", [None, "solve", "sweep", "evaluate", "demo", "data", "data cut"])
def test_help_exits_0_and_points_to_the_docs(command, capsys):
    with pytest.raises(SystemExit) as stop:
        main((command.split() if command else []) + ["--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert "docs/cli.md" in out and "docs/scenario.md" in out


def test_demo_help_names_its_default_outputs(capsys):
    with pytest.raises(SystemExit):
        main(["demo", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "(default: demo_result.json)" in out and "(default: no map)" in out


def test_data_cut_help_gives_every_optional_flag_its_default(capsys):
    with pytest.raises(SystemExit):
        main(["data", "cut", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for flag, default in [
        ("--box", "(default: the whole extent)"),
        ("--margin", "(default: 0.25)"),
        ("--hours", "(default: every time)"),
        ("--start", "(default: the file's first time)"),
        ("--variables", "(default: all)"),
    ]:
        assert flag in out and default in out, flag
    assert "--out OUT required" in out.replace(":", "")
