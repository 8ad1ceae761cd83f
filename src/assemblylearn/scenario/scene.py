"""The gearbox scene as data (``[scene.*]`` of a scenario): its parts' dimensions and
physics. ``sim.scene`` builds MuJoCo's model from it."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from assemblylearn.config import require

# The teeth's collision shapes (see the module docstring). MuJoCo instructions per step
# of the scripted push (callgrind, layout 0, each model's own closed-loop run): prism
# meshes 413 k; cylinder pins 337 k, capsule pins 326 k, cylinder pins on capsule pins
# (the default) 332 k, box teeth on capsule pins 363 k; the scene before its solids were
# solid, 351 k. Capsules on both gears are the cheapest but roll off the shaft top's edge
# where a tooth's flat end would rest. A box root under each pin, into the web, would close
# the pin rim's 1.8 mm void, which nothing can pass (tests), for 51 k more (383 k).
TOOTH_MODELS = ("prism", "pin")


@dataclass(frozen=True, kw_only=True)
class ShaftConfig:
    """Square shaft turning on a vertical bearing, with a chamfered tip and a shoulder."""

    side_m: float = 0.020
    length_m: float = 0.030  # above the shoulder; shorter than palm-to-TCP (0.05 m)
    tip_chamfer_m: float = 0.002
    shoulder_half_width_m: float = 0.016  # a square collar under the gear's hub
    shoulder_height_m: float = 0.010
    bearing_frictionloss_nm: float = 0.02
    bearing_damping_nms: float = 0.005
    # what turns with the shaft (its gear train), reflected to its axis; the bare shaft's
    # 5e-5 kg·m² let a contact impulse spin it at 100 rad/s
    bearing_armature_kg_m2: float = 0.002

    def __post_init__(self) -> None:
        require(self.side_m > 0, f"shaft.side_m must be > 0, got {self.side_m}")
        require(0 < self.tip_chamfer_m < self.side_m / 2,
                f"shaft.tip_chamfer_m must be in (0, side_m/2), got {self.tip_chamfer_m}")
        require(self.length_m > self.tip_chamfer_m,
                f"shaft.length_m must exceed tip_chamfer_m, got {self.length_m}")
        require(self.shoulder_half_width_m > self.side_m / 2,
                f"shaft.shoulder_half_width_m must exceed the shaft's half side "
                f"({self.side_m / 2:.4f} m), got {self.shoulder_half_width_m}")
        require(self.shoulder_height_m > 0,
                f"shaft.shoulder_height_m must be > 0, got {self.shoulder_height_m}")
        require(self.bearing_frictionloss_nm >= 0 and self.bearing_damping_nms >= 0,
                "shaft bearing friction and damping must be >= 0")


@dataclass(frozen=True, kw_only=True)
class GearConfig:
    """Spur gear geometry shared by both gears, and the square hole of the one to assemble."""

    module_m: float = 0.002
    n_teeth: int = 30
    thickness_m: float = 0.015
    pressure_angle_deg: float = 20.0
    backlash_m: float = 0.0004  # straight-sided teeth interfere by 0.14 mm at 0.2 mm
    tooth_end_chamfer_m: float = 0.002
    tooth_end_width_fraction: float = 0.35
    hole_clearance_m: float = 0.0003  # per side, between hole and shaft
    hole_chamfer_m: float = 0.001
    hub_wall_m: float = 0.006
    # the teeth's flanks run on this far below the root circle, where neighbouring teeth
    # overlap: the rim under the teeth (1.25 module, as deep as the tooth's dedendum)
    rim_depth_m: float = 0.0025
    # the hub and the rim stand out of the web's bottom face by this much, as on most
    # cast or machined gears: a seated gear rests on its hub alone
    hub_projection_m: float = 0.0005
    # "pin": round pins around a round web, the cheaper contacts; "prism": each tooth the
    # tapered, end-chamfered convex mesh of geometry.tooth_prism, whose flanks form the rim
    # (see TOOTH_MODELS)
    tooth_model: str = "pin"
    # prism teeth: boxes around the hub (a multiple of 4, so that they and the hub's square
    # leave no gap, see _web_geoms); with 8 the web's corners stay 0.2 mm inside the root
    # circle. Pin teeth: the web is round (see _web_geoms) and this is not used.
    web_sectors: int = 8
    mass_kg: float = 0.33  # a steel gear of this size (7850 kg/m³ × its volume)

    def __post_init__(self) -> None:
        require(self.module_m > 0, f"gear.module_m must be > 0, got {self.module_m}")
        require(self.n_teeth >= 8, f"gear.n_teeth must be >= 8, got {self.n_teeth}")
        require(self.thickness_m > self.tooth_end_chamfer_m,
                f"gear.thickness_m must exceed tooth_end_chamfer_m, got {self.thickness_m}")
        require(self.hole_clearance_m > 0,
                f"gear.hole_clearance_m must be > 0 (a positive gap per side), "
                f"got {self.hole_clearance_m}")
        require(0 < self.hole_chamfer_m < self.thickness_m,
                f"gear.hole_chamfer_m must be in (0, thickness_m), got {self.hole_chamfer_m}")
        require(0 <= self.backlash_m < math.pi * self.module_m / 4,
                f"gear.backlash_m must be in [0, pi*module/4), got {self.backlash_m}")
        require(0.05 <= self.tooth_end_width_fraction <= 1.0,
                f"gear.tooth_end_width_fraction must be in [0.05, 1], "
                f"got {self.tooth_end_width_fraction}")
        require(self.mass_kg > 0, f"gear.mass_kg must be > 0, got {self.mass_kg}")
        require(self.hub_wall_m > 0, f"gear.hub_wall_m must be > 0, got {self.hub_wall_m}")
        require(0 < self.rim_depth_m < self.root_radius_m / 2,
                f"gear.rim_depth_m must be in (0, root radius / 2), got {self.rim_depth_m}")
        require(0 <= self.hub_projection_m < self.thickness_m / 4,
                f"gear.hub_projection_m must be in [0, thickness_m / 4), "
                f"got {self.hub_projection_m}")
        require(8 <= self.web_sectors <= 64 and self.web_sectors % 4 == 0,
                f"gear.web_sectors must be a multiple of 4 in [8, 64], got {self.web_sectors}")
        require(self.tooth_model in TOOTH_MODELS,
                f"gear.tooth_model must be one of {', '.join(TOOTH_MODELS)}, "
                f"got {self.tooth_model!r}")
        if self.tooth_model == "pin":
            return
        # the rim is solid only where neighbouring teeth overlap
        r = self.rim_inner_radius_m
        width = (math.pi * self.module_m / 2 - self.backlash_m
                 + 2 * (self.pitch_radius_m - r) * math.tan(math.radians(self.pressure_angle_deg)))
        require(width > 2 * r * math.sin(math.pi / self.n_teeth),
                f"gear.rim_depth_m = {self.rim_depth_m} is too shallow: at its inner radius "
                f"the teeth ({width * 1000:.2f} mm wide) do not yet overlap into a rim")

    @property
    def pitch_radius_m(self) -> float:
        return self.module_m * self.n_teeth / 2

    @property
    def root_radius_m(self) -> float:
        return self.pitch_radius_m - 1.25 * self.module_m

    @property
    def tip_radius_m(self) -> float:
        return self.pitch_radius_m + self.module_m

    @property
    def pitch_angle_rad(self) -> float:
        return 2 * math.pi / self.n_teeth

    @property
    def pin_radius_m(self) -> float:
        """A pin tooth's radius: half the tooth's width on the pitch circle."""
        return (math.pi * self.module_m / 2 - self.backlash_m) / 2

    @property
    def pin_centre_radius_m(self) -> float:
        """Pin teeth: where the pins' axes stand, so that they reach the tip circle."""
        return self.tip_radius_m - self.pin_radius_m

    @property
    def web_radius_m(self) -> float:
        """Pin teeth: the round web reaches the root circle, which lies a bottom clearance
        (0.25 module) inside the other gear's tip circle in a mesh."""
        return self.root_radius_m

    @property
    def rim_inner_radius_m(self) -> float:
        """Where the rim's solid part begins (prism teeth: under the root, where the
        flanks overlap; pin teeth: the web is solid out to the flats of its polygon)."""
        if self.tooth_model == "pin":
            return self.web_radius_m * math.cos(math.pi / 4 / WEB_ARC_SEGMENTS)
        return self.root_radius_m - self.rim_depth_m

    @property
    def web_apothem_m(self) -> float:
        """Prism teeth: the web polygon's inner radius, 0.25 mm into the rim, so web and
        rim overlap."""
        return self.rim_inner_radius_m + 0.00025


