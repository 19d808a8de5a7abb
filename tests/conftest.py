"""Test-suite settings.

Compiling an NLP problem takes a while; the tests solve the same problems uncompiled
(identical results): EMATO_COMPILE=0 is the machine-wide default of SolverSettings.compiled,
which tests/planning/test_nlp.py::test_compiled_functions_give_the_same_solution overrides.

The paper's drive cycles ship with the package (emato_sumo/world/data/cycles): the tests
run on them. ``EMATO_CYCLES`` (a folder that replaces them) is removed from the environment
here, so that a developer's setting cannot change what the tests load; the tests of that
override set it themselves. The ADVISOR ``.mat`` files the packaged cycles were converted
from are found beside the checkout (``../shared/cycles``, the fixture ``advisor_cycles``).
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

os.environ.pop("EMATO_CYCLES", None)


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


@pytest.fixture(scope="session")
def advisor_cycles() -> Path:
    """The folder of the ADVISOR ``CYC_*.mat`` files beside the checkout, ``../shared/cycles``;
    the test is skipped where it is absent (a clone on its own)."""
    folder = Path(__file__).resolve().parents[2] / "shared" / "cycles"
    if not (folder / "CYC_HWFET.mat").is_file():
        pytest.skip(f"the ADVISOR .mat files are not beside the checkout (looked at {folder})")
    return folder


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


@pytest.fixture(scope="session")
def assert_fleet_is_its_vehicles():
    """A check that a fleet summary row is its ``fleet.csv`` rows summed: fuel under both models
    and distance, and the fleet's, the automated vehicles' and the SUMO drivers' fuel per
    distance [L/100 km] under both models."""
    def check(row, fleet) -> None:
        for column in ("fuel_ml", "sumo_fuel_ml", "distance_m"):
            assert row[column] == pytest.approx(fleet[column].sum(), rel=1e-12)
        groups = {"fleet": fleet, "automated": fleet[fleet["automated"]], "human": fleet[~fleet["automated"]]}
        for name, group in groups.items():
            for model, fuel in (("", "fuel_ml"), ("sumo_", "sumo_fuel_ml")):
                assert row[f"{name}_{model}l_per_100km"] == pytest.approx(100 * group[fuel].sum() / group["distance_m"].sum())
    return check
