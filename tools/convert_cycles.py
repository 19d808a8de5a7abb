"""Convert the paper's seven ADVISOR drive cycles to the package's CSV files, and check the
round trip bit for bit.

    python tools/convert_cycles.py [SOURCE_DIR] [--check]

SOURCE_DIR holds the ADVISOR files (``CYC_<NAME>.mat``, ``CYC_<NAME>_SAMPLE.mat`` for the two
Indian cycles; variable ``cyc_mph``: time [s], speed [mph]); default ``../shared/cycles``
beside the checkout. Each cycle is read with the package's reader
(:func:`emato_sumo.world.cycles.load`: mph to m/s with its factor 1609.34/3600) and written
to ``emato_sumo/world/data/cycles/<NAME>.csv`` with the header ``time_s,speed_mps``, one row
per sample, each float printed with ``repr`` (the shortest text that reads back as the same
float64).

The check, after writing or alone with ``--check`` (which writes nothing and also requires the
committed files to be byte for byte what the conversion writes): each cycle loaded by name
from the CSV folder and from SOURCE_DIR through the package's loader gives equal arrays
(``np.array_equal``) of time [s] and speed [m/s], and so do their leader profiles resampled
to the simulation grid (time, position, speed, acceleration). Prints one line per cycle;
exits 0 when all seven pass, 1 otherwise.

This script is not part of the package; it runs from the checkout (it puts the checkout
first on ``sys.path`` so that the reader checked is the checkout's).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from emato_sumo.core.io import file_sha256, write_text_atomic
from emato_sumo.errors import InputError
from emato_sumo.world import cycles

DEFAULT_SOURCE = ROOT.parent / "shared" / "cycles"
HEADER = "time_s,speed_mps"
PROFILE_FIELDS = ("time_s", "s_m", "v_mps", "a_mps2")


def csv_text(cycle: cycles.DriveCycle) -> str:
    """The CSV text of a cycle: the header, then ``repr(time_s),repr(speed_mps)`` per sample."""
    rows = (f"{float(t)!r},{float(v)!r}" for t, v in zip(cycle.time_s, cycle.speed_mps))
    return "\n".join((HEADER, *rows)) + "\n"


def mismatches(name: str, source: Path, target: Path) -> list[str]:
    """What differs between cycle ``name`` loaded from the ADVISOR folder ``source`` and from
    the CSV folder ``target`` (empty when every array is bit-identical)."""
    mat_file, csv_file = cycles.cycle_file(name, source), cycles.cycle_file(name, target)
    if mat_file.suffix != ".mat" or csv_file.name != f"{name}.csv":
        return [f"expected {source}/{cycles.cycle_file_names(name)[0]} and {target}/{name}.csv, found {mat_file} and {csv_file}"]
    mat, csv = cycles.load(name, source), cycles.load(name, target)
    pairs = [(f"cycle {field}", getattr(mat, field), getattr(csv, field)) for field in ("time_s", "speed_mps")]
    mat_profile, csv_profile = mat.resample(), csv.resample()
    pairs += [(f"profile {field}", getattr(mat_profile, field), getattr(csv_profile, field)) for field in PROFILE_FIELDS]
    return [what for what, a, b in pairs if not np.array_equal(a, b)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("source", nargs="?", type=Path, default=DEFAULT_SOURCE,
                        help=f"folder of the ADVISOR CYC_*.mat files (default {DEFAULT_SOURCE})")
    parser.add_argument("--check", action="store_true",
                        help="write nothing; check that the packaged files are what the conversion writes")
    args = parser.parse_args(argv)
    target = cycles.PACKAGED_DIR
    failed = 0
    for name in cycles.CYCLE_NAMES:
        mat_file = cycles.cycle_file(name, args.source)
        text = csv_text(cycles.load(name, args.source))
        csv_file = target / f"{name}.csv"
        if args.check:
            problems = [] if csv_file.is_file() and csv_file.read_text() == text else [f"{csv_file} differs from the conversion"]
        else:
            write_text_atomic(text, csv_file)
            problems = []
        try:
            problems += mismatches(name, args.source, target)
        except InputError as exc:
            problems.append(str(exc))
        failed += bool(problems)
        samples = text.count("\n") - 1
        print(f"{name:12s} {samples:5d} samples  {mat_file.name} sha256 {file_sha256(mat_file)[:16]}  "
              + ("bit-identical" if not problems else "DIFFERS: " + "; ".join(problems)))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
