"""Thresholds of the state monitors and of the robot's safety reflexes (``[monitors]``)."""

from __future__ import annotations

from dataclasses import dataclass

from assemblylearn.config import require


@dataclass(frozen=True, kw_only=True)
class MonitorConfig:
    """Thresholds of the state monitors and the robot's safety reflexes.

    safety_force_n: an estimated external force above this stops the robot (the real
        Panda's reflex) [N]. saturation_time_s: torque saturation this long stops it.
    seated_tolerance_m: gear bottom within this of the shoulder counts as seated.
    axis_tolerance_m: gear axis within this of the shaft axis counts as on axis.
    meshed_tolerance_deg: tooth phase error within this counts as meshed. A seated gear's
        teeth overlap the installed gear's over their whole face, so they can only be
        interleaved; the tolerance separates that from a gear that is not down. 3° is a
        quarter pitch: pressed flank to flank by the ψ wiggle, meshed gears read up to
        ±1.3° (±0.38° of backlash plus the contacts' compliance), so 1° failed gears that
        were in mesh.
    engage_tolerance_m: an ``engage`` goal is met this short of its depth.
    check_interval_steps: how often MuJoCo's warning counters are read [steps]. The
        reflexes (force, saturation, joint speed, state jumps) act at every step inside
        the compiled loop; a failure is dated to its exact step and the trial cut there.
    """

    safety_force_n: float = 40.0
    saturation_time_s: float = 0.05
    seated_tolerance_m: float = 0.001
    axis_tolerance_m: float = 0.001
    meshed_tolerance_deg: float = 3.0
    engage_tolerance_m: float = 0.001
    check_interval_steps: int = 100

    def __post_init__(self) -> None:
        require(self.safety_force_n > 0, f"monitors.safety_force_n must be > 0, "
                f"got {self.safety_force_n}")
        require(self.saturation_time_s > 0, "monitors.saturation_time_s must be > 0")
        require(self.check_interval_steps >= 1, "monitors.check_interval_steps must be >= 1")
