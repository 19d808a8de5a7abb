"""The scenario kinds (registry): ``acc``, ``png`` and ``frenet``, each turning a scenario into a
co-simulation (see :mod:`emato_sumo.kinds.base`). Imports cosim, planning, metrics, world and core.
"""

from __future__ import annotations

from emato_sumo.kinds import acc, frenet, png
from emato_sumo.kinds.base import Kind

KINDS: dict[str, Kind] = {kind.name: kind for kind in (acc.KIND, png.KIND, frenet.KIND)}
