"""The simulated cell's settings: scene, model mismatch, controller defaults, monitors."""

from __future__ import annotations

from dataclasses import dataclass, field

from assemblylearn.config import require
from assemblylearn.scenario.control import ImpedanceConfig
from assemblylearn.scenario.monitors import MonitorConfig
from assemblylearn.scenario.scene import GearboxConfig
from assemblylearn.scenario.task import TaskConfig


@dataclass(frozen=True, kw_only=True)
class MismatchConfig:
    """How the controller's model differs from the simulated truth (docs/design.md's defaults).

    joint_frictionloss_nm: dry friction in every joint of the truth [N·m].
    joint_damping_nms: viscous friction in every joint of the truth [N·m·s/rad].
    payload_mass_error_fraction: the controller's gear mass is (1 + this) × the truth.
    """

    enabled: bool = True
    joint_frictionloss_nm: float = 0.3
    joint_damping_nms: float = 0.0
    payload_mass_error_fraction: float = -0.15

    def __post_init__(self) -> None:
        require(self.joint_frictionloss_nm >= 0, "mismatch.joint_frictionloss_nm must be >= 0, "
                f"got {self.joint_frictionloss_nm}")
        require(self.joint_damping_nms >= 0, "mismatch.joint_damping_nms must be >= 0")
        require(self.payload_mass_error_fraction > -1,
                f"mismatch.payload_mass_error_fraction must be > -1, "
                f"got {self.payload_mass_error_fraction}")


@dataclass(frozen=True, kw_only=True)
class SimConfig:
    """The simulated cell: scene, model mismatch, controller defaults, monitors."""

    scene: GearboxConfig = field(default_factory=GearboxConfig)
    mismatch: MismatchConfig = field(default_factory=MismatchConfig)
    control: ImpedanceConfig = field(default_factory=ImpedanceConfig)
    monitors: MonitorConfig = field(default_factory=MonitorConfig)
    tcp_offset_m: float = 0.11
    robot: str = "panda"
    # a task of meshes: its parts replace the gearbox of ``scene`` (whose physics stays)
    task: TaskConfig | None = None
