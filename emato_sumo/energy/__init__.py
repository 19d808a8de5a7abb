"""Fitting the differentiable fuel model (paper Section II) from SUMO emission classes and engine
maps, and the PnG potential. Imports world and core (SUMO's tools only as programs).
"""
