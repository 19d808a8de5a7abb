"""``python -m emato_sumo schema``: the JSON Schema editors check scenario and study files with."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest
import yaml

from emato_sumo.cli.json_schema import HINT, file_schema
from emato_sumo.cli.main import main
from emato_sumo.kinds import KINDS
from emato_sumo.study.shipped import shipped

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def validator() -> jsonschema.Draft202012Validator:
    schema = file_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_the_schema_is_written_to_stdout_or_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["schema"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == file_schema() and printed["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    target = tmp_path / "emato_sumo.schema.json"
    assert main(["schema", "-o", str(target)]) == 0
    assert json.loads(target.read_text()) == printed
    (tmp_path / "file").write_text("")
    assert main(["schema", "-o", str(tmp_path / "file" / "x.json")]) == 2  # a folder that cannot be made


def test_every_shipped_file_and_the_documented_forms_pass(validator: jsonschema.Draft202012Validator) -> None:
    for name, path in shipped().items():
        assert not list(validator.iter_errors(yaml.safe_load(path.read_text()))), name
    for short in ({"kind": "png", "weights": "png", "solver": "ipopt"}, {"kind": "acc", "weights": {"preset": "jerk", "w_f": 1},
                                                                        "cycle": ["HWFET", "NYCC"], "window": [10, 100]}):
        assert not list(validator.iter_errors(short)), short


@pytest.mark.parametrize("bad", [
    {"kind": "bus"}, {"vehicle": "truck"}, {"kind": "acc", "colour": "red"}, {"kind": "acc", "horizon_s": -1},
    {"kind": "acc", "weights": "heavy"}, {"kind": "acc", "algorithm": "EMATO-X"}, {"kind": "frenet", "frenet": {"egos": 0}},
    {"kind": "acc", "acc": {"d_min_m": "far"}}, {"studies": []}, {"studies": [{"file": "a.yaml", "sets": []}]},
])
def test_what_a_scenario_file_may_not_hold_is_flagged(validator: jsonschema.Draft202012Validator, bad: dict) -> None:
    assert list(validator.iter_errors(bad))


def test_the_schema_knows_every_kind_and_algorithm_and_the_docs_give_the_editor_hint() -> None:
    scenario = file_schema()["anyOf"][0]
    assert scenario["required"] == ["kind"] and scenario["properties"]["kind"]["enum"] == list(KINDS)
    assert set(scenario["properties"]["algorithm"]["enum"]) == {name for kind in KINDS.values() for name in kind.algorithms}
    docs = (ROOT / "docs" / "scenarios.md").read_text()
    assert HINT in docs and "python -m emato_sumo schema -o emato_sumo.schema.json" in docs
