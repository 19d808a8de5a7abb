"""Test-suite settings.

Compiling an NLP problem takes a while; the tests solve the same problems uncompiled
(identical results): EMATO_COMPILE=0 is the machine-wide default of SolverSettings.compiled,
which tests/planning/test_nlp.py::test_compiled_functions_give_the_same_solution overrides.

The paper's drive cycles are test data outside the project: ``EMATO_CYCLES`` names their
folder (default: ``../shared/cycles`` beside the checkout, when it exists). Tests marked
``cycles`` need them and are skipped, saying why, when they are absent.
"""

import os
import signal
from pathlib import Path

import pytest

os.environ.setdefault("EMATO_COMPILE", "0")

# Ctrl-C raises KeyboardInterrupt here, and in the subprocesses the tests start, even when the
# suite itself was started with SIGINT ignored (a background job of a non-interactive shell):
# the tests of interrupts send real SIGINTs.
signal.signal(signal.SIGINT, signal.default_int_handler)

_SHARED_CYCLES = Path(__file__).resolve().parents[2] / "shared" / "cycles"
if not os.environ.get("EMATO_CYCLES", "").strip() and (_SHARED_CYCLES / "CYC_HWFET.mat").is_file():
    os.environ["EMATO_CYCLES"] = str(_SHARED_CYCLES)


@pytest.fixture(scope="session")
def truck():
    """The truck preset (emato_sumo/world/data/vehicles/truck.yaml)."""
    from emato_sumo.world import vehicles

    return vehicles.load("truck")


@pytest.fixture(scope="session")
def sedan():
    """The sedan preset (emato_sumo/world/data/vehicles/sedan.yaml)."""
    from emato_sumo.world import vehicles

    return vehicles.load("sedan")


def cycles_folder() -> Path | None:
    """The folder of the paper's drive cycles, or ``None`` when it is not available."""
    folder = Path(os.environ.get("EMATO_CYCLES", "").strip() or _SHARED_CYCLES)
    return folder if (folder / "CYC_HWFET.mat").is_file() else None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if cycles_folder() is not None:
        return
    skip = pytest.mark.skip(reason="drive cycles not found: set EMATO_CYCLES to the folder holding the ADVISOR CYC_*.mat files")
    for item in items:
        if "cycles" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def wave_cycle(tmp_path_factory) -> Path:
    """A short synthetic drive cycle (no cycle files needed), ``wave.csv``: 80 s at 1 Hz,
    12 m/s, up to 18 m/s, down to 8 m/s, back to 14 m/s."""
    import numpy as np
    import pandas as pd

    t = np.arange(0, 81)
    path = tmp_path_factory.mktemp("cycle") / "wave.csv"
    pd.DataFrame({"time_s": t, "speed_mps": np.interp(t, [0, 10, 25, 40, 55, 65, 80], [12, 12, 18, 18, 8, 14, 14])}).to_csv(path, index=False)
    return path
