"""Command line: ``python -m emato_sumo SCENARIO.yaml`` and its subcommands.

Exit codes: 0 success, 1 failure while running (some run failed, or the disk is full), 2
invalid input (scenario, vehicle, cycle or profile file, command-line option, environment;
nothing was written), 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import filecmp
import logging
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from emato_sumo import __version__
from emato_sumo.core.io import DiskFull
from emato_sumo.core.phases import LOG_FORMAT
from emato_sumo.errors import InputError

if TYPE_CHECKING:
    from emato_sumo.study.scenario import ScenarioFile
    from emato_sumo.study.sweep import SweepResult

EXIT_FAILURE = 1
EXIT_INPUT = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as shells report it


def _add_verbose(parser: argparse.ArgumentParser, default: object = False) -> None:
    """``-v``: on the main parser (default False) and on every subcommand (no default, so that a
    ``-v`` before the subcommand is not reset by one that is absent after it)."""
    parser.add_argument("-v", "--verbose", action="store_true", default=default, help="log progress details")


def _add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario YAML file, or a study file listing scenario files")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="override a scenario value, parsed as YAML (repeatable), e.g. --set horizon_s=4 --set sweep.vehicle=[truck]",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m emato_sumo``."""
    parser = argparse.ArgumentParser(
        prog="python -m emato_sumo",
        description=(
            "EMATO trajectory optimisation co-simulated with SUMO. "
            "Run a scenario with `python -m emato_sumo SCENARIO.yaml` (short for `run`)."
        ),
    )
    parser.add_argument("--version", action="version", version=f"emato_sumo {__version__}")
    _add_verbose(parser)
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

    run = commands.add_parser("run", help="run a scenario (the default command)", description="Run a scenario and write its results.")
    _add_scenario_arguments(run)
    run.add_argument("--out", type=Path, help="results folder (default: the scenario's output.dir)")
    run.add_argument("--gui", action="store_true", help="show the runs in sumo-gui, one after another (needs a display)")
    run.add_argument("--jobs", type=int, default=None, metavar="N", help="local worker processes (default: the number of cores)")
    run.add_argument("--force", action="store_true", help="rerun runs whose results are already complete")
    run.add_argument("--executor", choices=("local", "dask"), default="local",
                     help="local processes (default) or a Dask cluster (one task per run; results are written here)")
    run.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="the Dask scheduler's address (with --executor dask)")
    run.add_argument("--wide", action="store_true", help="print every summary column (default: the essential ones, 100 characters wide)")

    validate = commands.add_parser(
        "validate",
        help="check a scenario file and print it fully resolved",
        description="Validate a scenario file and print every value, defaults included; exit 2 if it is invalid.",
    )
    _add_scenario_arguments(validate)

    networks = commands.add_parser("networks", help="SUMO networks with elevation", description="Build the standard SUMO networks.")
    network_commands = networks.add_subparsers(dest="network_command", metavar="ACTION", required=True)
    build = network_commands.add_parser(
        "build",
        help="(re)build networks/<road>_<profile>.net.xml for every road and named profile",
        description="Regenerate the standard networks with netconvert (byte-for-byte reproducible).",
    )
    build.add_argument("--out", type=Path, default=None, help="output folder (default: the project's networks/)")
    build.add_argument("--check", action="store_true", help="build into a temporary folder and compare with --out instead of writing")

    from emato_sumo.energy import command as fit_command
    from emato_sumo.energy import potential_command

    fit_command.add_parser(commands)
    report = commands.add_parser(
        "report",
        help="paper-style tables (CSV, Markdown) and figures (PNG) of a results folder",
        description="Tables and figures of whatever runs RESULTS_DIR holds; says which runs a table lacks.",
    )
    report.add_argument("results", type=Path, metavar="RESULTS_DIR", help="a results folder (e.g. results/ or results/acc_combined/)")
    report.add_argument("--out", type=Path, help="where to write the report (default: RESULTS_DIR/report)")
    report.add_argument("--select", action="append", default=[], metavar="COLUMN=VALUE",
                        help="choose the runs of the time-series figures (repeatable), e.g. --select vehicle=truck --select cycle=HWFET")
    potential_command.add_parser(commands)
    commands.add_parser("list", help="the shipped scenarios: name, kind, runs, description",
                        description="List the scenario and study files shipped with the package; run one by its name "
                                    "(python -m emato_sumo acc_hwfet) from any folder.")
    schema = commands.add_parser("schema", help="the JSON Schema of scenario and study files (for editors)",
                                 description="Write the JSON Schema of scenario and study files, for editors that check and complete "
                                             "YAML keys (see docs/scenarios.md).")
    schema.add_argument("-o", "--output", type=Path, metavar="FILE", help="write it to FILE (default: standard output)")
    for subparser in _parsers(parser):
        if subparser is not parser and not _subcommands(subparser):  # every command (networks: its actions)
            _add_verbose(subparser, default=argparse.SUPPRESS)
    return parser


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """The subcommands of ``parser`` by name (none for a command without them)."""
    return next((dict(a.choices) for a in parser._actions if isinstance(a, argparse._SubParsersAction)), {})


