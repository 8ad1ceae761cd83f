"""Speed of the simulated teacher: demonstrations per minute on the machine's cores."""

from __future__ import annotations

import tempfile
import time
from typing import Any

from assemblylearn.evaluation.synth import synthesize


def run_demos_benchmark(*, scenario: str = "paper", subjects: int = 2, per_subtask: int = 5,
                        workers: int = 2, seed: int = 0) -> dict[str, Any]:
    """Synthesize ``subjects`` × 3 subtasks × ``per_subtask`` demonstrations and time it.

    ``paper_set_minutes`` extrapolates to the paper's 15 × 3 × 5 set at the same rate.
    """
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = synthesize(scenario, subjects=subjects, per_subtask=per_subtask, seed=seed,
                         out_dir=tmp, workers=workers)
        wall = time.perf_counter() - t0
    n = res["n_demonstrations"]
    per_min = 60.0 * n / wall
    return {"demonstrations": n, "workers": workers, "wall_time_s": wall,
            "demonstrations_per_minute": per_min, "paper_set_minutes": 225 / per_min,
            "real_time_factor": res["sim_time_s"] / wall, "redos": res["redos"]}
