"""The search by touch's settings (``[search]`` of a scenario) and the parameters
optimization may tune in it; the search itself is ``skill.search``."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from assemblylearn.config import DERIVED, require
from assemblylearn.scenario.scene import GearboxConfig
from assemblylearn.seam.plan import StopCondition


@dataclass(frozen=True, kw_only=True)
class SearchParameters:
    """What optimization may tune in the search (stage 1, beside x, y, ψ).

    pitch_m: the spiral's pitch. Every point of the plane lies within p/2 of an
        Archimedean spiral of pitch p, so p ≤ 2 × the capture radius (6.6 mm) cannot miss
        the hole; 4 mm leaves room for the tracking lag.
    speed_m_s: path speed of the spiral. The capture disc (6.6 mm across) is crossed in
        about 0.15 s at 40 mm/s, time for the pressed gear to sink into the hole's mouth.
    press_n: the force pressed down with during the spiral [N]. Above the force estimate's
        noise from joint friction (~1 N); with ``SearchConfig.press_depth_m`` it sets the
        spiral's K_z.
    radius_m: where the spiral gives up. The shaft's top lies under some part of the gear
        only within the gear's tip radius (31 mm) plus half the shaft's diagonal (14 mm)
        of its axis; a descent cannot have stopped on it from further away.
    psi_sweep_rad: amplitude of the ψ sweep once the shaft's tip is in the hole's mouth.
        The square hole takes the square tip only within about 1.7° (its 0.3 mm clearance
        at the foot of the tip chamfer); parts may be placed 1.5–3° off: 4° covers them.
    probe_m: the engagement probe's amplitude. On the shaft a lateral move is blocked
        within the 0.3 mm clearance; 2 mm is far beyond it and gives a blocked probe
        f̂ ≈ K × 1.7 mm ≈ 4 N at the default stiffness, far under the 40 N reflex.
    """

    pitch_m: float = 0.004
    speed_m_s: float = 0.04
    press_n: float = 4.0
    radius_m: float = 0.045
    psi_sweep_rad: float = math.radians(4.0)
    probe_m: float = 0.002

    def __post_init__(self) -> None:
        for name in search_parameter_names():
            v = getattr(self, name)
            if name == "psi_sweep_rad":  # no sweep is a sweep
                require(math.isfinite(v) and v >= 0, f"search {name} must be >= 0, got {v}")
            else:
                require(math.isfinite(v) and v > 0, f"search {name} must be > 0, got {v}")

    def to_dict(self) -> dict[str, float]:
        return {k: float(getattr(self, k)) for k in search_parameter_names()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SearchParameters:
        """From ``to_dict``'s form; ValueError naming unknown or missing keys."""
        if not isinstance(data, Mapping):
            raise ValueError(f"search parameters must be a table, got {data!r}")
        names = set(cls().to_dict())
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"search parameters: unknown {unknown}, expected {sorted(names)}")
        try:
            return cls(**{k: float(v) for k, v in data.items()})
        except (TypeError, ValueError) as exc:
            raise ValueError(f"search parameters: {exc}") from None


def search_parameter_names() -> tuple[str, ...]:
    """The tunable parameters of the search, as ``SearchParameters`` names them (its one
    list: configs, search spaces and stored skills derive theirs from it)."""
    return tuple(f.name for f in dataclasses.fields(SearchParameters))


def config_name(name: str) -> str:
    """A parameter's name in configs, where angles are in degrees (``psi_sweep_rad`` →
    ``psi_sweep_deg``)."""
    return name[:-4] + "_deg" if name.endswith("_rad") else name


_UNITS = (("_m_s", "m/s"), ("_m", "m"), ("_n", "N"), ("_rad", "rad"))


def unit_of(name: str) -> str:
    """A parameter's unit, from the suffix of its name (``speed_m_s`` → ``m/s``)."""
    for suffix, unit in _UNITS:
        if name.endswith(suffix):
            return unit
    raise ValueError(f"no unit in the name {name!r}")


