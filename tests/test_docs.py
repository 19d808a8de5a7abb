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
from emato_sumo.cli.main import SUBCOMMANDS, _first_positional, _subcommands, build_parser, main
from emato_sumo.core.config import schema_root
from emato_sumo.kinds import KINDS
from emato_sumo.metrics.records import SUMMARY_COLUMNS, TIMESERIES_COLUMNS
from emato_sumo.planning.solver.solver_settings import SolverSettings
from emato_sumo.planning.types import Horizon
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


DOCUMENTS = ("README.md", *sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "docs").glob("*.md")))
PLACEHOLDER = re.compile(r"[A-Z][A-Z_0-9]*(\.(yaml|png|csv))?")  # SCENARIO.yaml, RESULTS_DIR, FILE, ...


def fenced_blocks(text: str) -> list[tuple[str, str]]:
    """The fenced code blocks of Markdown ``text``: (language, body) each, in order."""
    blocks, language, body = [], None, []
    for line in text.splitlines():
        if line.startswith("```"):
            if language is None:
                language, body = line[3:].strip(), []
            else:
                blocks.append((language, "\n".join(body)))
                language = None
        elif language is not None:
            body.append(line)
    return blocks


def documented_commands(document: str) -> list[str]:
    """Every ``python -m emato_sumo ...`` command ``document`` shows (shell and text blocks, and
    inline code), in order, its line continuations joined."""
    text = (ROOT / document).read_text()
    lines = [line for language, body in fenced_blocks(text) if language in ("bash", "sh", "text", "console")
             for line in body.replace("\\\n", " ").splitlines()]
    lines += [" ".join(code.split()) for code in re.findall(r"`(python -m emato_sumo[^`]*)`", text)]
    commands = []
    for line in lines:
        for part in line.split("&&"):
            part = part.strip()
            if part.startswith("python -m emato_sumo ") or part.startswith("python -m emato_sumo."):
                commands.append(part)
    return commands


def arguments(command: str) -> tuple[str, list[str]]:
    """The module and the arguments of a documented command (comments dropped)."""
    module, *argv = shlex.split(command, comments=True)[2:]
    return module, argv


def is_synopsis(argv: list[str]) -> bool:
    """Whether a command is a synopsis (optional parts, alternatives or placeholders) or names a
    command that needs arguments without giving them (``python -m emato_sumo fit``)."""
    if len(argv) == 1 and argv[0] in SUBCOMMANDS:
        return any(action.required for action in _subcommands(build_parser())[argv[0]]._actions)
    return any(a.startswith(("[", "(")) or a == "|" or PLACEHOLDER.fullmatch(a) for a in argv)


def test_the_documented_commands_exist() -> None:
    """Every command of the README and docs/ parses; a synopsis names options that exist."""
    commands = {document: documented_commands(document) for document in DOCUMENTS}
    assert len(commands["README.md"]) >= 8 and len(commands["docs/usage.md"]) >= 8 and len(commands["docs/reproduce.md"]) >= 10
    parser = build_parser()
    for command in (c for listed in commands.values() for c in listed):
        module, argv = arguments(command)
        if module != "emato_sumo":
            assert module == "emato_sumo.cli.schema_docs" and argv == []
            continue
        if is_synopsis(argv):
            subcommand = _subcommands(parser)[argv[0] if argv[0] in SUBCOMMANDS else "run"]
            if argv[0] == "networks":
                subcommand = _subcommands(subcommand)["build"]
            for option in re.findall(r"(?<![\w-])(--?[a-z][\w-]*)", " ".join(argv)):
                assert option in subcommand._option_string_actions, f"{command}: {option}"
            continue
        position = _first_positional(argv, parser)
        if position is not None and argv[position] not in SUBCOMMANDS:
            argv.insert(position, "run")
        parser.parse_args(argv)  # exits (fails the test) on an unknown option


SHORT_RUN = ("png_900m", ["--set", "stop.distance_m=150"])  # the one run executed for real (its report is made too)


