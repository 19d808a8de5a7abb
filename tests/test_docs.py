"""The documentation: the generated references are current, the commands and examples of the README and
the guides in docs/ are real, their links lead somewhere."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
import yaml
from pydantic import BaseModel

import emato_sumo
from emato_sumo.cli import schema_docs
from emato_sumo.cli.main import SUBCOMMANDS, _first_positional, _subcommands, build_parser
from emato_sumo.core.config import schema_root
from emato_sumo.kinds import KINDS
from emato_sumo.metrics.records import SUMMARY_COLUMNS, TIMESERIES_COLUMNS
from emato_sumo.planning.solver.solver_settings import SolverSettings
from emato_sumo.study.scenario import Output
from emato_sumo.world.vehicles import VehicleModel

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
DOCS = {path.relative_to(ROOT).as_posix(): path.read_text() for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]}
"""The README and every page under docs/, by path."""
GUIDES = ("usage.md", "scenario_files.md", "planners.md", "fuel.md", "world.md")
"""The guides the README's sections moved to (each starts with a contents line)."""
RANGES_GUIDE = DOCS["docs/scenario_files.md"]


def test_the_generated_references_are_up_to_date(tmp_path: Path) -> None:
    assert schema_docs.main(["--check"]) == 0, "regenerate with: python -m emato_sumo.cli.schema_docs"
    assert schema_docs.RANGES_GUIDE == ROOT / "docs" / "scenario_files.md"
    stale = tmp_path / "scenario_files.md"
    stale.write_text(RANGES_GUIDE.replace("`horizon_s` (0, 60]", "`horizon_s` (0, 99]"))
    assert schema_docs.main(["--check", "--out", str(ROOT / "docs"), "--guide", str(stale)]) == 1
    assert schema_docs.main(["--out", str(tmp_path), "--guide", str(stale)]) == 0
    for name in schema_docs.GENERATED:
        assert (tmp_path / name).read_text() == (ROOT / "docs" / name).read_text()
    assert stale.read_text() == RANGES_GUIDE  # the guide's list of accepted ranges, regenerated


def test_a_guide_without_the_list_of_ranges_is_named(tmp_path: Path) -> None:
    guide = tmp_path / "guide.md"
    guide.write_text("# A guide\n")
    with pytest.raises(ValueError, match=f"{re.escape(str(guide))} has no list of accepted ranges"):
        schema_docs.main(["--check", "--guide", str(guide)])


def test_the_scenario_files_guide_lists_every_range_the_schema_checks() -> None:
    ranges = schema_docs.ranges_markdown()
    assert "* scenario `frenet`: `v_desired_mps` (0, 40]" in ranges and "* vehicle file `limits`: " in ranges
    assert f"{schema_docs.RANGES_START}\n{ranges}\n{schema_docs.RANGES_END}" in RANGES_GUIDE
    assert schema_docs.RANGES_START not in README


def documented_keys(text: str, heading: str) -> set[str]:
    """The keys of the table under ``heading`` (up to the next heading)."""
    section = text.split(f"\n{heading}\n", 1)[1].split("\n#", 1)[0]
    return set(re.findall(r"^\| `([^`]+)` \|", section, flags=re.M))


def test_every_scenario_key_and_vehicle_field_is_documented() -> None:
    text = (ROOT / "docs" / "scenarios.md").read_text()
    for kind in KINDS.values():
        for section, model in ((kind.name, kind.section), *kind.extra_sections.items()):
            fields = model.model_fields if isinstance(model, type) and issubclass(model, BaseModel) else model.__dataclass_fields__
            assert documented_keys(text, f"### `{section}`") == set(fields), section
        assert f"## Kind `{kind.name}`" in text and all(f"| `{name}` |" in text for name in kind.algorithms)
    assert {"solver", "network", "stop", "output", "sweep", "dt_s"} <= documented_keys(text, "## Keys of every kind")
    assert documented_keys(text, "### `output`") == set(Output.model_fields)
    assert documented_keys(text, "### `solver`") == set(SolverSettings.__dataclass_fields__)
    vehicles = (ROOT / "docs" / "vehicles.md").read_text()
    assert documented_keys(vehicles, "## Fields") == {field.alias or name for name, field in VehicleModel.model_fields.items()}
    assert documented_keys(vehicles, "### `physical`") == {"mass_kg", "frontal_area_m2", "drag_coefficient", "rolling_coefficient",
                                                           "air_density_kgpm3", "gravity_mps2"}


def test_a_key_without_a_description_is_refused_by_name() -> None:
    class Block(BaseModel):
        speed_mps: float = 1.0

    with pytest.raises(ValueError, match="block.speed_mps: no description"):
        schema_docs._blocks(schema_root(Block), "block.", 2)


def test_the_usage_guide_names_every_output_column() -> None:
    usage = DOCS["docs/usage.md"]
    summary = usage.split("Summary columns: ", 1)[1].split(", plus one column", 1)[0]
    assert re.findall(r"\w+", summary.replace("`", "")) == list(SUMMARY_COLUMNS)
    timeseries = usage.split("Timeseries columns (units in every name): ", 1)[1].split(". Row", 1)[0]
    assert re.findall(r"\w+", timeseries.replace("`", "")) == list(TIMESERIES_COLUMNS)


