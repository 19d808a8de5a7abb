"""Start-up: ``validate`` and ``--help`` import neither pandas, scipy, matplotlib nor the fitting code."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("pandas", "scipy", "matplotlib", "tqdm", "emato_sumo.energy.engine_map", "emato_sumo.energy.figure",
         "emato_sumo.study.run", "emato_sumo.study.sweep")  # validation checks emission classes: sumo_map is light
PROBE = """
import sys
from emato_sumo.cli.main import main
try:
    code = main(sys.argv[1:])
except SystemExit as exc:
    code = exc.code
print("imported:", *(m for m in {heavy!r} if m in sys.modules))
sys.exit(code)
"""


def imported_heavy(argv: list[str]) -> list[str]:
    """The heavy modules a fresh interpreter has imported after ``python -m emato_sumo ARGV``."""
    result = subprocess.run([sys.executable, "-c", PROBE.format(heavy=HEAVY), *argv], capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip().splitlines()[-1].split()[1:]


def test_validate_imports_nothing_heavy() -> None:
    assert imported_heavy(["validate", "scenarios/acc_hwfet.yaml"]) == []


def test_validate_png_and_help_import_nothing_heavy() -> None:
    assert imported_heavy(["validate", "scenarios/png_900m.yaml"]) == []
    assert imported_heavy(["fit", "--help"]) == []
    assert imported_heavy(["--help"]) == []
