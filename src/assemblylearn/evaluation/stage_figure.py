"""The paper's Figs. 5 and 6 for one subject's optimization: J per trial and stage."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from assemblylearn.evaluation.confirmation import CONFIRM, confirm_store
from assemblylearn.evaluation.optimization_summary import OptimizationSummary
from assemblylearn.figures import pyplot, save_figure


def penalty_band(values: list[float]) -> tuple[float, float] | None:
    """The range of J the penalised trials span, for the figures' shaded band."""
    return (min(values), max(values)) if values else None


def stage_figure(summary: OptimizationSummary, path: str | Path, *, title: str = "") -> Path:
    """The paper's Figs. 5 and 6: J per trial for each stage, penalised trials' band shaded,
    the trial the stage returns circled."""
    plt = pyplot()

    stages = summary.stages
    fig, axes = plt.subplots(1, len(stages), figsize=(5 * len(stages), 3.4), squeeze=False)
    for ax, (name, st) in zip(axes[0], stages.items(), strict=True):
        v = np.asarray(st.values, dtype=float)
        pen = np.asarray(st.penalized, dtype=bool)
        k = np.arange(1, v.size + 1)
        band = penalty_band(v[pen].tolist())
        if band is not None:
            ax.axhspan(band[0], band[1], color="tab:red", alpha=0.12, label="penalised trials")
        ax.plot(k, v, "-", color="0.6", lw=0.8)
        ax.plot(k[~pen], v[~pen], "o", ms=3.5, color="tab:blue", label="trial")
        ax.plot(k[pen], v[pen], "x", ms=4, color="tab:red")
        b = st.best_index
        if v.size and b is not None:
            ax.plot(k[b], v[b], "o", ms=11, mfc="none", mec="red", mew=1.8, label="returned")
        ax.set_title({"stage1": "insertion, sub-optimization 1", "stage2":
                      "insertion, sub-optimization 2", "push": "pushing",
                      CONFIRM: "pushing, best candidates re-run",
                      confirm_store("stage1"): "sub-optimization 1, best points re-run",
                      confirm_store("stage2"): "sub-optimization 2, best points re-run",
                      }.get(name, name)
                     + (f"\nstopped after {v.size} trials: settled" if st.stopped else ""),
                     fontsize=9 if st.stopped else None)
        ax.set_xlabel("trial")
        ax.set_ylabel("J (to maximise)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path, dpi=100)
