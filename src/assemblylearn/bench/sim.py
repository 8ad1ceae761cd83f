"""Simulation speed: real-time factors of free motion and contact, and the physics floor.

All numbers come from one run on one core, side by side: the scripted assembly is run
with each law while the physics step is timed separately, so the controller's cost
per step and the physics' cost per step are measured on the very same states.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from assemblylearn.robot.panda import N_JOINTS
from assemblylearn.sim.scenario import Scenario
from assemblylearn.sim.scripted import scripted_plans
from assemblylearn.sim.simulator import Simulator


class _TimedStep:
    """mj_step with its wall time accumulated: the physics' share of a controlled run."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self.steps = 0

    def __call__(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        t0 = time.perf_counter()
        mujoco.mj_step(m, d)
        self.seconds += time.perf_counter() - t0
        self.steps += 1


def _gravity_only(sim: Simulator, state: np.ndarray, n_steps: int) -> float:
    """Wall time [s] of ``n_steps`` of the same scene with gravity compensation only."""
    sim.restore(state)
    m, d = sim.model, sim.data
    bias = d.qfrc_bias
    ctrl = d.ctrl
    t0 = time.perf_counter()
    for _ in range(n_steps):
        ctrl[:] = bias[:N_JOINTS]
        mujoco.mj_step(m, d)
    return time.perf_counter() - t0


def _one_run(scenario: Scenario, layout_seed: int, law: str) -> dict[str, float]:
    sim = Simulator(scenario.sim_config(), scenario.sample_layout(layout_seed))
    timer = _TimedStep()
    sim.physics_step = timer
    plans = scripted_plans(sim, scenario.trial, law=law)
    out: dict[str, float] = {}
    contact_sim = contact_wall = contact_phys = 0.0
    contact_steps = 0
    start_contact: np.ndarray | None = None
    for plan in plans:
        if plan.subtask != "approach" and start_contact is None:
            start_contact = sim.snapshot()
        timer.seconds, timer.steps = 0.0, 0
        rec = sim.run_subtask(plan)
        steps = max(1, timer.steps)
        if plan.subtask == "approach":
            out["rtf_free"] = rec.sim_time_s / rec.wall_time_s
            out["rtf_floor_free"] = rec.sim_time_s / timer.seconds
            out["controller_us_free"] = 1e6 * (rec.wall_time_s - timer.seconds) / steps
            out["physics_us_free"] = 1e6 * timer.seconds / steps
        else:
            out[f"rtf_{plan.subtask}"] = rec.sim_time_s / rec.wall_time_s
            contact_sim += rec.sim_time_s
            contact_wall += rec.wall_time_s
            contact_phys += timer.seconds
            contact_steps += steps
        if not rec.succeeded:
            out["failed"] = 1.0
            break
    out["rtf_contact"] = contact_sim / contact_wall
    out["rtf_floor_contact"] = contact_sim / contact_phys
    out["physics_us_contact"] = 1e6 * contact_phys / contact_steps
    out["controller_us_contact"] = 1e6 * (contact_wall - contact_phys) / contact_steps
    out["controller_over_physics"] = (contact_wall - contact_phys) / contact_phys
    if start_contact is not None:
        out["rtf_gravity_only_contact"] = contact_sim / _gravity_only(
            sim, start_contact, contact_steps)
    return out


def run_sim_benchmark(scenario: Scenario, *, layout_seed: int = 0, repeats: int = 3,
                      laws: tuple[str, ...] = ("shaped", "franka"),
                      progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Medians over ``repeats`` runs of the scripted assembly, per law.

    Keys per law: ``rtf_free`` (approach, free motion), ``rtf_contact`` (insertion and
    push, in contact), ``rtf_insert``, ``rtf_push``, ``rtf_floor_contact`` (the same
    steps' physics alone, timed inside the run), ``rtf_gravity_only_contact`` (the
    contact phase's scene stepped with gravity compensation only), per-step costs
    [µs] and ``controller_over_physics`` (controller ÷ physics per step in contact).
    The top level repeats the ``shaped`` law's numbers.
    """
    results: dict[str, Any] = {"layout_seed": layout_seed, "repeats": repeats}
    for law in laws:
        runs = []
        for r in range(repeats):
            if progress:
                progress(f"{law} {r + 1}/{repeats}")
            runs.append(_one_run(scenario, layout_seed, law))
        keys = sorted(set().union(*runs))
        results[law] = {k: statistics.median(run[k] for run in runs if k in run) for k in keys}
    main = results[laws[0]]
    for k in ("rtf_free", "rtf_contact", "rtf_floor_contact", "controller_over_physics",
              "rtf_gravity_only_contact"):
        results[k] = main[k]
    return results
