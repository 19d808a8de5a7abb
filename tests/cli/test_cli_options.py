"""Command-line options that work the same everywhere: -v before or after the subcommand, plain --help texts."""

from __future__ import annotations

import re

import pytest

from emato_sumo.cli.main import SUBCOMMANDS, build_parser, main


@pytest.mark.parametrize("argv", [
    ["-v", "validate", "s.yaml"], ["validate", "-v", "s.yaml"], ["validate", "s.yaml", "-v"], ["run", "s.yaml", "--set", "a=1", "--verbose"],
    ["networks", "build", "-v"], ["-v", "networks", "build"],
])
def test_verbose_anywhere(argv: list[str]) -> None:
    assert build_parser().parse_args(argv).verbose is True


@pytest.mark.parametrize("argv", [["validate", "s.yaml"], ["run", "s.yaml"], ["networks", "build"]])
def test_not_verbose_by_default(argv: list[str]) -> None:
    assert build_parser().parse_args(argv).verbose is False


@pytest.mark.parametrize("command", [[name] for name in SUBCOMMANDS if name != "networks"] + [["networks"], ["networks", "build"]])
def test_every_help_is_plain_text(command: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main([*command, "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert "``" not in out and not re.search(r":(func|mod|class|meth|data):", out), out
    assert "-h, --help" in out


def test_fit_help_describes_the_fit(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["fit", "--help"])
    out = capsys.readouterr().out
    assert "Fit the fuel polynomial" in out and "vehicle mass [kg]" in out and "-v, --verbose" in out


def test_the_commands_are_the_parsers_and_every_one_takes_verbose() -> None:
    from emato_sumo.cli.main import _first_positional, _subcommands

    parser = build_parser()
    assert tuple(_subcommands(parser)) == SUBCOMMANDS
    for name, command in _subcommands(parser).items():
        for leaf in _subcommands(command).values() or [command]:
            assert "-v" in leaf._option_string_actions, name
    # Option values are not positionals, whichever command's option it is.
    assert _first_positional(["--out", "results", "s.yaml"], parser) == 2
    assert _first_positional(["-v", "--select", "vehicle=truck", "report", "r/"], parser) == 3
