"""The paper's Fig. 3 for a learned skill is drawn to a PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from assemblylearn.learning.learner import learn_skill
from assemblylearn.learning.plot import plot_learning
from assemblylearn.learning.synthetic import synthetic_set


def test_figure_is_written(tmp_path: Path) -> None:
    demos = [d for k, s in enumerate(("approach", "push"))
             for d in synthetic_set(np.random.default_rng(k), duration_s=2.0, subtask=s,
                                    n_demos=3)[0]]
    learned = learn_skill(demos, subtasks=("approach", "push"))
    out = plot_learning(learned, tmp_path / "fig" / "learn.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000
