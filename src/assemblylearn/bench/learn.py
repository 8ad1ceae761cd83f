"""Learning speed: one subtask of 5 demonstrations × 6 DoF × 10 s at 1 kHz, on one core.

docs/design.md's target is < 0.5 s for the whole of ``learn_subtask``: features, codebooks and
HMMs of the six DoFs, and the six smoothing splines. The demonstrations are a synthetic
set (``assemblylearn.learning.synthetic``, one pausing demonstration among them); one
untimed run first loads and warms everything up, then the median of ``repeats`` runs is
reported, with BLAS limited to one thread.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from assemblylearn.learning.config import LearningConfig
from assemblylearn.learning.learner import learn_subtask, select_subtask
from assemblylearn.learning.synthetic import synthetic_set

TARGET_S = 0.5


def run_learn_benchmark(*, repeats: int = 5, seed: int = 0, n_demos: int = 5,
                        duration_s: float = 10.0, rate_hz: float = 1000.0) -> dict[str, Any]:
    """Median wall time [s] of learning one subtask (``seconds``), and of its selection
    part alone (``selection_seconds``), over ``repeats`` runs."""
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    demos, _ = synthetic_set(np.random.default_rng(seed), flaw="pause", n_demos=n_demos,
                             duration_s=duration_s, rate_hz=rate_hz)
    cfg = LearningConfig()
    full: list[float] = []
    select: list[float] = []
    with threadpool_limits(limits=1):
        learn_subtask(demos, cfg)
        for _ in range(repeats):
            t0 = time.perf_counter()
            learn_subtask(demos, cfg)
            full.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            select_subtask(demos, cfg)
            select.append(time.perf_counter() - t0)
    return {"seconds": statistics.median(full), "seconds_min": min(full),
            "selection_seconds": statistics.median(select), "repeats": repeats,
            "n_demos": n_demos, "n_dofs": 6, "duration_s": duration_s, "rate_hz": rate_hz,
            "target_s": TARGET_S}
