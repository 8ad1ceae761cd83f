"""A task's part as a solid: its mesh read in metres and checked, its pose, and the held
part's mass properties, which the real arm's payload needs (``held_payload``).

MuJoCo-free (trimesh only), under both the simulated cell (``sim.parts``, ``sim.task_cell``)
and the real arm's (``franka.cells``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from numpy.typing import NDArray

from assemblylearn.errors import ConfigError
from assemblylearn.scenario.task import PartConfig
from assemblylearn.seam import rotations

FloatArray = NDArray[np.float64]

MAX_PART_SIZE_M = 2.0  # a part larger than this at its scale is in other units
MIN_PART_SIZE_M = 1e-3


def part_pose(part: PartConfig) -> tuple[FloatArray, FloatArray]:
    """The mesh frame's position and rotation matrix in its parent frame."""
    return np.asarray(part.pos_m, float), rotations.euler_to_matrix(*part.rpy_rad)


def load_mesh(part: PartConfig, where: str) -> trimesh.Trimesh:
    """The part's mesh in metres, in its own frame; ConfigError naming the file unless it
    is one closed solid of a plausible size."""
    path = part.path
    name = f"{where} ({path})"
    try:
        loaded = trimesh.load(path, force="mesh", process=True)
    except FileNotFoundError:
        raise ConfigError(f"{name}: no such file") from None
    except Exception as exc:  # trimesh raises many kinds on a file that is not a mesh
        raise ConfigError(f"{name}: not a readable OBJ or STL mesh ({exc})") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ConfigError(f"{name}: holds no triangles")
    mesh = loaded.copy()
    mesh.merge_vertices()
    if not mesh.is_watertight:
        open_edges = int(np.sum(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
                                >= 0)) if len(mesh.edges_sorted) else 0
        raise ConfigError(f"{name}: is not watertight ({open_edges} open edges): a part must "
                          f"be one closed solid, or its inside and volume are undefined")
    size = float(np.max(mesh.extents)) * part.scale
    if size > MAX_PART_SIZE_M:
        raise ConfigError(
            f"{name}: spans {size:g} m at scale = {part.scale:g}, more than a part held by "
            f"a Panda; in millimetres, set scale = 0.001 (it would span {size * 1e-3:g} m)")
    if size < MIN_PART_SIZE_M:
        raise ConfigError(f"{name}: spans {size * 1e3:.3g} mm at scale = {part.scale:g}, less "
                          f"than {MIN_PART_SIZE_M * 1e3:g} mm; check the scale to metres")
    mesh.apply_scale(part.scale)
    if mesh.volume < 0:
        mesh.invert()  # faces wound inward: the same solid
    return mesh


@dataclass(frozen=True)
class Payload:
    """A held part's mass properties in the TCP frame (z along the tool, out of the
    flange): mass [kg], centre of mass [m], and the inertia tensor about it [kg m²]."""

    mass_kg: float
    com_m: tuple[float, float, float]
    inertia_kg_m2: tuple[tuple[float, float, float], ...]


def held_payload(part: PartConfig, where: str = "parts.held") -> Payload:
    """The held part's ``Payload``: its stated mass (or density times its volume), and its
    mesh's centre of mass and inertia (a uniform solid) placed in the TCP frame."""
    mesh = load_mesh(part, where)
    volume = float(mesh.volume)
    mass = part.mass_kg if part.mass_kg > 0 else part.density_kg_m3 * volume
    pos, rot = part_pose(part)
    com = rot @ np.asarray(mesh.center_mass, float) + pos
    # trimesh's moment of inertia is about the centre of mass for its density; scaled to
    # the stated mass and turned into the TCP frame
    inertia = rot @ (np.asarray(mesh.moment_inertia, float) * (mass / float(mesh.mass))) @ rot.T
    return Payload(mass_kg=float(mass), com_m=(float(com[0]), float(com[1]), float(com[2])),
                   inertia_kg_m2=tuple((float(r[0]), float(r[1]), float(r[2])) for r in inertia))