def exercised(argv: list[str]) -> list[str]:
    """The command line the test runs for a documented command (see the test below)."""
    command = argv[0] if argv[0] in SUBCOMMANDS else "run"
    if command == "run":
        scenario = argv[0]
        if Path(scenario).stem == SHORT_RUN[0]:
            return [scenario, *SHORT_RUN[1], "--jobs", "1"]
        sets = [a for i, a in enumerate(argv[1:]) if argv[i] == "--set"]
        return ["validate", scenario, *(a for value in sets for a in ("--set", value))]
    if command == "png-potential":
        return [*argv, "--speeds", "20,20,1"]
    if command == "networks":
        return [*argv, "--check"]
    return argv


@pytest.mark.sumo
@pytest.mark.slow
@pytest.mark.parametrize("document", DOCUMENTS)
def test_the_documented_commands_exit_0(document: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    """Every command of a document, in its order, from a folder laid out like a clone's root
    (``scenarios/``), exits 0 in a short form: a run is validated with the same scenario and
    ``--set`` (exit 0: what a run checks before it starts), except one short real run of
    ``png_900m``; ``png-potential`` at one speed; ``networks build`` as ``--check``; ``fit``,
    ``list``, ``schema``, ``validate`` as written (``fit``'s files are what later commands use);
    a ``report`` of the short run's folder runs, any other ``report`` must name a folder an
    earlier command of the document writes; a YAML file the document shows (a block opening with
    ``# NAME.yaml``) is written first. Synopses are checked by the test above."""
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    for block in re.findall(r"```yaml\n(.*?)```", (ROOT / document).read_text(), flags=re.S):
        shown = re.match(r"# ([\w.-]+\.yaml)", block)  # a file the document shows: "# my_study.yaml: ..."
        if shown:
            (tmp_path / shown.group(1)).write_text(block)
    monkeypatch.chdir(tmp_path)
    written = {"results"}
    commands = [arguments(c) for c in documented_commands(document)]
    for module, argv in commands:
        if module != "emato_sumo":
            assert schema_docs.main(["--check"]) == 0
            continue
        if is_synopsis(argv):
            continue
        if argv[0] == "report":
            folder = argv[1]
            assert folder in written, f"{document}: report {folder}: no earlier command writes it"
            if not (tmp_path / folder).is_dir() or not (tmp_path / folder).is_relative_to(tmp_path):
                continue
        run = exercised(argv)
        assert main(run) == 0, f"{document}: {' '.join(argv)} (run as {' '.join(run)}): {capsys.readouterr().err}"
        if argv[0] not in SUBCOMMANDS:
            out = argv[argv.index("--out") + 1] if "--out" in argv else "results"
            written |= {out, f"{out}/{Path(argv[0]).stem}"}
    capsys.readouterr()


def test_the_licence_and_the_citation_agree() -> None:
    """LICENSE is the MIT licence that pyproject.toml and CITATION.cff name; the preferred
    citation is the EMATO paper with its year and arXiv identifier."""
    licence = (ROOT / "LICENSE").read_text()
    assert licence.startswith("MIT License\n\nCopyright (c) 2026 The emato_sumo developers\n")
    assert 'license = { text = "MIT" }' in (ROOT / "pyproject.toml").read_text()
    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert citation["license"] == "MIT" and citation["authors"] == [{"name": "The emato_sumo developers"}]
    paper = citation["preferred-citation"]
    assert paper["title"] == "EMATO: Energy-Model-Aware Trajectory Optimization for Autonomous Driving"
    assert [a["family-names"] for a in paper["authors"]] == ["Tian", "Xia", "Shi"]
    assert paper["year"] == 2024 and paper["doi"] == "10.48550/arXiv.2412.08830" and "2412.08830" in paper["url"]


def test_the_horizon_is_stated_one_way_everywhere() -> None:
    """N = horizon_s / dt + 1 samples (Horizon.spanning); the ACC's horizon_s = 4.9 s gives the
    reference's N = 50, the highway's 5.0 s gives 51."""
    assert Horizon.spanning(4.9, 0.1).n == 50 and Horizon.spanning(5.0, 0.1).n == 51
    assert KINDS["acc"].defaults["horizon_s"] == 4.9
    method = (ROOT / "docs" / "method.md").read_text()
    assert "`horizon_s / dt + 1`" in method and "horizon_s = 4.9 s` (N = 50 samples" in method
    assert "5 s (N = 50)" not in method and "`horizon / dt`" not in method
    assert "N = horizon_s / dt_s + 1 samples" in DOCS["docs/scenario_files.md"]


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
