"""The scenario files shipped with the package, found by name from any folder.

They live in ``emato_sumo/study/scenarios/`` (the project's ``scenarios/`` is a link to that
folder, so there is one copy of each file): ``python -m emato_sumo acc_hwfet`` and
``emato_sumo.run_scenario("acc_hwfet")`` name one, ``python -m emato_sumo list`` lists them. A
scenario file describes itself in the first line of its leading comment, which the list shows.
"""

from __future__ import annotations

from pathlib import Path

from emato_sumo.core.config import read_text_file
from emato_sumo.errors import InputError

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"


def shipped() -> dict[str, Path]:
    """The shipped scenario and study files by name (the file name without ``.yaml``), sorted."""
    return {path.stem: path for path in sorted(SCENARIO_DIR.glob("*.yaml"))}


def locate(source: str | Path) -> Path:
    """The file a scenario argument names: ``source`` itself when it exists or is written as a
    path (a folder or a suffix in it; relative to the current folder), else the shipped
    scenario of that name. A bare name that is neither is an :class:`InputError` listing the
    shipped names."""
    path = Path(source)
    if path.exists() or path.suffix or len(path.parts) != 1:
        return path
    files = shipped()
    if path.name in files:
        return files[path.name]
    raise InputError(f"no such file, and no shipped scenario of that name: the shipped ones are {', '.join(files)} "
                     "(python -m emato_sumo list describes them)", source=source)


def description(path: str | Path) -> str:
    """The first line of the file's leading comment, without its ``#`` and final full stop
    ("" when the file starts with no comment)."""
    first = read_text_file(path, "scenario file").split("\n", 1)[0]
    return first.lstrip("#").strip().rstrip(".") if first.startswith("#") else ""
