"""Speed of the BO engine: seconds per suggestion at 100 observations in 10 dimensions.

The 10 dimensions are insertion stage 2's space with per-axis stiffness (x, y, z, ψ and six
K), the largest the method optimizes. The observations are a noisy smooth function of the
unit-cube point, so every timed suggestion fits the GP and maximises qLogNEI (the Sobol
shortcuts are not taken). One thread, as one core of the machine.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np

from assemblylearn.evaluation.optimize_skill import SubjectOptimization
from assemblylearn.optimization.bo_engine import BoEngine
from assemblylearn.optimization.config import OptimizationConfig
from assemblylearn.optimization.engine_config import BoConfig
from assemblylearn.optimization.space import insertion_stage2_space, pushing_space
from assemblylearn.scenario.loader import load_scenario
from assemblylearn.skill.nominal import nominal_from_plans


def run_bo_benchmark(*, n_observations: int = 100, repeats: int = 5, seed: int = 0,
                     options: BoConfig | None = None) -> dict[str, Any]:
    """Time ``repeats`` BO suggestions, each by a fresh engine told ``n_observations`` trials.

    Returns ``seconds_per_suggestion`` (median over the repeats [s]), the individual
    times, the dimension and the number of observations.
    """
    import torch


    space = insertion_stage2_space(x_m=0.5, y_m=0.0, psi_rad=0.0, z_f_m=0.2)
    rng = np.random.default_rng(seed)
    u = rng.random((n_observations, space.dim))  # (n, d)
    centre = rng.random(space.dim)  # (d,)
    values = -np.sum((u - centre) ** 2, axis=1) + 0.05 * rng.standard_normal(n_observations)  # (n,)
    history = [(space.from_unit(ui), float(v)) for ui, v in zip(u, values, strict=True)]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    times: list[float] = []
    used_model = True
    try:
        for r in range(repeats):
            engine = BoEngine(space, seed=seed + r, options=options)
            engine.replay(history)
            t0 = time.perf_counter()
            engine.ask()
            times.append(time.perf_counter() - t0)
            used_model = used_model and engine.n_sobol_fallbacks_ == 0
    finally:
        torch.set_num_threads(threads)
    return {"seconds_per_suggestion": statistics.median(times), "suggestion_seconds": times,
            "dimensions": space.dim, "observations": n_observations, "threads": 1,
            "gp_used": used_model}


def run_trials_benchmark(*, scenario: str = "paper", n_trials: int = 6, seed: int = 0
                         ) -> dict[str, Any]:
    """Simulated optimization trials per minute on one core: insertion and pushing trials
    of the scripted skill at random parameters of their search spaces, as the optimizer
    runs them (restore the subtask's start, run, score)."""
    from assemblylearn.sim.scripted import scripted_plans
    from assemblylearn.sim.simulator import Simulator

    sc = load_scenario(scenario)
    cfg = OptimizationConfig()
    sim = Simulator(sc.sim_config(), sc.teaching_layout(seed, 0))
    opt = SubjectOptimization(sc, nominal_from_plans(scripted_plans(sim, sc.trial)), seed=seed, subject=0,
                              cfg=cfg)
    xf = opt.insert_final
    s2 = insertion_stage2_space(x_m=xf[0], y_m=xf[1], psi_rad=xf[5], z_f_m=xf[2], cfg=cfg.stage2)
    rng = np.random.default_rng(seed)
    best = s2.from_unit(np.full(s2.dim, 0.5))
    start, _ = opt.push_start(best)
    push = opt.push_objective(start, best)
    s3 = pushing_space(z_opt_m=float(opt.push_final[2]), cfg=cfg.push)
    out: dict[str, Any] = {}
    for name, space, objective in (("insert", s2, opt.insert_objective), ("push", s3, push)):
        t0 = time.perf_counter()
        for _ in range(n_trials):
            objective(space.from_unit(rng.random(space.dim)))
        per_trial = (time.perf_counter() - t0) / n_trials
        out[f"{name}_trials_per_minute"] = 60.0 / per_trial
    out["trials_per_minute"] = 60.0 / (60.0 / out["insert_trials_per_minute"] * 110 / 140
                                       + 60.0 / out["push_trials_per_minute"] * 30 / 140)
    return out
