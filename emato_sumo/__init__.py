"""emato_sumo: energy-model-aware trajectory optimisation (EMATO) co-simulated with SUMO.

The Python API (:mod:`emato_sumo.api`): ``run_scenario`` runs a scenario file or mapping and
returns its summary and results folder, ``load_scenario`` validates one, ``results_dir`` says
where a loaded scenario's runs go. They are imported on first use, so that ``import
emato_sumo`` (and the command line) stays fast.
"""

__version__ = "0.1.0"

__all__ = ["ScenarioResults", "load_scenario", "results_dir", "run_scenario"]


def __getattr__(name: str):
    if name in __all__:
        from emato_sumo import api

        return getattr(api, name)
    raise AttributeError(f"module 'emato_sumo' has no attribute {name!r}")
