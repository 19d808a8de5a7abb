"""Study files: one file that lists scenario files, so that all of their runs run as one sweep.

``studies: [png_900m.yaml, {file: frenet_3lane.yaml, set: [output.traffic=true]}, ...]``:
paths relative to the study file, each optionally with overrides of its own. Loading a study
needs no simulation code (``validate`` imports only this and the scenario schema);
:func:`emato_sumo.study.sweep.run_sweep` runs what :func:`load_study` returns.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from emato_sumo.core.config import read_yaml
from emato_sumo.errors import InputError
from emato_sumo.study import scenario as scenario_module
from emato_sumo.study.scenario import Overrides, ScenarioFile
from emato_sumo.study.shipped import locate

STUDY_KEY = "studies"


def _study_entry(entry: Any, path: Path, index: int) -> tuple[Path, list[str]]:
    """A study entry: a scenario file path, or ``{file: PATH, set: [KEY=VALUE, ...]}``."""
    key = f"{STUDY_KEY}[{index}]"
    if isinstance(entry, str):
        return path.parent / entry, []
    if isinstance(entry, dict) and set(entry) <= {"file", "set"} and isinstance(entry.get("file"), str):
        overrides = entry.get("set", [])
        if isinstance(overrides, list) and all(isinstance(o, str) for o in overrides):
            return path.parent / entry["file"], overrides
    raise InputError("expected a scenario file path or {file: PATH, set: [KEY=VALUE, ...]}", source=path, key=key)


def load_study(path: str | Path, overrides: Sequence[str] = ()) -> tuple[ScenarioFile, ...]:
    """The scenario files of ``path``: itself, or those a study file lists under ``studies``.

    Entries are paths relative to the study file, or ``{file: PATH, set: [KEY=VALUE, ...]}``
    with overrides of that file alone (their paths relative to the study file); ``overrides``
    apply to every file, after the entry's, where the file's kind accepts them
    (:func:`~emato_sumo.study.scenario.not_accepted`: ``stop.distance_m`` is skipped for car
    following, ``acc.d_min_m`` for the other kinds; each file notes what it skipped), and
    one that no file accepts is an :class:`InputError`.
    ``path`` may be the name of a shipped scenario (:func:`~emato_sumo.study.shipped.locate`).
    """
    path = locate(path)
    data = read_yaml(path, what="scenario file")
    if STUDY_KEY not in data:
        return (scenario_module.load(path, overrides),)
    unknown = sorted(set(data) - {STUDY_KEY})
    if unknown:
        raise InputError(f"a study file holds only `{STUDY_KEY}` (a list of scenario files); unknown keys: {', '.join(unknown)}",
                         source=path, key=unknown[0])
    entries = data[STUDY_KEY]
    if not isinstance(entries, list) or not entries:
        raise InputError("expected a non-empty list of scenario files", source=path, key=STUDY_KEY)
    files = []
    for index, entry in enumerate(entries):
        file, own = _study_entry(entry, path, index)
        written = Overrides(own, f"{path} {STUDY_KEY}[{index}].set", base_dir=path.parent)
        files.append(scenario_module.load(file, overrides, entry=written, study_wide=True))
    files = tuple(files)
    for text in overrides:
        if all(text in f.skipped for f in files):
            reasons = dict.fromkeys(f"kind {f.base.kind}: {f.skipped[text]}" for f in files)
            raise InputError(f"no file of the study accepts it ({'; '.join(reasons)})", source=f"--set {text}")
    names = [f.base.name for f in files]
    for name in names:
        if names.count(name) > 1:
            raise InputError(f"two scenario files are named {name!r}; their results would share one folder", source=path, key=STUDY_KEY)
    return files