def python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_the_documented_examples_are_the_example_scripts() -> None:
    scripts = sorted((ROOT / "examples").glob("*.py"))
    assert len(scripts) >= 2
    for script in scripts:
        body = script.read_text().split('"""', 2)[2].lstrip("\n")  # without the docstring
        shown_in = [name for name, text in DOCS.items() if body in python_blocks(text)]
        assert shown_in, f"{script.name} differs from its block in the README or docs/"
        assert all(f"examples/{script.name}" in DOCS[name] for name in shown_in), script.name
    assert any(script.read_text().split('"""', 2)[2].lstrip("\n") in python_blocks(README) for script in scripts)


def documented_commands(text: str) -> list[str]:
    """Every ``python -m emato_sumo ...`` command ``text`` shows (code blocks and inline code)."""
    text = text.replace("\\\n", " ")
    lines = [line for block in re.findall(r"```(?:bash|text)\n(.*?)```", text, flags=re.S) for line in block.splitlines()]
    lines += re.findall(r"`(python -m emato_sumo[^`]*)`", text)
    commands = []
    for line in lines:
        for part in line.split("&&"):
            part = part.strip()
            if part.startswith("python -m emato_sumo ") or part.startswith("python -m emato_sumo."):
                commands.append(part)
    return commands


def test_the_documented_commands_exist() -> None:
    """The commands of the README and of every page under docs/ parse (a synopsis: its options exist)."""
    commands = {name: documented_commands(text) for name, text in DOCS.items()}
    assert len(commands["README.md"]) >= 8 and len(commands["docs/usage.md"]) >= 8
    parser = build_parser()
    for command in (command for listed in commands.values() for command in listed):
        module, *argv = shlex.split(command, comments=True)[2:]
        if module != "emato_sumo":
            assert module == "emato_sumo.cli.schema_docs" and argv in ([], ["--check"]), command
            continue
        if len(argv) == 1 and argv[0] in SUBCOMMANDS:  # a subcommand named in the prose
            continue
        if any(mark in " ".join(argv) for mark in ("[", "(", "|")):  # a synopsis: its options must exist
            subcommand = _subcommands(parser)[argv[0] if argv[0] in SUBCOMMANDS else "run"]
            if argv[0] == "networks":
                subcommand = _subcommands(subcommand)["build"]
            for option in re.findall(r"(?<![\w-])(--?[a-z][\w-]*)", " ".join(argv)):
                assert option in subcommand._option_string_actions, f"{command}: {option}"
            continue
        position = _first_positional(argv, parser)
        if position is not None and argv[position] not in SUBCOMMANDS:
            argv.insert(position, "run")
        try:
            parser.parse_args(argv)
        except SystemExit:
            pytest.fail(f"{command}: not a valid command")


def anchor(heading: str) -> str:
    """GitHub's anchor of a Markdown heading: lower case, punctuation dropped, spaces as hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_the_links_lead_somewhere() -> None:
    """Every relative link of the README and docs/ names an existing file, and a heading of it when it has an anchor."""
    checked = 0
    for name, text in DOCS.items():
        prose = re.sub(r"```.*?```", "", text, flags=re.S)
        for target in re.findall(r"\]\(([^)\s]+)\)", prose):
            if re.match(r"[a-z]+:", target):
                continue
            file, _, fragment = target.partition("#")
            path = (ROOT / name).parent / file if file else ROOT / name
            assert path.exists(), f"{name}: link {target}: no file {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}"
            if fragment:
                headings = re.findall(r"^#+ (.+)$", re.sub(r"```.*?```", "", path.read_text(), flags=re.S), flags=re.M)
                assert fragment in {anchor(h) for h in headings}, f"{name}: link {target}: no such heading"
            checked += 1
    assert checked >= 40


def test_each_guide_starts_with_its_contents() -> None:
    for guide in GUIDES:
        text = DOCS[f"docs/{guide}"]
        title, contents = text.split("\n\n", 2)[:2]
        assert title.startswith("# ") and contents.startswith("Contents: "), guide
        sections = re.findall(r"^## (.+)$", re.sub(r"```.*?```", "", text, flags=re.S), flags=re.M)
        assert sections and re.findall(r"\]\(#([^)]+)\)", contents) == [anchor(s) for s in sections], guide


def test_the_readme_keeps_its_sections_and_one_screenful_per_task() -> None:
    sections = re.findall(r"^## (.+)$", README, flags=re.M)
    assert sections[:7] == ["Install", "Quickstart", "Reproduce the paper", "Your own study", "Python API",
                            "Which fuel number to trust", "Where to read more"]
    assert "docs/images/" in README and len(README.splitlines()) <= 210
    assert all(f"(docs/{guide})" in README for guide in GUIDES)


def test_the_readme_test_command_is_the_one_ci_runs() -> None:
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert ci.replace("pip install -q ", "pip install ") in re.findall(r"```bash\n(.*?)\n```", README, flags=re.S)


def test_the_readme_study_file_is_valid() -> None:
    block = next(b for b in re.findall(r"```yaml\n(.*?)```", README, flags=re.S) if b.startswith("# my_study.yaml"))
    loaded = emato_sumo.load_scenario(yaml.safe_load(block))
    assert loaded.base.name == "my_study" and len(loaded.runs) == 4 and "the 4 runs" in README
    assert {run.run_id for run in loaded.runs} >= {"d_min_m-20__algorithm-Quintic", "d_min_m-30__algorithm-EMATO-R"}
