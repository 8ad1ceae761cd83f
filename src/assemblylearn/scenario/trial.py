"""Timing and targets of the scripted assembly (``[trial]`` of a scenario)."""

from __future__ import annotations

from dataclasses import dataclass

from assemblylearn.config import require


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
