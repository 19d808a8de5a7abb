"""``python -m emato_sumo png-potential``: how much pulse and glide can save against cruising.

Prints, per cruise speed, the continuous-time bound (the most any speed profile at that
average speed can save with the vehicle's fuel model) and the best periodic cycle found in
the co-simulation's discrete accounting; see :mod:`emato_sumo.energy.png_potential`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from emato_sumo.core.io import require_writable
from emato_sumo.energy.command import parse_finite, parse_triple
from emato_sumo.energy.png_potential import DEFAULT_PERIODS_S, plot_potential, png_potential
from emato_sumo.errors import InputError
from emato_sumo.world import road, vehicles

DEFAULT_LOWEST_SPEED_MPS = 5.0
DESCRIPTION = """\
How much pulse and glide can save against cruising, per cruise speed, with a vehicle's fuel
model: the continuous-time bound (the most any speed profile at that average speed can save)
and the best periodic cycle found in the co-simulation's discrete accounting.
"""


def add_parser(commands) -> None:
    """Register the ``png-potential`` subcommand."""
    command = commands.add_parser("png-potential", help="the best possible pulse-and-glide saving against cruise speed",
                                  description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    command.add_argument("--vehicle", required=True, help="a preset (sedan, truck) or a vehicle YAML file")
    command.add_argument("--grade-pct", type=parse_finite, default=0.0, help="constant road grade [%%] (default 0)")
    command.add_argument("--speeds", type=parse_triple, help="cruise speeds MIN,MAX,STEP [m/s] (default 5 to the vehicle's maximum, step 1)")
    command.add_argument("--dt-s", type=parse_finite, default=0.1, help="time step of the discrete accounting [s] (default 0.1)")
    command.add_argument("--jerk-max-mps3", type=parse_finite, help="jerk bound of the cycles [m/s^3] (default: the vehicle's)")
    command.add_argument("--plot", type=Path, help="write the figure (PNG) here")


def run(args: argparse.Namespace) -> int:
    """Compute, print (and plot) the PnG potential."""
    model = vehicles.load(args.vehicle)
    v_low, v_high = model.limits.v_mps
    low, high, step = args.speeds or (DEFAULT_LOWEST_SPEED_MPS, v_high, 1.0)
    if not (v_low < low <= high <= v_high and step > 0):
        raise InputError(f"speeds {low:g},{high:g},{step:g}: need {v_low:g} < MIN <= MAX <= {v_high:g} m/s (the vehicle's bounds) "
                         "and STEP > 0", key="--speeds")
    if not 0 < args.dt_s <= min(DEFAULT_PERIODS_S) / 4:
        raise InputError(f"dt {args.dt_s:g} s: need 0 < dt <= {min(DEFAULT_PERIODS_S) / 4:g} s", key="--dt-s")
    if args.jerk_max_mps3 is not None and args.jerk_max_mps3 <= 0:
        raise InputError(f"jerk bound {args.jerk_max_mps3:g}: need a positive value", key="--jerk-max-mps3")
    if abs(args.grade_pct) / 100.0 > road.MAX_GRADE:  # as the slope profiles
        raise InputError(f"grade {args.grade_pct:g} %: need at most {100 * road.MAX_GRADE:g} % either way", key="--grade-pct")
    if args.plot is not None:
        require_writable(args.plot.absolute().parent, key="--plot", context="cannot write the figure")
    speeds = np.arange(low, high + 0.5 * step, step)
    potential = png_potential(model, speeds, float(np.arctan(args.grade_pct / 100.0)), args.dt_s, args.jerk_max_mps3)
    print(potential.table())
    print("bound: the most any speed profile at that average speed can save (the fuel rate is at least its linear "
          "extension f(v) + c(v) a, whose traction part integrates to zero over a cycle; Jensen on the lower convex "
          "envelope of the cruise rate f(v)); zero wherever f is convex.")
    print(f"best cycle: one periodic cycle ({', '.join(f'{p:g}' for p in DEFAULT_PERIODS_S)} s) at the same average speed, "
          f"its fuel counted as the co-simulation does (rate at the start of each {args.dt_s:g} s step), minimised by IPOPT; "
          "what it saves beyond the bound is the forward-Euler credit of accelerating steps, which vanishes as dt -> 0.")
    if args.plot:
        plot_potential(args.plot, potential)
        print(f"figure: {args.plot}")
    return 0
