"""Fitting the differentiable fuel model (paper Section II) from SUMO emission classes and engine maps."""