def _parsers(parser: argparse.ArgumentParser) -> Iterator[argparse.ArgumentParser]:
    """``parser`` and every subcommand's parser below it."""
    yield parser
    for subparser in _subcommands(parser).values():
        yield from _parsers(subparser)


def print_override_notes(files: Sequence[ScenarioFile]) -> None:
    """Print on stderr what ``files`` note about their overrides (a sweep replaced, a study-wide
    override not applied), one line per note naming the files it concerns."""
    concerned: dict[str, list[str]] = {}
    for loaded in files:
        for note in loaded.notes:
            concerned.setdefault(note, []).append(loaded.base.name)
    for note, names in concerned.items():
        print(f"note: {note} ({', '.join(names)})", file=sys.stderr)


def _validate(args: argparse.Namespace) -> int:
    from emato_sumo.study import scenario
    from emato_sumo.study.outputs import check_output_folders
    from emato_sumo.study.studies import load_study

    files = load_study(args.scenario, args.overrides)
    for loaded in files:
        check_output_folders(loaded)
        sys.stdout.write(scenario.dump_resolved(loaded))
    print_override_notes(files)
    return 0


def _run(args: argparse.Namespace) -> int:
    from emato_sumo.cli.console import print_results
    from emato_sumo.study.outputs import results_dir
    from emato_sumo.study.progress import SweepProgress
    from emato_sumo.study.studies import load_study
    from emato_sumo.study.sweep import run_sweep

    files = load_study(args.scenario, args.overrides)
    print_override_notes(files)
    if args.gui:
        from emato_sumo.cosim.session import check_display

        check_display()
    result = run_sweep(files, args.out, jobs=args.jobs, executor=args.executor, scheduler=args.scheduler, force=args.force,
                       gui=args.gui, listener=SweepProgress())
    for loaded in files:
        rows = result.summary[result.summary["scenario"] == loaded.base.name] if len(result.summary) else result.summary
        if len(rows):
            print_results(rows.reset_index(drop=True), loaded, results_dir(loaded, args.out), wide=args.wide)
    for failure in result.failures:
        where = "input error" if failure.input_error else f"traceback in {failure.error_file}"
        print(f"failed: {failure.scenario_name}/{failure.run_id}: {failure.message} ({where})", file=sys.stderr)
    return exit_status(result)


def exit_status(result: SweepResult) -> int:
    """0 when every run finished; 2 when runs met input errors and none wrote results in this
    call (nothing is written); else 1 (a run failed while others finished or failed otherwise)."""
    if not result.failures:
        return 0
    return EXIT_INPUT if not result.executed and all(f.input_error for f in result.failures) else EXIT_FAILURE


def _report(args: argparse.Namespace) -> int:
    from emato_sumo.report import write_report

    report = write_report(args.results, args.out, select=args.select)
    print(report.text())
    return 0


