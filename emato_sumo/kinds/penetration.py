"""Mixed traffic: which vehicles are automated (the ``acc.penetration`` and ``frenet.penetration`` blocks).

A platoon of ``n`` vehicles follows the drive-cycle leader (``acc.platoon_size``), or a stream
of ``n`` vehicles enters the highway (``traffic.inflow``); a share ``p`` of them is driven by
the scenario's algorithm (an EMATO variant, Quintic, QF-M, SUMO-ACC...), the others by SUMO's
driver of the ``sumo_driver`` block, each reacting to whatever is around it. Which ones is
decided once, before the run (docs/method.md section 6.7), by their index ``i``: the position
behind the leader, or the order of entry into the stream:

- ``interleaved`` (the default): vehicle ``i`` (0 = first behind the leader, or first to enter) is automated
  when ``(p i + c) mod 1 < p`` with the offset ``c = (p + 1/2) mod 1``. Evaluated as
  ``floor(p (i + 1) + 1/2) - floor(p i + 1/2) = 1`` in exact rational arithmetic (the same rule), whose
  sum over ``i < n`` telescopes to ``floor(p n + 1/2)``: exactly ``p n`` rounded (half up)
  automated vehicles for every ``n`` and ``p``, spread evenly (``p = 0.25``: every fourth,
  from vehicle 1; ``p = 0.1`` of 10: vehicle 4, mid-platoon);
- ``random``: as many automated vehicles, at positions drawn with ``seed``.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Literal

import numpy as np
from pydantic import Field

from emato_sumo.core.config import StrictModel

PLACEMENTS = ("interleaved", "random")
HALF = Fraction(1, 2)
MAX_DENOMINATOR = 1_000_000  # a share is read as the nearest fraction with at most this denominator (exact for 6 decimals)
SHARE_KEY = "share"  # the block's key of p (what a penetration sweep sweeps over)
HUMAN_ROLE = "human"  # the timeseries role (and vType) of the SUMO-driven vehicles of mixed traffic


class Penetration(StrictModel):
    """The ``acc.penetration`` / ``frenet.penetration`` block: a share of the platoon or of the
    stream automated, the rest SUMO's drivers."""

    share: float = Field(default=0.0, ge=0, le=1, description="p, the share of the vehicles (the platoon's acc.platoon_size, or the "
                         "stream's traffic.inflow) driven by the scenario's algorithm (the others: SUMO's driver of the sumo_driver "
                         "block); 0 (the default): all SUMO's drivers; sweepable")
    placement: Literal[PLACEMENTS] = Field(  # type: ignore[valid-type]
        default="interleaved", description="interleaved: vehicle i (0 = first behind the leader, or first to enter the stream) is "
        "automated when (p i + c) mod 1 < p, "
        "c = (p + 1/2) mod 1, giving exactly round(p n) (half up) automated vehicles | random: as many, at positions drawn with seed")
    seed: int = Field(default=0, ge=0, le=2**31 - 1, description="the draw of placement: random (not SUMO's seed)")
    baseline: bool = Field(default=True, description="a sweep over this block's share also runs share 0 (every vehicle SUMO's "
                           "driver), the baseline, when its list lacks it")

    def automated(self, n: int) -> tuple[bool, ...]:
        """Whether each of ``n`` vehicles (0 = first behind the leader, or first to enter) is automated."""
        return automated_positions(self.share, n, self.placement, self.seed)


def _exact(share: float) -> Fraction:
    """``share`` as the fraction it was written as (0.7 -> 7/10, not the nearest binary number),
    so that the rule has no rounding error at its boundaries."""
    return Fraction(share).limit_denominator(MAX_DENOMINATOR)


def automated_count(share: float, n: int) -> int:
    """How many of ``n`` vehicles a share ``share`` automates: ``floor(share n + 1/2)``."""
    return math.floor(_exact(share) * n + HALF)


def automated_positions(share: float, n: int, placement: str = "interleaved", seed: int = 0) -> tuple[bool, ...]:
    """Whether each of ``n`` vehicles is automated at share ``share`` (see the module doc)."""
    if placement == "random":
        chosen = set(np.random.default_rng(seed).choice(n, size=automated_count(share, n), replace=False).tolist())
        return tuple(i in chosen for i in range(n))
    p = _exact(share)
    return tuple(math.floor(p * (i + 1) + HALF) - math.floor(p * i + HALF) == 1 for i in range(n))


def with_baseline(sweep: dict[str, tuple], key: str, baseline: bool) -> dict[str, tuple]:
    """``sweep`` with the baseline share 0 first in the list of ``key`` (the share's dotted
    key) when ``baseline`` asks for it and the list lacks it."""
    values = sweep.get(key)
    if not baseline or values is None or any(isinstance(v, (int, float)) and v == 0 for v in values):
        return sweep
    return {**sweep, key: (0.0, *values)}
