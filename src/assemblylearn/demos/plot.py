"""Figures of demonstrations: the paper's Fig. 3 layout (six DoF panels per subtask)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from assemblylearn.demos.record import SUBTASKS, Demonstration
from assemblylearn.figures import pyplot, save_figure
from assemblylearn.seam.plan import DOF_NAMES

_UNITS = ("mm", "mm", "mm", "deg", "deg", "deg")


def plot_demonstrations(demos: Sequence[Demonstration], path: str | Path, *,
                        highlight: dict[str, dict[str, int]] | None = None,
                        overlays: dict[str, np.ndarray] | None = None,
                        title: str | None = None) -> Path:
    """Rows: subtasks present; columns: x, y, z [mm], φ, θ, ψ [deg]; every demo overlaid.

    highlight: per subtask and DoF, the index (within that subtask, file order) of a
    demonstration to draw bold (the learner's selection). overlays: per subtask a pose
    array, shape (n, 6) [m, rad], drawn dashed (e.g. the smoothed nominal trajectory).
    """
    plt = pyplot()

    subtasks = [s for s in SUBTASKS if any(d.subtask == s for d in demos)]
    fig, axes = plt.subplots(len(subtasks), 6, figsize=(18, 3.0 * len(subtasks)), squeeze=False)
    for row, sub in enumerate(subtasks):
        group = [d for d in demos if d.subtask == sub]
        for col, dof in enumerate(DOF_NAMES):
            ax = axes[row][col]
            scale = 1000.0 if col < 3 else 180.0 / math.pi
            chosen = (highlight or {}).get(sub, {}).get(dof)
            for k, d in enumerate(group):
                bold = chosen == k
                ax.plot(d.t, d.pose[:, col] * scale, lw=2.2 if bold else 0.9,
                        alpha=1.0 if bold else 0.7, label=f"demo {k}" + (" (selected)" if bold else ""),
                        zorder=3 if bold else 2)
            if overlays and sub in overlays:
                ov = overlays[sub]
                t = np.arange(ov.shape[0]) / group[0].rate_hz
                ax.plot(t, ov[:, col] * scale, "k--", lw=1.2, label="nominal (smoothed)", zorder=4)
            ax.set_title(f"{sub}: {dof}", fontsize=9)
            ax.set_xlabel("t [s]", fontsize=8)
            ax.set_ylabel(f"{dof} [{_UNITS[col]}]", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
        axes[row][0].legend(fontsize=6, loc="best")
    if title:
        fig.suptitle(title)
    return save_figure(fig, path, dpi=90)