@dataclass(frozen=True, kw_only=True)
class InstalledGearConfig:
    """The already installed gear: same teeth, on its own hinge with friction.

    Its friction is what makes the pushing subtask need the psi wiggle: the chamfers'
    torque under the pressing force is below it, so the teeth do not cam themselves
    into mesh; the new gear must be turned into phase.
    """

    frictionloss_nm: float = 1.0
    damping_nms: float = 0.05
    # the gear train behind it, reflected to its axis (see SCENE_DRY_FRICTION: at 2e-3
    # kg·m² the hinge chattered, and a gear set down on its teeth was kicked up by
    # millimetres). Friction, not inertia, resists the push's wiggle: its inertial torque
    # is ~4e-3 N·m against 1 N·m of friction.
    armature_kg_m2: float = 0.02


@dataclass(frozen=True, kw_only=True)
class HousingConfig:
    height_m: float = 0.10  # table to the housing's top face
    half_size_m: float = 0.10


@dataclass(frozen=True, kw_only=True)
class PhysicsConfig:
    """Solver settings; see the scene docstring and docs/design.md for why each."""

    timestep_s: float = 0.001
    contact_solref_s: float = 0.002  # ≈ 2 × timestep: penetration well below the clearance
    contact_friction: float = 0.2  # lubricated steel on steel
    solver_iterations: int = 50
    # Line-search iterations per Newton iteration. 5 took 27 % fewer solver instructions in
    # a push, but a gear pressed onto the shoulder then chattered (contact and no contact
    # on alternate steps, 0 to 90 N) where 10 holds a steady 16 N.
    ls_iterations: int = 10

    def __post_init__(self) -> None:
        require(0 < self.timestep_s <= 0.005, f"physics.timestep_s must be in (0, 0.005], "
                f"got {self.timestep_s}")
        require(self.contact_solref_s >= 2 * self.timestep_s,
                f"physics.contact_solref_s must be >= 2 × timestep_s (MuJoCo's stability "
                f"limit), got {self.contact_solref_s}")
        require(self.contact_friction > 0,
                f"physics.contact_friction must be > 0, got {self.contact_friction}")


