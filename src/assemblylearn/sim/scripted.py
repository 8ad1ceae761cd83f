"""The scripted assembly: minimum-jerk approach → insertion → push with a ψ wiggle.

It drives the simulator toward a *taught* location (the true one plus an offset the
robot does not know), as a hand-written robot program would, with no learning and no
optimization: the smoke test of the cell and the reference for the later stages.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from assemblylearn.scenario.trial import ScriptedTrialConfig
from assemblylearn.seam.plan import SubtaskPlan
from assemblylearn.seam.record import TrialRecord
from assemblylearn.seam.trajectory import min_jerk, with_psi_wiggle
from assemblylearn.sim.simulator import Simulator


def scripted_plans(sim: Simulator, cfg: ScriptedTrialConfig, *, taught_dx_m: float = 0.0,
                   taught_dy_m: float = 0.0, taught_dpsi_rad: float = 0.0,
                   law: str | None = None) -> list[SubtaskPlan]:
    """The three subtask plans toward the taught location, from the robot's current pose."""
    dt = sim.dt_s
    stiff = sim.cfg.control.stiffness()
    off = {"dx_m": taught_dx_m, "dy_m": taught_dy_m, "dpsi_rad": taught_dpsi_rad}
    p0, q0 = sim.tcp_pose()
    p_app, q_app = sim.shaft_top_pose(height_m=cfg.approach_height_m, **off)
    p_ins, _ = sim.shaft_top_pose(height_m=-cfg.insert_engagement_m, **off)
    seat_below_top = sim.seat_below_top_m
    push_stiff = stiff.copy()
    push_stiff[2] = cfg.push_stiffness_z_n_per_m
    press = cfg.push_force_n / push_stiff[2]
    p_push, _ = sim.shaft_top_pose(height_m=-seat_below_top - press, **off)
    approach = min_jerk(pos0=p0, quat0=q0, pos1=p_app, quat1=q_app,
                        duration_s=cfg.approach_duration_s, dt_s=dt, hold_s=cfg.approach_hold_s)
    insert = min_jerk(pos0=p_app, quat0=q_app, pos1=p_ins, quat1=q_app,
                      duration_s=cfg.insert_duration_s, dt_s=dt, hold_s=cfg.insert_hold_s)
    push = with_psi_wiggle(
        min_jerk(pos0=p_ins, quat0=q_app, pos1=p_push, quat1=q_app,
                 duration_s=cfg.push_duration_s, dt_s=dt, hold_s=cfg.push_hold_s),
        # the wiggle meshes teeth: without a partner the push goes straight
        amplitude_rad=math.radians(cfg.wiggle_amplitude_deg) if sim.has_partner else 0.0,
        omega_rad_s=cfg.wiggle_omega_rad_s)
    return [
        SubtaskPlan(subtask="approach", setpoint=approach, stiffness=stiff, goal="reach", law=law),
        SubtaskPlan(subtask="insert", setpoint=insert, stiffness=stiff, goal="engage",
                    engagement_m=cfg.insert_engagement_m, law=law),
        SubtaskPlan(subtask="push", setpoint=push, stiffness=push_stiff, goal="seat", law=law),
    ]


def run_scripted_trial(sim: Simulator, cfg: ScriptedTrialConfig, *, taught_dx_m: float = 0.0,
                       taught_dy_m: float = 0.0, taught_dpsi_rad: float = 0.0,
                       law: str | None = None) -> tuple[dict[str, Any], list[TrialRecord]]:
    """Run approach → insertion → push; stop at the first failed subtask, the simulator's
    verdicts included: the cell's smoke test, not a skill (``skill.run_skill`` goes on past
    a verdict only the simulator sees).

    Returns the summary (status, reason, seated, meshed, engagement_m, axis_error_m,
    sim_time_s, wall_time_s, subtask) and the records of the subtasks that ran.
    """
    wall0 = time.perf_counter()
    records: list[TrialRecord] = []
    plans = scripted_plans(sim, cfg, taught_dx_m=taught_dx_m, taught_dy_m=taught_dy_m,
                           taught_dpsi_rad=taught_dpsi_rad, law=law)
    for plan in plans:  # each plan starts where the previous one's setpoint ended
        rec = sim.run_subtask(plan)
        records.append(rec)
        if not rec.succeeded:
            break
    last = records[-1]
    assert last.truth is not None  # the simulator fills it
    s = last.truth.final
    summary: dict[str, Any] = {
        "status": "success" if all(r.succeeded for r in records) and len(records) == 3
        else "failed",
        "reason": "" if last.succeeded else f"{last.subtask}: {last.reason}",
        "seated": bool(s["seated"]),
        "meshed": bool(s["meshed"]),
        "engagement_m": float(s["engagement_m"]),
        "axis_error_m": float(s["axis_error_m"]),
        "sim_time_s": float(sum(r.sim_time_s for r in records)),
        "wall_time_s": time.perf_counter() - wall0,
        "failed_subtask": None if last.succeeded else last.subtask,
        "phase_error_deg": math.degrees(float(s["phase_error_rad"])),
        "max_force_n": float(max(np.max(np.linalg.norm(r.f_hat[:, :3], axis=1))
                                 for r in records)),
    }
    return summary, records
