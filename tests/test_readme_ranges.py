"""The README states the accepted range of every number in a scenario and vehicle file, as the schema checks it."""

from __future__ import annotations

from pathlib import Path

from emato_sumo.config import SchemaNode, json_schema
from emato_sumo.scenario import Scenario
from emato_sumo.vehicles import VehicleModel

ROOT = Path(__file__).resolve().parents[1]
SHORT = (("a finite number in ", ""), ("a whole number in ", "whole "), ("a finite number ", ""), ("a whole number ", "whole "))


def _ranges(model: type, skip: tuple[str, ...]) -> list[tuple[str, str]]:
    """(dotted key, what is allowed) of every leaf whose allowed values have a bound."""
    found = []

    def walk(node: SchemaNode, path: str) -> None:
        if any(o.node.get("type") == "object" and o.keys() for o in node.options()):
            for key in node.keys():
                if key not in skip:
                    walk(node.child(key), f"{path}.{key}" if path else key)
            return
        lists = [o for o in node.options() if o.node.get("type") == "array" and "$ref" in (o.node.get("items") or {})]
        if lists:
            walk(SchemaNode(lists[0].node["items"], node.defs), path + "[i]")
            return
        text = node.allowed()
        if any(ch.isdigit() for ch in text) and "pattern" not in str(node.node):
            for long, short in SHORT:
                text = text.replace(long, short)
            found.append((path, text.replace(" or null", ", or null")))

    walk(SchemaNode(json_schema(model), json_schema(model).get("$defs", {})), "")
    return found


def ranges_text() -> str:
    """The README's list of ranges: one line per block of the scenario and the vehicle file."""
    lines = []
    for title, model, skip in (("scenario", Scenario, ("sweep",)), ("vehicle file", VehicleModel, ("fit",))):
        blocks: dict[str, list[str]] = {}
        for path, text in _ranges(model, skip):
            block, _, key = path.rpartition(".")
            blocks.setdefault(block, []).append(f"`{key}` {text}")
        for block, items in blocks.items():
            lines.append(f"* {title} {'top level' if not block else f'`{block}`'}: " + "; ".join(items))
    return "\n".join(lines)


def test_the_readme_lists_every_range_the_schema_checks() -> None:
    assert ranges_text() in (ROOT / "README.md").read_text(), "regenerate the README's list with tests/test_readme_ranges.ranges_text()"
