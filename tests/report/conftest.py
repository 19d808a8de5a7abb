"""Fixtures of the report tests: small real results folders from scenario texts."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from emato_sumo.study.studies import load_study
from emato_sumo.study.sweep import run_sweep


@pytest.fixture(scope="session")
def run_studies(tmp_path_factory, wave_cycle) -> Callable[[str, dict[str, str]], Path]:
    """``run_studies(name, studies)``: write ``studies`` (file name -> scenario text, ``{cycle}``
    standing for the synthetic ``wave.csv``) into a new folder ``name`` with a study file
    listing them, run it (2 workers) into its ``results/`` and return that folder."""

    def run(name: str, studies: dict[str, str]) -> Path:
        folder = tmp_path_factory.mktemp(name)
        for file, text in studies.items():
            (folder / file).write_text(text.format(cycle=wave_cycle))
        (folder / "all.yaml").write_text("studies: [" + ", ".join(studies) + "]\n")
        out = folder / "results"
        run_sweep(load_study(folder / "all.yaml"), out, jobs=2).raise_failures()
        return out

    return run
