"""The physical world: vehicle models and their physics, slope profiles, the road geometry,
drive cycles and the SUMO networks, with their packaged data. Imports only core and errors.
"""
