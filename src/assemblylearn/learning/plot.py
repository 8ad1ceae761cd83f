"""The paper's Fig. 3 for a learned skill: per subtask, six DoF panels (x, y, z [mm],
φ, θ, ψ [deg]) with every demonstration overlaid, the one each DoF selected drawn bold,
and the smoothed nominal trajectory dashed. Drawn by ``assemblylearn.demos.plot`` (the
same figure as ``demos show``, with the learner's selection and result added) on the
Agg backend, written as PNG.
"""

from __future__ import annotations

from pathlib import Path

from assemblylearn.demos.plot import plot_demonstrations
from assemblylearn.learning.learner import SkillLearning


def plot_learning(learning: SkillLearning, path: str | Path) -> Path:
    """Write the figure of ``learning`` to ``path`` (PNG); returns the path."""
    demos = [d for group in learning.demonstrations.values() for d in group]
    highlight = {s: r.selected for s, r in learning.subtasks.items()}
    overlays = {s: r.smoothed_pose for s, r in learning.subtasks.items()}
    title = (f"subject {learning.subject}: demonstrations, selected ({learning.config.selection}, "
             f"bold) and smoothed nominal trajectory (dashed)")
    return plot_demonstrations(demos, path, highlight=highlight, overlays=overlays, title=title)