def _networks(args: argparse.Namespace) -> int:
    from emato_sumo.core.io import require_writable, scratch_dir
    from emato_sumo.world import network

    target = args.out or network.NETWORK_DIR
    if not args.check:
        require_writable(target, source=f"--out {target}")
        for path in network.build_standard_networks(target):
            print(path)
        return 0
    with scratch_dir("networks-check") as scratch:
        built = network.build_standard_networks(Path(scratch))
        different = [p.name for p in built if not (target / p.name).is_file() or not filecmp.cmp(p, target / p.name, shallow=False)]
    for name in different:
        print(f"differs or missing: {target / name}")
    print(f"{len(built) - len(different)} of {len(built)} networks in {target} are up to date")
    return EXIT_FAILURE if different else 0


def _fit(args: argparse.Namespace) -> int:
    from emato_sumo.energy import command as fit_command

    return fit_command.run(args)


def _png_potential(args: argparse.Namespace) -> int:
    from emato_sumo.energy import potential_command

    return potential_command.run(args)


def _list(args: argparse.Namespace) -> int:
    from emato_sumo.core.config import read_yaml
    from emato_sumo.study.shipped import description, shipped
    from emato_sumo.study.studies import STUDY_KEY, load_study

    rows, unloadable = [], {}
    for name, path in shipped().items():
        data = read_yaml(path, what="scenario file")
        kind = "study" if STUDY_KEY in data else str(data.get("kind"))
        try:
            runs = str(sum(len(f.runs) for f in load_study(path)))
        except InputError as exc:
            runs, unloadable[name] = "?", exc.reason
        rows.append((name, kind, runs, description(path)))
    widths = [max(len(row[i]) for row in [("name", "kind", "runs", "")] + rows) for i in range(3)]
    for row in [("name", "kind", "runs", "description")] + rows:
        print(f"{row[0]:<{widths[0]}}  {row[1]:<{widths[1]}}  {row[2]:>{widths[2]}}  {row[3]}".rstrip())
    if unloadable:
        print(f"note: the runs of {', '.join(unloadable)} cannot be counted here: {next(iter(unloadable.values()))}")
    return 0


def _schema(args: argparse.Namespace) -> int:
    import json

    from emato_sumo.cli.json_schema import file_schema

    text = json.dumps(file_schema(), indent=2) + "\n"
    if args.output is None:
        sys.stdout.write(text)
        return 0
    from emato_sumo.core.io import require_writable, write_text_atomic

    require_writable(args.output.parent, source=f"--output {args.output}")
    print(write_text_atomic(text, args.output))
    return 0


HANDLERS = {"run": _run, "validate": _validate, "networks": _networks, "fit": _fit, "report": _report, "png-potential": _png_potential,
            "list": _list, "schema": _schema}
SUBCOMMANDS = tuple(HANDLERS)  # the parser's commands, in its order


def _first_positional(argv: list[str], parser: argparse.ArgumentParser) -> int | None:
    """Index of the first argument that is neither an option nor an option's value (an option
    of any of ``parser``'s commands that takes one)."""
    takes_value = {option for command in _parsers(parser) for action in command._actions if action.nargs != 0
                   for option in action.option_strings}
    skip = False
    for index, arg in enumerate(argv):
        if skip:
            skip = False
        elif arg in takes_value:
            skip = True
        elif not arg.startswith("-"):
            return index
    return None


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    position = _first_positional(argv, parser)
    if position is not None and argv[position] not in SUBCOMMANDS:
        argv.insert(position, "run")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format=LOG_FORMAT)
    if args.command is None:
        parser.print_help()
        return EXIT_INPUT
    try:
        return HANDLERS[args.command](args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except DiskFull as exc:
        print(f"error: {exc}; the runs already finished are in place: free space (or choose another --out) and run the "
              "same command again", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt as exc:
        print(f"interrupted: {_interrupted(args.command, exc)}", file=sys.stderr)
        return EXIT_INTERRUPTED


def _interrupted(command: str, exc: KeyboardInterrupt) -> str:
    """What was stopped: a sweep's runs (:class:`~emato_sumo.study.sweep.SweepInterrupted`), else the command."""
    if command == "run":
        from emato_sumo.study.sweep import SweepInterrupted

        if isinstance(exc, SweepInterrupted):
            return str(exc)
        return "stopped (no run was under way)"
    return f"stopped {command}"


if __name__ == "__main__":
    sys.exit(main())
