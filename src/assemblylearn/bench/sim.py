"""Simulation speed: real-time factors of free motion and contact, and the physics floor.

All numbers come from one run on one core, side by side. Each subtask of the scripted
assembly runs closed loop; then its recorded torques are replayed open loop from the
same start state. MuJoCo is deterministic, so the replay steps through the very same
states (checked bit for bit): its time is the physics floor, and the difference is
what the controller costs per step.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from assemblylearn.robot.panda import N_JOINTS
from assemblylearn.scenario.loader import Scenario
from assemblylearn.scenario.scene import TOOTH_MODELS
from assemblylearn.sim import fastloop
from assemblylearn.sim.scripted import scripted_plans
from assemblylearn.sim.simulator import Simulator


def _physics_state(sim: Simulator) -> np.ndarray:
    """Time, positions, velocities and activations: what the physics' steps determine (a
    run that stopped leaves its last, unapplied torque in ``ctrl``, which a replay does not)."""
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(sim.model, spec))
    mujoco.mj_getState(sim.model, sim.data, state, spec)
    return state


def _replay_seconds(sim: Simulator, state: np.ndarray, tau: np.ndarray) -> float:
    """Wall time [s] of the physics alone on the same states: the run's torques replayed."""
    sim.restore(state)
    m, d = sim.model, sim.data
    t0 = time.perf_counter()
    fastloop.replay_steps(m._address, d._address, d.ctrl, tau)
    return time.perf_counter() - t0


def _gravity_only_seconds(sim: Simulator, state: np.ndarray, n_steps: int) -> float:
    """Wall time [s] of ``n_steps`` of the same scene with gravity compensation only."""
    sim.restore(state)
    m, d = sim.model, sim.data
    t0 = time.perf_counter()
    fastloop.gravity_only_steps(m._address, d._address, d.ctrl, d.qfrc_bias[:N_JOINTS],
                                n_steps)
    return time.perf_counter() - t0


def _one_run(scenario: Scenario, layout_seed: int, law: str) -> dict[str, float]:
    sim = Simulator(scenario.sim_config(), scenario.sample_layout(layout_seed))
    plans = scripted_plans(sim, scenario.trial, law=law)
    out: dict[str, float] = {}
    contact_sim = contact_wall = contact_phys = 0.0
    contact_steps = 0
    start_contact: np.ndarray | None = None
    for plan in plans:
        start = sim.snapshot()
        if plan.subtask != "approach" and start_contact is None:
            start_contact = start
        rec = sim.run_subtask(plan)
        end = _physics_state(sim)
        # the torques the physics received (a stopped run logs one it never applied)
        phys = _replay_seconds(sim, start, rec.tau[:sim.steps_applied])
        if not np.array_equal(_physics_state(sim), end):
            raise RuntimeError("replay diverged from the closed-loop run: not deterministic")
        steps = rec.t.size
        if plan.subtask == "approach":
            out["rtf_free"] = rec.sim_time_s / rec.wall_time_s
            out["rtf_floor_free"] = rec.sim_time_s / phys
            out["controller_us_free"] = 1e6 * (rec.wall_time_s - phys) / steps
            out["physics_us_free"] = 1e6 * phys / steps
        else:
            out[f"rtf_{plan.subtask}"] = rec.sim_time_s / rec.wall_time_s
            contact_sim += rec.sim_time_s
            contact_wall += rec.wall_time_s
            contact_phys += phys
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
        out["rtf_gravity_only_contact"] = contact_sim / _gravity_only_seconds(
            sim, start_contact, contact_steps)
    return out


def _medians(runs: list[dict[str, float]]) -> dict[str, float]:
    keys = sorted(set().union(*runs))
    return {k: statistics.median(run[k] for run in runs if k in run) for k in keys}


def run_sim_benchmark(scenario: Scenario, *, layout_seed: int = 0, repeats: int = 3,
                      laws: tuple[str, ...] = ("shaped", "franka"),
                      tooth_models: tuple[str, ...] = TOOTH_MODELS,
                      progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Medians over ``repeats`` runs of the scripted assembly, per law and tooth model.

    Keys per law: ``rtf_free`` (approach, free motion), ``rtf_contact`` (insertion and
    push, in contact), ``rtf_insert``, ``rtf_push``, ``rtf_floor_contact`` (the same
    steps' physics alone, timed inside the run), ``rtf_gravity_only_contact`` (the
    contact phase's scene stepped with gravity compensation only), per-step costs
    [µs] and ``controller_over_physics`` (controller ÷ physics per step in contact).
    The laws run the scenario's own teeth; ``teeth`` holds the first law's figures
    with each of ``tooth_models``, and ``teeth_speedup`` each other model's contact
    real-time factor over the scenario's, from runs interleaved with the laws' (same
    machine, same minutes, paired run by run). The top level repeats the first law's numbers.
    """
    results: dict[str, Any] = {"layout_seed": layout_seed, "repeats": repeats,
                               "tooth_model": scenario.scene.gear.tooth_model}
    # a task of meshes has no teeth: its parts' pieces are what it runs
    others = ([] if scenario.is_mesh_task
              else [t for t in tooth_models if t != scenario.scene.gear.tooth_model])
    runs: dict[str, list[dict[str, float]]] = {law: [] for law in laws}
    teeth_runs: dict[str, list[dict[str, float]]] = {t: [] for t in others}
    for r in range(repeats):
        for law in laws:
            if progress:
                progress(f"{law} {r + 1}/{repeats}")
            runs[law].append(_one_run(scenario, layout_seed, law))
        for t in others:
            if progress:
                progress(f"{laws[0]}, {t} teeth {r + 1}/{repeats}")
            teeth_runs[t].append(_one_run(scenario.with_tooth_model(t), layout_seed, laws[0]))
    for law in laws:
        results[law] = _medians(runs[law])
    main = results[laws[0]]
    results["teeth"] = {scenario.scene.gear.tooth_model: main}
    results["teeth"].update({t: _medians(teeth_runs[t]) for t in others})
    results["teeth_speedup"] = {
        t: statistics.median(other["rtf_contact"] / own["rtf_contact"]
                             for own, other in zip(runs[laws[0]], teeth_runs[t], strict=True))
        for t in others}
    for k in ("rtf_free", "rtf_contact", "rtf_floor_contact", "controller_over_physics",
              "rtf_gravity_only_contact"):
        results[k] = main[k]
    return results
