"""Co-simulation with SUMO: the session (the only code that imports libsumo/traci) and the loop."""