@dataclass(frozen=True, kw_only=True)
class SearchConfig:
    """The fixed part of the search (``[search]`` of a scenario); see the module docstring.

    enabled: run the insertion as a search (HMM+search); off: the paper's insertion.
    expected_engagement_m: how far below the shaft's top the taught insertion ends (docs/design.md:
        the insertion goes down to 10 mm engagement).
    contact_force_n: the press that means the descent met something [N]: twice the force
        estimate's noise from the arm's unmodelled friction and payload (≈ 1.5 N).
    top_band_m: a stop up to this far above the expected top is the shaft's top [m]: the
        teaching's spread of final heights (~1 mm) plus the press's lag.
    mouth_m: a sink this far below the stop height during the spiral means the shaft's tip
        is in the hole's mouth [m]: five times the height noise of a gear sliding on the
        shaft's top (~0.1 mm), under the 2 mm a misaligned gear sinks onto the chamfer.
    drop_m: a drop this far below the stop height means the hole took the tip [m]: more
        than the tip chamfer's 2 mm that a misaligned gear can sink onto.
    press_depth_m: the spiral's setpoint lies this far below the stop height, with K_z =
        press_n / press_depth_m [m]: deeper than ``drop_m`` (the gear can drop that far
        before its press runs out), shallower than ē_z (5 mm), so e_z never fails a spiral.
        The mouth's ψ sweep presses from this far below the drop (``drop_m`` deeper), so
        that the press stays at least ``press_n`` down to it; that is beyond ē_z, which the
        verified J#2 leaves out of its e_z test for the search's pressing phases.
    sweep_s: duration of one ψ sweep in the hole's mouth (one period) [s].
    mouth_stiffness_xy_n_per_m, mouth_stiffness_psi_nm_per_rad: K_x, K_y and K_ψ during the
        sweep: compliant, so that the chamfers centre and turn the gear. The 45° chamfers
        turn the press (4 N) into a lateral push of about as much, less the arm's joint
        friction (~1 N at the TCP); at 50 N/m the spring takes 0.17 N of it over the
        capture radius (3.3 mm); at 300 N/m a gear 3 mm off stayed on the chamfer's foot.
        At 50 N·m/rad the chamfers turn the gear 2° with 0.05 N·m.
    fall_radius_m: how far from the shaft's axis the gear's centre is when it drops off
        the shaft's top [m]: the tooth ring's tip radius (31 mm) plus the tip's half width
        (10 mm) to half its diagonal (14 mm), less the overhang a pressed gear tips over
        at. Measured: 42.0–45.0 mm, median 43.5 mm, over 36 falls in 12 directions from
        22, 30 and 38 mm off (a property of the parts, fixed before any campaign). A gear
        that fell there tells where the shaft is: the spiral's centre lay fall_radius_m − r
        from it, opposite to where the spiral of radius r fell.
    recentres: how often a gear that fell off the shaft's top searches again around the
        shaft's position estimated from where it fell.
    lift_m: how far above the stop height the gear is lifted to move to a new centre [m].
    probe_free_m: a probe that moves the TCP further than this is free [m]: three times
        the clearance, under half of any probe's amplitude (checked).
    probe_stiffness_n_per_m: K_x = K_y of the probe, whatever stiffness the insertion was
        optimized to: the controller's default. A free probe then lags its setpoint by the
        arm's friction (~1 N) / 2500 N/m ≈ 0.4 mm only; at a softer K it could fall under
        ``probe_free_m`` and read engaged.
    probe_s: duration of one probe move out (and again back) [s].
    lower_depth_m: how far below the expected top a free gear goes on looking for a
        lower surface (the installed gear's top at 15 mm, the housing's at 40 mm) [m].
    descent_speed_m_s: speed of that descent and of the finishing move [m/s].
    spiral_ramp_s: the spiral's path speed ramps up over this time [s].
    defaults: the tunable parameters' values before any optimization.
    """

    enabled: bool = False
    expected_engagement_m: float = 0.010
    contact_force_n: float = 3.0
    top_band_m: float = 0.004
    mouth_m: float = 0.0006
    drop_m: float = 0.0025
    press_depth_m: float = 0.004
    sweep_s: float = 1.5
    mouth_stiffness_xy_n_per_m: float = 50.0
    mouth_stiffness_psi_nm_per_rad: float = 50.0
    fall_radius_m: float = 0.0435
    recentres: int = 2
    lift_m: float = 0.003
    probe_free_m: float = 0.001
    probe_stiffness_n_per_m: float = 2500.0
    probe_s: float = 0.15
    lower_depth_m: float = 0.045
    descent_speed_m_s: float = 0.02
    spiral_ramp_s: float = 0.3
    defaults: SearchParameters = field(default_factory=SearchParameters)
    # the scene's (``GearboxConfig.capture_radius_m``): a scenario sets it from its own
    capture_radius_m: float = field(default=GearboxConfig().capture_radius_m,
                                    metadata={DERIVED: "the scene's capture radius"})

    def __post_init__(self) -> None:
        require(self.press_depth_m > self.drop_m > self.mouth_m,
                f"search: press_depth_m > drop_m > mouth_m expected, got {self.press_depth_m}, "
                f"{self.drop_m}, {self.mouth_m}")
        require(self.recentres >= 0, f"search.recentres must be >= 0, got {self.recentres}")
        require(self.defaults.probe_m >= 2 * self.probe_free_m,
                f"search: the probe ({self.defaults.probe_m} m) must be at least twice "
                f"probe_free_m ({self.probe_free_m} m)")
        for name in ("expected_engagement_m", "contact_force_n", "top_band_m", "mouth_m",
                     "sweep_s", "fall_radius_m", "lift_m", "probe_free_m", "probe_s",
                     "lower_depth_m", "descent_speed_m_s", "spiral_ramp_s", "press_depth_m",
                     "mouth_stiffness_xy_n_per_m", "mouth_stiffness_psi_nm_per_rad",
                     "probe_stiffness_n_per_m"):
            v = getattr(self, name)
            require(math.isfinite(v) and v > 0, f"search.{name} must be > 0, got {v}")

    @property
    def contact_stop(self) -> StopCondition:
        """The guarded moves' stop: the robot pressing down with ``contact_force_n``."""
        return StopCondition(press_n=self.contact_force_n, after_s=0.05)
