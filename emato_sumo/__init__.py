"""emato_sumo: energy-model-aware trajectory optimisation (EMATO) co-simulated with SUMO."""

__version__ = "0.1.0"
