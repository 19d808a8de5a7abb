"""examples/tutorial.ipynb runs: its code cells, in order, in one fresh Python process started in
an empty folder. That is what a Jupyter kernel does with cells free of magics and shell escapes
(checked here), without adding nbclient and a kernel to the test requirements."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "examples" / "tutorial.ipynb"


def notebook_cells() -> list[dict]:
    notebook = json.loads(NOTEBOOK.read_text())
    assert notebook["nbformat"] == 4
    return notebook["cells"]


def test_the_tutorial_is_stored_without_outputs_and_runs_as_plain_python() -> None:
    code = [cell for cell in notebook_cells() if cell["cell_type"] == "code"]
    assert len(code) >= 5
    for cell in code:
        assert cell["outputs"] == [] and cell["execution_count"] is None
        source = "".join(cell["source"])
        compile(source, NOTEBOOK.name, "exec")  # plain Python: no %magic, no !shell line
        assert not any(line.lstrip().startswith(("%", "!")) for line in source.splitlines())


@pytest.mark.sumo
@pytest.mark.slow
def test_the_tutorial_runs_a_study_loads_it_and_draws_two_figures(tmp_path: Path) -> None:
    code = "\n\n".join("".join(cell["source"]) for cell in notebook_cells() if cell["cell_type"] == "code")
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env={**os.environ, "MPLBACKEND": "Agg"},
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    for figure in ("tutorial_png.png", "tutorial_highway.png"):
        assert (tmp_path / figure).stat().st_size > 10_000, figure
    summary = pd.read_csv(tmp_path / "tutorial_results" / "png_tutorial" / "summary.csv").set_index("algorithm")
    assert list(summary.index) == ["CC", "Quintic-E", "EMATO"] and summary["distance_m"].between(300, 303).all()
    saving = (1 - summary.loc["EMATO", "fuel_ml"] / summary.loc["CC", "fuel_ml"]) * 100
    printed = done.stdout.split("saving vs CC, % (SUMO)", 1)[1].splitlines()
    emato = next(line for line in printed if line.startswith("EMATO ")).split()
    assert float(emato[-2]) == pytest.approx(saving, abs=5e-4)  # the planner's saving, to the 3 decimals printed
    highway = pd.read_csv(tmp_path / "tutorial_results" / "highway_tutorial" / "summary.csv")
    assert list(highway["algorithm"]) == ["QF-M", "EMATO-FM"] and highway["distance_m"].between(150, 153).all()
    assert (tmp_path / "tutorial_results" / "report" / "report.md").is_file()
    assert "figure timeseries_png.png" in done.stdout and "table png: 3 rows" in done.stdout
