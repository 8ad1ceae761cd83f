"""The impedance controller's settings (``[control]`` of a scenario); the laws are
``control.impedance``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from assemblylearn.config import require

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class ImpedanceConfig:
    """Impedance controller settings.

    law: ``"shaped"`` (the paper's) or ``"franka"`` (libfranka's example).
    stiffness_translational_n_per_m, stiffness_rotational_nm_per_rad: default K.
    desired_inertia: how the desired inertia M of the ``shaped`` law is chosen:
        ``"arm"`` (default): M = Λ(q₀), the arm's own Cartesian inertia at the start of
        each subtask. Then H = M Λ(q)⁻¹ ≈ I over the subtask's small workspace, so the
        sensorless estimate f̂ = K (x_d − x) reads the contact wrench rather than a
        copy of it mixed across axes by the arm's inertia coupling (at the gearbox, Λ⁻¹
        couples z with x and with rotation about y nearly one to one).
        ``"diagonal"``: M = diag(mass_translational_kg, mass_rotational_kg_m2): the
        free-space dynamics decouple per axis exactly, but H = M Λ⁻¹ is far from I.
    mass_translational_kg, mass_rotational_kg_m2: the diagonal M [kg, kg·m²].
    damping_ratio: ε_D of the damping rule.
    posture_*: null-space posture spring toward the ready pose.
    """

    law: str = "shaped"
    desired_inertia: str = "arm"
    stiffness_translational_n_per_m: float = 2500.0
    stiffness_rotational_nm_per_rad: float = 500.0
    # the arm's apparent inertia 1/(Λ⁻¹)_ii at the nominal insertion pose, rounded
    mass_translational_kg: tuple[float, float, float] = (2.8, 4.0, 6.4)
    mass_rotational_kg_m2: tuple[float, float, float] = (0.15, 0.15, 0.07)
    damping_ratio: float = 1.0
    posture_stiffness_nm_per_rad: float = 10.0
    posture_damping_nms_per_rad: float = 2.0

    def __post_init__(self) -> None:
        require(self.desired_inertia in ("arm", "diagonal"),
                f"control.desired_inertia must be 'arm' or 'diagonal', "
                f"got {self.desired_inertia!r}")
        require(self.law in ("shaped", "franka"),
                f"control.law must be 'shaped' or 'franka', got {self.law!r}")
        require(self.stiffness_translational_n_per_m > 0,
                "control.stiffness_translational_n_per_m must be > 0, "
                f"got {self.stiffness_translational_n_per_m}")
        require(self.stiffness_rotational_nm_per_rad > 0,
                "control.stiffness_rotational_nm_per_rad must be > 0, "
                f"got {self.stiffness_rotational_nm_per_rad}")
        require(all(m > 0 for m in self.mass_translational_kg + self.mass_rotational_kg_m2),
                "control desired masses must all be > 0")
        require(self.damping_ratio > 0, f"control.damping_ratio must be > 0, "
                f"got {self.damping_ratio}")

    def stiffness(self) -> FloatArray:
        return np.array([self.stiffness_translational_n_per_m] * 3
                        + [self.stiffness_rotational_nm_per_rad] * 3)

    def mass(self) -> FloatArray:
        return np.array(self.mass_translational_kg + self.mass_rotational_kg_m2)
