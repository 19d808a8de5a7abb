"""Planners: plain Python over arrays and dataclasses that never import libsumo; their solver in
:mod:`emato_sumo.planning.solver`. Imports world and core.

A planner gets an ego state, a prediction of its surroundings (a leader, traffic) and the
slope along the predicted path, and returns a :class:`~emato_sumo.planning.types.Plan`.
"""
