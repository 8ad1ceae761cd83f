"""Gearbox layouts (where the gearbox stands) and their seeded sampling."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from assemblylearn.config import require


@dataclass(frozen=True, kw_only=True)
class Layout:
    """Where the gearbox stands on the table, and the installed gear's tooth phase.

    x_m, y_m: the shaft axis in the robot base frame [m].
    psi_rad: the gearbox's turn about z [rad] (the shaft's faces turn with it).
    tooth_phase_rad: phase error [rad] between the two gears' teeth when the new gear
        is aligned with the shaft; 0 means in mesh, ±pitch/2 tip on tip.
    """

    x_m: float
    y_m: float
    psi_rad: float = 0.0
    tooth_phase_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in ("x_m", "y_m", "psi_rad", "tooth_phase_rad"):
            v = getattr(self, name)
            require(math.isfinite(v), f"layout.{name} must be finite, got {v}")

    def shifted(self, dx_m: float = 0.0, dy_m: float = 0.0, dpsi_rad: float = 0.0) -> Layout:
        return Layout(x_m=self.x_m + dx_m, y_m=self.y_m + dy_m, psi_rad=self.psi_rad + dpsi_rad,
                      tooth_phase_rad=self.tooth_phase_rad)


@dataclass(frozen=True, kw_only=True)
class LayoutSampling:
    """The scenario's layout distribution: nominal pose and uniform spread around it."""

    nominal_x_m: float = 0.5
    nominal_y_m: float = 0.0
    nominal_psi_deg: float = 0.0
    spread_xy_m: float = 0.030
    spread_psi_deg: float = 3.0
    random_tooth_phase: bool = True

    def __post_init__(self) -> None:
        require(self.spread_xy_m >= 0, f"layout.spread_xy_m must be >= 0, got {self.spread_xy_m}")
        require(self.spread_psi_deg >= 0,
                f"layout.spread_psi_deg must be >= 0, got {self.spread_psi_deg}")

    def nominal(self) -> Layout:
        return Layout(x_m=self.nominal_x_m, y_m=self.nominal_y_m,
                      psi_rad=math.radians(self.nominal_psi_deg))

    def sample(self, seed: int, *, pitch_rad: float) -> Layout:
        """Layout number ``seed``: nominal + U(±spread) in x, y, psi; phase U(±pitch/2)."""
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0x1A7]))
        dx, dy = rng.uniform(-self.spread_xy_m, self.spread_xy_m, size=2)
        dpsi = rng.uniform(-1.0, 1.0) * math.radians(self.spread_psi_deg)
        phase = rng.uniform(-pitch_rad / 2, pitch_rad / 2) if self.random_tooth_phase else 0.0
        return Layout(x_m=self.nominal_x_m + float(dx), y_m=self.nominal_y_m + float(dy),
                      psi_rad=math.radians(self.nominal_psi_deg) + dpsi,
                      tooth_phase_rad=float(phase))
