"""Shared inputs of the study tests: a short synthetic drive cycle (no cycle files needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest


@pytest.fixture(scope="session")
def wave_cycle(tmp_path_factory) -> Path:
    """An 80 s cycle at 1 Hz: 12 m/s, up to 18 m/s, down to 8 m/s, back to 14 m/s."""
    t = np.arange(0, 81)
    path = tmp_path_factory.mktemp("cycle") / "wave.csv"
    pd.DataFrame({"time_s": t, "speed_mps": np.interp(t, [0, 10, 25, 40, 55, 65, 80], [12, 12, 18, 18, 8, 14, 14])}).to_csv(path, index=False)
    return path