@dataclass(frozen=True, kw_only=True)
class GearboxConfig:
    """Everything that defines the gearbox scene's geometry and physics."""

    shaft: ShaftConfig = field(default_factory=ShaftConfig)
    gear: GearConfig = field(default_factory=GearConfig)
    installed_gear: InstalledGearConfig = field(default_factory=InstalledGearConfig)
    housing: HousingConfig = field(default_factory=HousingConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)

    def __post_init__(self) -> None:
        s, g = self.shaft, self.gear
        # A square hole whose inscribed radius exceeds the shaft's half diagonal spins
        # freely: the gear no longer fits (or drives) the shaft.
        max_clearance = s.side_m / 2 * (math.sqrt(2) - 1)
        require(g.hole_clearance_m < max_clearance,
                f"gear.hole_clearance_m = {g.hole_clearance_m} no longer fits the "
                f"{s.side_m * 1000:.1f} mm shaft: it must stay below {max_clearance:.5f} m "
                f"or the gear turns freely on it")
        hub_outer = (s.side_m / 2 + g.hole_clearance_m + g.hub_wall_m) * math.sqrt(2)
        require(hub_outer < g.rim_inner_radius_m,
                f"gear hub (hole + walls, {hub_outer:.4f} m corner radius) must fit inside "
                f"the rim's inner radius {g.rim_inner_radius_m:.4f} m")
        corner = g.web_apothem_m / math.cos(math.pi / g.web_sectors)
        require(g.tooth_model == "pin" or corner < g.root_radius_m,
                f"gear.web_sectors = {g.web_sectors} is too few: the web's corners "
                f"({corner * 1000:.2f} mm) would stand out of the rim ({g.root_radius_m * 1000:.2f} mm)")
        require(s.shoulder_half_width_m > self.hole_half_m + g.hole_chamfer_m,
                f"shaft.shoulder_half_width_m = {s.shoulder_half_width_m} leaves no seat: "
                f"it must exceed the hole's half width plus its chamfer "
                f"({self.hole_half_m + g.hole_chamfer_m:.4f} m)")
        require(s.length_m > g.thickness_m + 0.005,
                f"shaft.length_m = {s.length_m} must exceed gear.thickness_m + 5 mm so the "
                f"gear is on the shaft before its teeth meet the installed gear's")

    @property
    def seat_z_m(self) -> float:
        """Height of the shoulder's top face (the gear's seat) in G [m]."""
        return 0.001 + self.shaft.shoulder_height_m

    @property
    def shaft_top_z_m(self) -> float:
        return self.seat_z_m + self.shaft.length_m

    @property
    def centre_distance_m(self) -> float:
        return 2 * self.gear.pitch_radius_m

    @property
    def hole_half_m(self) -> float:
        return self.shaft.side_m / 2 + self.gear.hole_clearance_m

    @property
    def capture_radius_m(self) -> float:
        """How far off the shaft's axis the hole still captures its tip [m]: the clearance
        plus the hole's and the tip's chamfers (3.3 mm for the default parts)."""
        return self.gear.hole_clearance_m + self.gear.hole_chamfer_m + self.shaft.tip_chamfer_m


# pin teeth: the chords per quarter of the round web's outline (its flats 0.14 mm inside)
WEB_ARC_SEGMENTS = 8
