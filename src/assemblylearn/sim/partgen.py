"""Parts the project makes itself: pegs and the blocks they go into, as closed meshes in
millimetres (as CAD exports them), and the task files that use them.

Each solid is built from convex hulls and exact booleans (manifold3d), so it is
watertight by construction. Frames: a peg's origin is its tip's centre, z up the peg; a
block's origin is its bottom face's centre, z up, the hole's mouth on the top face.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import manifold3d
import numpy as np
import trimesh

from assemblylearn.scenario.scene import GearboxConfig

# Facets around a round part: 15°, what a CAD export at 0.05 mm chordal tolerance gives for a
# 10 mm bore (its flats 0.04 mm inside the circle). Peg and hole share the facets' azimuths,
# so their clearance is the same all round. Each facet of the hole is a collision piece
# against the peg: in the scripted push at 1 kHz, 64 facets ran 9.0× real time in contact,
# 32 facets 18×, 24 facets 22× (benchmarks/mesh_speed.py), with capture 1.09, 1.11 and
# 1.17 mm.
SEGMENTS = 24


def _hull(points: list[list[float]]) -> manifold3d.Manifold:
    return manifold3d.Manifold.hull_points(np.asarray(points, np.float64))


def _ring(radius: float, z: float, n: int = SEGMENTS) -> list[list[float]]:
    return [[radius * math.cos(2 * math.pi * k / n), radius * math.sin(2 * math.pi * k / n), z]
            for k in range(n)]


def _rect(half_x: float, half_y: float, z: float) -> list[list[float]]:
    return [[sx * half_x, sy * half_y, z] for sx in (-1, 1) for sy in (-1, 1)]


def _mesh(solid: manifold3d.Manifold) -> trimesh.Trimesh:
    out = solid.to_mesh()
    mesh = trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts))
    mesh.merge_vertices()
    return mesh


def _section(shape: str, width: float, height: float, z: float) -> list[list[float]]:
    return _ring(width / 2, z) if shape == "round" else _rect(width / 2, height / 2, z)


def peg(shape: str, *, width_mm: float, height_mm: float = 0.0, length_mm: float = 40.0,
        chamfer_mm: float = 0.5) -> trimesh.Trimesh:
    """A peg, round (``width_mm`` across) or rectangular (``width_mm`` × ``height_mm``),
    with a 45° chamfer of ``chamfer_mm`` round its tip."""
    c = chamfer_mm
    solid = _hull(_section(shape, width_mm - 2 * c, height_mm - 2 * c, 0.0)
                  + _section(shape, width_mm, height_mm, c)
                  + _section(shape, width_mm, height_mm, length_mm))
    return _mesh(solid)


def block(shape: str, *, hole_width_mm: float, hole_height_mm: float = 0.0,
          hole_depth_mm: float = 25.0, chamfer_mm: float = 0.5,
          size_mm: tuple[float, float, float] = (60.0, 60.0, 100.0)) -> trimesh.Trimesh:
    """A block with a blind hole in its top face, round or rectangular, its mouth
    chamfered at 45° by ``chamfer_mm``."""
    sx, sy, sz = size_mm
    body = _hull(_rect(sx / 2, sy / 2, 0.0) + _rect(sx / 2, sy / 2, sz))
    w, h, c = hole_width_mm, hole_height_mm, chamfer_mm
    hole = _hull(_section(shape, w, h, sz - hole_depth_mm) + _section(shape, w, h, sz + 1.0))
    # the chamfer's cone runs on 1 mm above the top, so no face of it lies in the top's plane
    mouth = _hull(_section(shape, w, h, sz - c) + _section(shape, w + 2 * (c + 1.0),
                                                           h + 2 * (c + 1.0), sz + 1.0))
    return _mesh(body - hole - mouth)


@dataclass(frozen=True)
class PegTask:
    """A packaged peg-in-hole task: the peg's and the hole's section, in millimetres."""

    name: str
    shape: str  # "round" or "rect"
    peg_mm: tuple[float, float]  # width, height (height unused for round)
    clearance_mm: float  # radial (per side)
    chamfer_mm: float
    depth_mm: float
    symmetry: str
    description: str


PEG_TASKS = (
    PegTask(name="round-peg", shape="round", peg_mm=(10.0, 0.0), clearance_mm=0.1,
            chamfer_mm=0.5, depth_mm=15.0, symmetry="round",
            description="A 10 mm round peg into a blind hole with 0.1 mm radial clearance, "
                        "0.5 mm chamfers on both"),
    PegTask(name="keyed-peg", shape="rect", peg_mm=(10.0, 6.0), clearance_mm=0.1,
            chamfer_mm=0.5, depth_mm=15.0, symmetry="2",
            description="A 10 × 6 mm rectangular peg into a blind slot with 0.1 mm clearance "
                        "per side, 0.5 mm chamfers on both"),
)
BLOCK_HEIGHT_MM = 100.0  # the mouth stands where the gearbox's housing top does


def task_toml(task: PegTask, mesh_dir: str = "meshes") -> str:
    return f'''# {task.description}.
# Made by assemblylearn.sim.partgen (meshes in millimetres, as CAD exports them).
base = "paper"
name = "{task.name}"
description = "{task.description}"

[parts.held]
mesh = "{mesh_dir}/{task.name}-held.obj"
scale = 0.001
rpy_deg = [180.0, 0.0, 0.0]   # the peg's z runs up the peg; the TCP's z points down

[parts.fixed]
mesh = "{mesh_dir}/{task.name}-fixed.obj"
scale = 0.001

# no partner to mesh with: the push's wiggle only turns the peg in its hole, and a keyed
# peg turned by more than its clearance allows (about 1°) jams
[optimization.push]
alpha_deg = [0.0, 0.5]

[insertion]
mouth_m = [0.0, 0.0, {BLOCK_HEIGHT_MM / 1000:g}]
axis = [0.0, 0.0, -1.0]
depth_m = {task.depth_mm / 1000:g}
symmetry = "{task.symmetry}"
'''


def task_meshes(task: PegTask) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    w, h = task.peg_mm
    c = task.clearance_mm
    held = peg(task.shape, width_mm=w, height_mm=h, chamfer_mm=task.chamfer_mm)
    fixed = block(task.shape, hole_width_mm=w + 2 * c, hole_height_mm=h + 2 * c if h else 0.0,
                  chamfer_mm=task.chamfer_mm, size_mm=(60.0, 60.0, BLOCK_HEIGHT_MM))
    return held, fixed


def write_task(task: PegTask, folder: Path) -> Path:
    """Write ``task``'s meshes (``folder/meshes``) and its task file; the file's path."""
    meshes = folder / "meshes"
    meshes.mkdir(parents=True, exist_ok=True)
    held, fixed = task_meshes(task)
    for part, mesh in (("held", held), ("fixed", fixed)):
        (meshes / f"{task.name}-{part}.obj").write_text(
            trimesh.exchange.obj.export_obj(mesh, include_normals=False, digits=6,
                                            header=None))
    path = folder / f"{task.name}.toml"
    path.write_text(task_toml(task))
    return path


def peg_task(name: str) -> PegTask:
    for t in PEG_TASKS:
        if t.name == name:
            return t
    raise KeyError(name)


PIN_SEGMENTS = 16  # facets round a pin tooth (2.7 mm across: 0.03 mm inside the circle)
CAPSULE_RINGS = 4  # latitudes on each of an installed pin's round ends


def _pin(radius: float, height: float, x: float, y: float, *, round_ends: bool
         ) -> manifold3d.Manifold:
    """A pin tooth standing from z = 0 to ``height`` at (x, y): a cylinder, or (the
    installed gear's) a capsule, whose round ends lead a pin into the gap."""
    pts: list[list[float]] = []
    if not round_ends:
        for z in (0.0, height):
            pts += [[x + px, y + py, z] for px, py, _ in _ring(radius, 0.0, PIN_SEGMENTS)]
    else:
        for k in range(CAPSULE_RINGS + 1):
            a = math.pi / 2 * k / CAPSULE_RINGS
            r, dz = radius * math.cos(a), radius * math.sin(a)
            for z in (radius - dz, height - radius + dz):
                ring = _ring(max(r, 1e-6), 0.0, PIN_SEGMENTS) if k < CAPSULE_RINGS else [[0, 0, 0]]
                pts += [[x + px, y + py, z] for px, py, _ in ring]
    return _hull(pts)


def _pins(scene: GearboxConfig, *, round_ends: bool) -> manifold3d.Manifold:
    g = scene.gear
    mm = 1000.0
    rho, rc, t = g.pin_radius_m * mm, g.pin_centre_radius_m * mm, g.thickness_m * mm
    out = manifold3d.Manifold()
    for k in range(g.n_teeth):
        a = k * g.pitch_angle_rad
        out += _pin(rho, t, rc * math.cos(a), rc * math.sin(a), round_ends=round_ends)
    return out


def gearbox_meshes(scene: GearboxConfig, *, teeth: bool = False
                   ) -> tuple[trimesh.Trimesh, trimesh.Trimesh, trimesh.Trimesh | None]:
    """The gearbox's gear, shaft and (with ``teeth``) installed gear as meshes in
    millimetres, from its primitives' sizes.

    Held: without ``teeth`` the gear as a solid disc out to its tip circle (a full ring:
    no tooth phase, no partner); with them its round web out to the root circle and its
    pin teeth (cylinders, each a shell of its own: a 1.8 mm gap lies between the web and
    the pins, as in ``sim.scene``). Both with the square hole and its entry chamfer;
    origin at the bottom face's centre, z up the gear. Fixed: the shaft's body, its
    chamfered tip (the frustum of ``sim.scene``) and the shoulder, standing on the
    housing's top; origin on the shaft's axis at the housing's top (the gearbox frame G),
    z up (with ``teeth``: no housing, as the shaft turns on its bearing and the housing would
    turn with it). Partner (with ``teeth``): the installed gear's web and pins (capsules), origin at
    its axis on its bottom face, its pin 0 along its x axis; ``write_gearbox_task`` poses
    it in mesh.
    """
    s, g, h = scene.shaft, scene.gear, scene.housing
    mm = 1000.0
    r, t = g.tip_radius_m * mm, g.thickness_m * mm
    half, c = scene.hole_half_m * mm, g.hole_chamfer_m * mm
    web = g.web_radius_m * mm if teeth else r
    disc = _hull(_ring(web, 0.0, 128) + _ring(web, t, 128))
    hole = _hull(_rect(half, half, -1.0) + _rect(half, half, t + 1.0))
    entry = _hull(_rect(half + c + 1.0, half + c + 1.0, -1.0) + _rect(half, half, c))
    gear = disc - hole - entry
    held = _mesh(gear + _pins(scene, round_ends=False) if teeth else gear)
    side, tip = s.side_m / 2 * mm, s.tip_chamfer_m * mm
    seat, top = scene.seat_z_m * mm, scene.shaft_top_z_m * mm
    sh, hs = s.shoulder_half_width_m * mm, h.half_size_m * mm
    cd = scene.centre_distance_m * mm / 2
    housing = _hull([[x, y + cd, z] for x in (-hs, hs) for y in (-hs, hs)
                     for z in (-h.height_m * mm, 0.0)])
    shoulder = _hull(_rect(sh, sh, -0.5) + _rect(sh, sh, seat))
    body = _hull(_rect(side, side, seat - 0.5) + _rect(side, side, top - tip)
                 + _rect(side - tip, side - tip, top))
    partner = None
    if teeth:
        partner = _mesh(_hull(_ring(web, 0.0, 128) + _ring(web, t, 128))
                        + _pins(scene, round_ends=True))
    # with teeth the shaft turns on its bearing as in sim.scene, and the housing, which
    # would turn with it, is left out
    return held, _mesh(shoulder + body if teeth else housing + shoulder + body), partner


def write_gearbox_task(scene: GearboxConfig, folder: Path, *, base: str = "paper",
                       teeth: bool = False) -> Path:
    """The gearbox exported as a task of meshes (``gearbox_meshes``) into ``folder``; with
    ``teeth``, its gears' pin teeth and the installed gear as the partner, on a hinge with
    the installed gear's friction, posed in mesh with the new gear at ψ = 0 (its turn
    ``installed_gear_phase_offset_rad`` at zero phase error)."""
    from assemblylearn.sim.scene import installed_gear_phase_offset_rad

    meshes = folder / "meshes"
    meshes.mkdir(parents=True, exist_ok=True)
    held, fixed, partner = gearbox_meshes(scene, teeth=teeth)
    for part, mesh in (("held", held), ("fixed", fixed), ("partner", partner)):
        if mesh is not None:
            (meshes / f"gearbox-{part}.obj").write_text(trimesh.exchange.obj.export_obj(
                mesh, include_normals=False, digits=6, header=None))
    name = "gearbox-meshes" + ("-teeth" if teeth else "")
    ig = scene.installed_gear
    turn = math.degrees(installed_gear_phase_offset_rad(scene, 0.0))
    partner_toml = "" if not teeth else f'''
[parts.partner]
mesh = "meshes/gearbox-partner.obj"
scale = 0.001
pos_m = [0.0, {scene.centre_distance_m}, {scene.housing.height_m + scene.seat_z_m}]
rpy_deg = [0.0, 0.0, {turn}]
mass_kg = {scene.gear.mass_kg}
joint = "hinge"
frictionloss_nm = {ig.frictionloss_nm}
damping_nms = {ig.damping_nms}
armature_kg_m2 = {ig.armature_kg_m2}
period_deg = {360.0 / scene.gear.n_teeth}
'''
    sh = scene.shaft
    bearing_toml = "" if not teeth else f'''mass_kg = 0.2

[parts.fixed.bearing]
frictionloss_nm = {sh.bearing_frictionloss_nm}
damping_nms = {sh.bearing_damping_nms}
armature_kg_m2 = {sh.bearing_armature_kg_m2}
'''
    # without teeth nothing needs turning into phase: the push's wiggle stays small
    push_toml = "" if teeth else "\n[optimization.push]\nalpha_deg = [0.0, 0.5]\n"
    path = folder / f"{name}.toml"
    path.write_text(f'''# The gearbox's gear and shaft exported as meshes (assemblylearn.sim.partgen).
base = "{base}"
name = "{name}"

[parts.held]
mesh = "meshes/gearbox-held.obj"
scale = 0.001
rpy_deg = [180.0, 0.0, 0.0]
mass_kg = {scene.gear.mass_kg}

[parts.fixed]
mesh = "meshes/gearbox-fixed.obj"
scale = 0.001
pos_m = [0.0, 0.0, {scene.housing.height_m}]
{bearing_toml}{partner_toml}{push_toml}
[insertion]
mouth_m = [0.0, 0.0, {scene.shaft_top_z_m}]
axis = [0.0, 0.0, -1.0]
depth_m = {scene.shaft.length_m}
symmetry = "4"
''')
    return path
