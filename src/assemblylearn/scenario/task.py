"""A task defined by its parts' meshes (``[parts.*]`` and ``[insertion]`` of a task file).

A task file is a scenario file with these tables; the gearbox scenarios have none of them
and keep their primitives. Frames, as the gearbox's:

- the held part's mesh frame is placed in the TCP frame by ``pos_m``/``rpy_deg``; the TCP
  is the held part's leading point on its axis, and the TCP's z axis (out of the hand) is
  the direction in which it is inserted;
- the fixed part's (and a partner's) mesh frame is placed in the layout frame, which sits
  on the table at the layout's (x, y), turned by its ψ;
- ``[insertion]`` is stated in the fixed part's mesh frame (unscaled units times ``scale``,
  i.e. metres): the mouth's centre, the direction of insertion, and how far past the mouth
  the held part's leading point goes when it is in.

Everything here is data; the meshes are read, checked and decomposed by ``sim.parts``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from assemblylearn.config import DERIVED, OMIT_IF_NONE, require

MESH_SUFFIXES = (".obj", ".stl")
# how a part's collision geometry is made (sim.parts): "auto" picks a MuJoCo primitive
# where the part is one, one convex hull where it is convex, and otherwise sectors
# about the insertion axis; "coacd" is CoACD on the whole part
DECOMPOSITIONS = ("auto", "primitive", "hull", "sectors", "coacd")
# the held part's symmetry about the insertion axis: which of x, y, ψ the search and
# BO tune (a round part's ψ changes nothing)
SYMMETRIES = ("round", "4", "2", "none")
PARTNER_JOINTS = ("fixed", "hinge")


@dataclass(frozen=True, kw_only=True)
class PartConfig:
    """One part: its mesh file, the scale to metres, its pose and its physics."""

    mesh: str  # OBJ or STL, relative to the task file that names it
    scale: float = 1.0  # mesh units → metres (0.001 for a mesh in millimetres)
    pos_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # the held part's (and a hinged partner's) mass; 0: from density × the mesh's volume
    mass_kg: float = 0.0
    density_kg_m3: float = 7850.0  # steel
    friction: float = 0.2
    decomposition: str = "auto"
    coacd_threshold: float = 0.02  # CoACD's concavity limit, a fraction of the part's size
    max_pieces: int = 0  # CoACD's cap on the pieces; 0: none
    # the mesh file's content hash: filled in when the task is loaded (a stated one must
    # match), so that a result made with other meshes is never taken for this task's
    mesh_sha256: str = ""
    # the folder the mesh path is relative to
    source_dir: str = field(default="", metadata={DERIVED: "the task file's folder"})

    def __post_init__(self) -> None:
        require(bool(self.mesh), "mesh must name an OBJ or STL file")
        require(Path(self.mesh).suffix.lower() in MESH_SUFFIXES,
                f"mesh {self.mesh!r} must be an OBJ or STL file ({', '.join(MESH_SUFFIXES)})")
        require(self.scale > 0, f"scale must be > 0, got {self.scale}")
        require(self.mass_kg >= 0, f"mass_kg must be >= 0, got {self.mass_kg}")
        require(self.density_kg_m3 > 0, f"density_kg_m3 must be > 0, got {self.density_kg_m3}")
        require(0 < self.friction <= 2, f"friction must be in (0, 2], got {self.friction}")
        require(self.decomposition in DECOMPOSITIONS,
                f"decomposition must be one of {', '.join(DECOMPOSITIONS)}, "
                f"got {self.decomposition!r}")
        require(0.001 <= self.coacd_threshold <= 1,
                f"coacd_threshold must be in [0.001, 1], got {self.coacd_threshold}")
        require(self.max_pieces >= 0, f"max_pieces must be >= 0, got {self.max_pieces}")

    @property
    def path(self) -> Path:
        return Path(self.source_dir, self.mesh)

    @property
    def rpy_rad(self) -> tuple[float, float, float]:
        r, p, y = (math.radians(v) for v in self.rpy_deg)
        return r, p, y


@dataclass(frozen=True, kw_only=True)
class BearingConfig:
    """The fixed part on a bearing about the insertion axis (the gearbox's shaft turns on
    one, so that the push's wiggle turns the gear on it into mesh)."""

    frictionloss_nm: float = 0.02
    damping_nms: float = 0.005
    armature_kg_m2: float = 0.002

    def __post_init__(self) -> None:
        require(min(self.frictionloss_nm, self.damping_nms, self.armature_kg_m2) >= 0,
                "bearing: frictionloss_nm, damping_nms and armature_kg_m2 must be >= 0")


@dataclass(frozen=True, kw_only=True)
class FixedPartConfig(PartConfig):
    """The part the held one goes into or onto; ``[parts.fixed.bearing]``: it turns about
    the insertion axis (its mass from ``mass_kg`` or the density)."""

    bearing: BearingConfig | None = field(default=None, metadata={OMIT_IF_NONE: True})


@dataclass(frozen=True, kw_only=True)
class PartnerConfig(PartConfig):
    """A part the held one must mesh with or rest against (the gearbox's installed gear),
    on a joint of its own: ``fixed``, or a ``hinge`` about its mesh frame's z axis.

    Its mesh is posed (``pos_m``/``rpy_deg``, in the layout frame) in mesh with the held
    part when that is in at ψ = 0. ``period_deg``: the turn about its z axis that maps it
    onto itself (360 / its number of teeth); each repetition and pushing trial turns it by
    a tooth phase drawn within ± half of it, as a real cell leaves it wherever the last
    push turned it. 0: no teeth (a part the held one rests against), never turned.
    """

    joint: str = "fixed"
    frictionloss_nm: float = 1.0
    damping_nms: float = 0.05
    armature_kg_m2: float = 0.02
    period_deg: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        require(self.joint in PARTNER_JOINTS,
                f"joint must be one of {', '.join(PARTNER_JOINTS)}, got {self.joint!r}")
        require(min(self.frictionloss_nm, self.damping_nms, self.armature_kg_m2) >= 0,
                "frictionloss_nm, damping_nms and armature_kg_m2 must be >= 0")
        require(0 <= self.period_deg <= 180,
                f"period_deg must be in [0, 180] (360 / the number of teeth; 0: none), "
                f"got {self.period_deg}")

    @property
    def period_rad(self) -> float:
        return math.radians(self.period_deg)


@dataclass(frozen=True, kw_only=True)
class PartsConfig:
    held: PartConfig
    fixed: FixedPartConfig
    partner: PartnerConfig | None = None


@dataclass(frozen=True, kw_only=True)
class InsertionConfig:
    """Where and how far the held part goes in, in the fixed part's frame [m]."""

    mouth_m: tuple[float, float, float]  # the hole's centre where the held part enters
    axis: tuple[float, float, float] = (0.0, 0.0, -1.0)  # the direction of insertion
    depth_m: float  # past the mouth, for the held part's leading point, when it is in
    symmetry: str = "round"

    def __post_init__(self) -> None:
        n = math.sqrt(sum(a * a for a in self.axis))
        require(n > 1e-9, f"axis must not be zero, got {list(self.axis)}")
        # the arm inserts downwards: the axis within 30° of the layout frame's -z
        require(-self.axis[2] / n >= math.cos(math.radians(30)),
                f"axis {list(self.axis)} must point down (within 30° of -z): the arm "
                f"inserts from above")
        require(self.depth_m > 0, f"depth_m must be > 0, got {self.depth_m}")
        require(self.symmetry in SYMMETRIES,
                f"symmetry must be one of {', '.join(SYMMETRIES)}, got {self.symmetry!r}")

    @property
    def unit_axis(self) -> tuple[float, float, float]:
        n = math.sqrt(sum(a * a for a in self.axis))
        x, y, z = (a / n for a in self.axis)
        return x, y, z

    @property
    def tuned(self) -> tuple[str, ...]:
        """The offsets the search and BO tune: a round part's ψ changes nothing."""
        return ("x", "y") if self.symmetry == "round" else ("x", "y", "psi")

    @property
    def psi_period_rad(self) -> float:
        """The turn about the axis that maps the held part onto itself (2π: none)."""
        return {"round": 0.0, "4": math.pi / 2, "2": math.pi, "none": 2 * math.pi}[self.symmetry]


@dataclass(frozen=True, kw_only=True)
class TaskConfig:
    """A task of meshes as the simulated cell takes it (``SimConfig.task``)."""

    name: str
    parts: PartsConfig
    insertion: InsertionConfig
