"""Shared pieces of the optimization tests, and a runner that a test can kill mid-trial.

``python -m tests.optimization.helpers hang STORE OPTIMIZER SEED BUDGET HANG_AT MARKER``
runs (or resumes) an optimization of ``smooth_objective`` into the trial store STORE; on
its HANG_AT-th objective call (0-based) it writes the file MARKER and sleeps, so that the
test can SIGKILL it in the middle of that trial.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from assemblylearn.optimization import (
    OptimizationConfig,
    StoreHeader,
    TrialOutcome,
    TrialStore,
    insertion_stage1_space,
    make_engine,
    run_optimization,
)
from assemblylearn.optimization.engine import Engine
from assemblylearn.optimization.loop import OptimizationResult
from assemblylearn.optimization.space import SearchSpace
from assemblylearn.seam.record import TrialRecord

SPACE = insertion_stage1_space(x_m=0.45, y_m=-0.02, psi_rad=0.1)
OPTIMUM_UNIT = np.array([0.3, 0.7, 0.55])
HANG_SECONDS = 120.0


def smooth_value(space: SearchSpace, params: dict[str, float]) -> float:
    """A smooth bowl in unit-cube coordinates (maximum 0 at OPTIMUM_UNIT) with a small,
    deterministic ripple so that values are not exactly symmetric."""
    u = space.to_unit(params)
    return float(-10.0 * np.sum((u - OPTIMUM_UNIT) ** 2) + 0.01 * math.sin(40.0 * u.sum()))


def tiny_record(value: float) -> TrialRecord:
    """A 3-sample TrialRecord carrying ``value`` in its first position (to check files)."""
    n = 3
    return TrialRecord(subtask="insert", t=np.arange(n) * 0.001, x_pos=np.full((n, 3), value),
                       x_quat=np.tile([1.0, 0, 0, 0], (n, 1)), xd_pos=np.zeros((n, 3)),
                       xd_quat=np.tile([1.0, 0, 0, 0], (n, 1)), f_hat=np.zeros((n, 6)),
                       tau=np.zeros((n, 7)), q=np.zeros((n, 7)), dq=np.zeros((n, 7)),
                       status="success", reason="")


def smooth_objective(params: dict[str, float]) -> TrialOutcome:
    value = smooth_value(SPACE, params)
    return TrialOutcome(value=value, terms={"bowl": value}, record=tiny_record(value))


def header_for(optimizer: str, seed: int, space: SearchSpace = SPACE) -> StoreHeader:
    cfg = OptimizationConfig(optimizer=optimizer)
    return StoreHeader(optimizer=optimizer, seed=seed, space=space,
                       config_hash=cfg.stage_digest("stage1"), label="test")


def small_engine(optimizer: str, seed: int, space: SearchSpace = SPACE) -> Engine:
    """Engines with options small enough for quick tests."""
    from assemblylearn.optimization import BoConfig

    options = BoConfig(n_initial=5, num_restarts=4, raw_samples=64, mc_samples=64) \
        if optimizer == "bo" else None
    return make_engine(optimizer, space, seed=seed, options=options)


def run_into(store_dir: Path, optimizer: str, seed: int, budget: int,
             objective: Callable[[dict[str, float]], TrialOutcome] = smooth_objective,
             *, resume: bool = True) -> OptimizationResult:
    with TrialStore.open(store_dir, header_for(optimizer, seed), resume=resume) as store:
        return run_optimization(SPACE, objective, small_engine(optimizer, seed), store, budget)


def _hang_main(argv: list[str]) -> None:
    store_dir, optimizer, seed, budget, hang_at, marker = argv
    calls = 0

    def objective(params: dict[str, float]) -> TrialOutcome:
        nonlocal calls
        if calls == int(hang_at):
            Path(marker).write_text("in trial\n")
            time.sleep(HANG_SECONDS)
        calls += 1
        return smooth_objective(params)

    run_into(Path(store_dir), optimizer, int(seed), int(budget), objective)


if __name__ == "__main__":
    if len(sys.argv) != 8 or sys.argv[1] != "hang":
        raise SystemExit(__doc__)
    _hang_main(sys.argv[2:])
