"""Figures of a fit, in the style of the paper's Fig. 2 (matplotlib, written as PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from emato_sumo.core.io import atomic_path
from emato_sumo.energy.engine_map import EngineMap
from emato_sumo.energy.polynomial import FuelFit


def plot_fit(path: Path, v_mps: np.ndarray, a_traction_mps2: np.ndarray, rate_mlps: np.ndarray, fuel_fit: FuelFit,
             engine: EngineMap | None = None, gear: np.ndarray | None = None) -> Path:
    """Panels: [the engine map,] the fitted surface over the sampled points, the residuals
    [%] over (v, a_t) [, the ECO gear]. Returns ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = 2 + (engine is not None) + (gear is not None)
    figure, axes = plt.subplots(1, panels, figsize=(4.2 * panels, 3.6), constrained_layout=True)
    axes = list(np.atleast_1d(axes))
    if engine is not None:
        ax = axes.pop(0)
        speed, torque = np.meshgrid(engine.speed_rpm, engine.torque_nm, indexing="ij")
        shown = ax.contourf(speed, torque, engine.fuel_mlps, levels=20)
        figure.colorbar(shown, ax=ax, label="fuel rate [mL/s]")
        ax.set(xlabel="engine speed [rpm]", ylabel="torque [N m]", title="engine map")
    ax = axes.pop(0)
    v_grid, a_grid = np.meshgrid(np.linspace(0, np.max(v_mps), 60), np.linspace(0, np.max(a_traction_mps2), 60))
    shown = ax.contourf(v_grid, a_grid, fuel_fit.rate(v_grid.ravel(), a_grid.ravel()).reshape(v_grid.shape), levels=20)
    ax.scatter(v_mps, a_traction_mps2, s=2, c="k", alpha=0.3)
    figure.colorbar(shown, ax=ax, label="fitted rate [mL/s]")
    ax.set(xlabel="v [m/s]", ylabel="a_t [m/s²]", title=f"fit ({fuel_fit.accuracy_pct:.2f} % accuracy)")
    ax = axes.pop(0)
    residual = 100.0 * (fuel_fit.rate(v_mps, a_traction_mps2) - rate_mlps) / rate_mlps
    limit = max(float(np.max(np.abs(residual))), 1e-6)
    shown = ax.scatter(v_mps, a_traction_mps2, c=residual, s=6, cmap="coolwarm", vmin=-limit, vmax=limit)
    figure.colorbar(shown, ax=ax, label="residual [%]")
    ax.set(xlabel="v [m/s]", ylabel="a_t [m/s²]", title="residuals")
    if gear is not None:
        ax = axes.pop(0)
        shown = ax.scatter(v_mps, a_traction_mps2, c=gear + 1, s=6, cmap="viridis")
        figure.colorbar(shown, ax=ax, label="gear")
        ax.set(xlabel="v [m/s]", ylabel="a_t [m/s²]", title="ECO gear")
    with atomic_path(path) as partial:
        figure.savefig(partial, dpi=120, format="png")
    plt.close(figure)
    return Path(path)
