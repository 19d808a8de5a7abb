"""Co-simulation with SUMO: the session (the only code that imports libsumo/traci), SUMO's state
as the controllers see it, the controllers, the predictions and the loop. Imports planning, world and core.
"""
