"""The scripted assembly: minimum-jerk approach → insertion → push with a ψ wiggle.

It drives the simulator toward a *taught* location (the true one plus an offset the
robot does not know), as a hand-written robot program would, with no learning and no
optimization: the smoke test of the cell and the reference for the later stages.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from assemblylearn.config import require
from assemblylearn.demos.record import DOF_NAMES
from assemblylearn.sim.simulator import Simulator
from assemblylearn.skill.nominal import NominalSkill, NominalTrajectory
from assemblylearn.skill.plan import SubtaskPlan
from assemblylearn.skill.record import TrialRecord
from assemblylearn.skill.trajectory import min_jerk, with_psi_wiggle


@dataclass(frozen=True, kw_only=True)
class ScriptedTrialConfig:
    """Timing and targets of the scripted assembly (docs/design.md: subtasks #1–#3).

    approach_height_m: approach ends this far above the shaft top (30 mm).
    insert_engagement_m: insertion goes this far onto the shaft (10 mm).
    push_force_n: the push presses with f_z^d; its setpoint goes f_z^d / K_z below the
        seat, which makes the impedance press with that force once seated.
    wiggle_amplitude_deg, wiggle_omega_rad_s: ψ(t) = ψ₀ + α sin(ω t) during the push.
    """

    approach_duration_s: float = 3.0
    approach_hold_s: float = 0.3
    approach_height_m: float = 0.030
    insert_duration_s: float = 3.0
    insert_hold_s: float = 1.0
    insert_engagement_m: float = 0.010
    push_duration_s: float = 6.0
    push_hold_s: float = 2.0
    push_force_n: float = 15.0
    # softer in z while pushing: blocked on the teeth 15 mm above the seat, the press
    # setpoint then stays below the 40 N safety limit until the wiggle meshes the gears
    push_stiffness_z_n_per_m: float = 1500.0
    wiggle_amplitude_deg: float = 10.0
    wiggle_omega_rad_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("approach_duration_s", "insert_duration_s", "push_duration_s"):
            require(getattr(self, name) > 0, f"trial.{name} must be > 0")
        require(self.push_force_n >= 0, "trial.push_force_n must be >= 0")
        require(0 <= self.wiggle_amplitude_deg <= 45, "trial.wiggle_amplitude_deg must be in [0, 45]")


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
    seat_below_top = sim.cfg.scene.shaft.length_m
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
        amplitude_rad=math.radians(cfg.wiggle_amplitude_deg), omega_rad_s=cfg.wiggle_omega_rad_s)
    return [
        SubtaskPlan(subtask="approach", setpoint=approach, stiffness=stiff, goal="reach", law=law),
        SubtaskPlan(subtask="insert", setpoint=insert, stiffness=stiff, goal="engage",
                    engagement_m=cfg.insert_engagement_m, law=law),
        SubtaskPlan(subtask="push", setpoint=push, stiffness=push_stiff, goal="seat", law=law),
    ]


def scripted_nominal_skill(sim: Simulator, cfg: ScriptedTrialConfig) -> NominalSkill:
    """The scripted plans as a nominal skill (no demonstrations, no learning): a reference
    skill for tests and benchmarks of what runs on top of a nominal skill."""
    trajs = {}
    for p in scripted_plans(sim, cfg):
        sp = p.setpoint
        trajs[p.subtask] = NominalTrajectory(
            subtask=p.subtask, rate_hz=1 / sp.dt_s,
            t_s=np.arange(sp.n_samples, dtype=np.float64) * sp.dt_s,
            pos_m=sp.pos, quat_wxyz=sp.quat, selected=dict.fromkeys(DOF_NAMES, 0),
            log_likelihood={d: (0.0,) for d in DOF_NAMES}, details={"source": "scripted"})
    return NominalSkill(subject="scripted", subtasks=trajs)


def run_scripted_trial(sim: Simulator, cfg: ScriptedTrialConfig, *, taught_dx_m: float = 0.0,
                       taught_dy_m: float = 0.0, taught_dpsi_rad: float = 0.0,
                       law: str | None = None) -> tuple[dict[str, Any], list[TrialRecord]]:
    """Run approach → insertion → push; stop at the first failed subtask.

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
