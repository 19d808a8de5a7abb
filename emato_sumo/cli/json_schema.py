"""The JSON Schema of scenario and study files (``python -m emato_sumo schema``), for editors.

pydantic's schema of :data:`~emato_sumo.study.scenario.Scenario` describes the validated
scenario, in which every default is filled in; a file may write less. :func:`file_schema`
adapts it to what a file may hold: only ``kind`` is required (the name defaults to the file's,
the rest to the kind's defaults), ``weights`` and ``solver`` may be a name, ``algorithm`` is one
of the kinds' algorithms, and a study file (``studies: [...]``) is a file too. It checks keys,
types and ranges as an editor types them; what depends on other values (the algorithms of the
file's kind, sweep keys, the files a scenario names) is ``validate``'s.

An editor with a YAML language server reads it from the first line of a scenario file:
``# yaml-language-server: $schema=PATH/emato_sumo.schema.json`` (docs/scenarios.md).
"""

from __future__ import annotations

from typing import Any

SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
FILE_NAME = "emato_sumo.schema.json"  # the name the docs suggest for the written schema
HINT = f"# yaml-language-server: $schema={FILE_NAME}"


def file_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a scenario file or a study file."""
    from emato_sumo.kinds import KINDS
    from emato_sumo.planning.solver.solver_settings import SOLVER_METHODS
    from emato_sumo.planning.weights import PRESETS
    from emato_sumo.study.scenario import Scenario
    from emato_sumo.study.studies import STUDY_KEY

    scenario = Scenario.model_json_schema()
    defs = scenario.pop("$defs")
    properties = scenario["properties"]
    scenario["required"] = ["kind"]
    algorithms = list(dict.fromkeys(name for kind in KINDS.values() for name in kind.algorithms))
    properties["algorithm"] = {**properties["algorithm"], "enum": algorithms}
    for key, names in (("weights", list(PRESETS)), ("solver", list(SOLVER_METHODS))):
        field = properties[key]
        ref = {"$ref": field.pop("$ref")}
        properties[key] = {**field, "anyOf": [{"type": "string", "enum": names}, ref]}
    study = {
        "type": "object",
        "title": "Study file",
        "description": "scenario files (paths relative to the study file) whose runs run as one sweep",
        "properties": {STUDY_KEY: {"type": "array", "minItems": 1, "items": {"anyOf": [
            {"type": "string", "description": "a scenario file"},
            {"type": "object", "additionalProperties": False, "required": ["file"], "properties": {
                "file": {"type": "string", "description": "a scenario file"},
                "set": {"type": "array", "items": {"type": "string"}, "description": "overrides of that file: KEY.PATH=VALUE"}}},
        ]}}},
        "required": [STUDY_KEY],
        "additionalProperties": False,
    }
    return {"$schema": SCHEMA_DIALECT, "title": "emato_sumo scenario or study file",
            "description": "A scenario file (python -m emato_sumo validate FILE checks what this schema cannot) or a study file.",
            "anyOf": [scenario, study], "$defs": defs}

