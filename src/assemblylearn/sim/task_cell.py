"""A task of meshes as a MuJoCo cell: its parts checked against each other before anything
is simulated, their collision geometry, and a cell where the held part hangs in an ideal
Cartesian impedance (the controller's default stiffness and the arm's apparent inertia,
no arm), in which ``task_check`` measures what the rest of the pipeline needs.

Frames (scenario.task): the layout frame L on the table; the fixed part's frame F placed
in L by ``parts.fixed``; the insertion stated in F. The TCP frame T has z along the
insertion axis when aligned; the held part's frame H is placed in T by ``parts.held``.
With ψ = 0 the TCP's x axis is F's x axis turned onto the plane normal to the axis (the
gearbox's tool-down orientation for a vertical axis).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import manifold3d
import numpy as np
import trimesh
from numpy.typing import NDArray

from assemblylearn.errors import ConfigError
from assemblylearn.scenario.control import ImpedanceConfig
from assemblylearn.scenario.layout import Layout
from assemblylearn.scenario.loader import Scenario
from assemblylearn.scenario.part_mesh import load_mesh, part_pose
from assemblylearn.scenario.scene import PhysicsConfig
from assemblylearn.scenario.task import PartConfig, PartnerConfig, TaskConfig
from assemblylearn.seam import rotations
from assemblylearn.sim import parts as partlib
from assemblylearn.sim.parts import PartGeometry

FloatArray = NDArray[np.float64]

HELD_BIT, FIXED_BIT = 2, 4
# the decomposition may stand this fraction of the clearance into the free space near the
# axis (more, and it narrows or closes the hole the held part must pass)
CLEARANCE_FRACTION = 0.25
NEAR_MARGIN_M = 0.002
SEAT_MARGIN_M = 0.0005  # the errors that matter: within the held part's radius + this


@dataclass(frozen=True)
class Placed:
    """A part's mesh (metres, in its own frame) and its frame in the parent frame."""

    name: str
    config: PartConfig
    mesh: trimesh.Trimesh
    pos: FloatArray
    rot: FloatArray

    def in_parent(self) -> trimesh.Trimesh:
        return self.mesh.copy().apply_transform(_tf(self.rot, self.pos))


def tcp_rotation_in_fixed(axis: FloatArray) -> FloatArray:
    """The TCP frame's rotation in F when aligned at ψ = 0: z along ``axis``, x the
    fixed frame's x made normal to it (for a vertical axis: turned π about x)."""
    z = axis / np.linalg.norm(axis)
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 1.0, 0.0]) - z[1] * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _manifold(mesh: trimesh.Trimesh) -> manifold3d.Manifold:
    return manifold3d.Manifold(manifold3d.Mesh(
        vert_properties=np.asarray(mesh.vertices, np.float32),
        tri_verts=np.asarray(mesh.faces, np.uint32)))


@dataclass(frozen=True)
class TaskGeometry:
    """The task's parts, checked: the insertion path is free, the held part fits the hole
    with ``clearance_m`` between them when in, and each part's collision geometry keeps
    the hole open."""

    held: Placed  # in the TCP frame
    fixed: Placed  # in the layout frame
    mouth_f: FloatArray  # the mouth and the unit insertion axis in F
    axis_f: FloatArray
    depth_m: float
    clearance_m: float
    held_radius_m: float  # the held part's reach from its axis
    held_length_m: float  # along its axis, from the TCP
    held_geometry: PartGeometry
    fixed_geometry: PartGeometry
    partner: Placed | None = None  # in the layout frame, in mesh with the held part at ψ = 0
    partner_geometry: PartGeometry | None = None

    def mouth_in_layout(self) -> tuple[FloatArray, FloatArray]:
        return self.fixed.rot @ self.mouth_f + self.fixed.pos, self.fixed.rot @ self.axis_f

    def mouth_in_world(self, layout: Layout) -> tuple[FloatArray, FloatArray]:
        """The mouth and the unit insertion axis in the world, the parts at ``layout``."""
        rz = rotations.rot_z(layout.psi_rad)
        mouth_l, axis_l = self.mouth_in_layout()
        return rz @ mouth_l + np.array([layout.x_m, layout.y_m, 0.0]), rz @ axis_l


def scenario_task(scenario: Scenario) -> TaskConfig:
    task = scenario.task_config()
    if task is None:
        raise ConfigError(f"scenario {scenario.name!r} has no [parts] and [insertion]: it is "
                          f"the gearbox, not a task of meshes")
    return task


@functools.lru_cache(maxsize=8)  # once per process: every simulated cell of a task reads it
def task_geometry(task: TaskConfig) -> TaskGeometry:
    """The checked parts of a task; ConfigError naming the part's file and what is wrong
    (a mesh that is not a solid or not in metres, an axis that misses the hole, a held part
    wider than the hole, collision geometry that would close it)."""
    ins = task.insertion
    held_cfg, fixed_cfg = task.parts.held, task.parts.fixed
    held = Placed("parts.held", held_cfg, load_mesh(held_cfg, "parts.held"),
                  *part_pose(held_cfg))
    fixed = Placed("parts.fixed", fixed_cfg, load_mesh(fixed_cfg, "parts.fixed"),
                   *part_pose(fixed_cfg))
    axis = np.asarray(ins.unit_axis)
    mouth = np.asarray(ins.mouth_m, float)
    fixed_q = trimesh.proximity.ProximityQuery(fixed.mesh)
    held_tcp = held.in_parent()
    # a peg (solid on its axis behind the TCP) goes into a hole: the path must be free; a
    # part with a hole (a gear) goes onto a peg: the path must run into the fixed solid
    peg = bool(trimesh.proximity.ProximityQuery(held_tcp).signed_distance(
        [[0.0, 0.0, -min(0.001, held_tcp.extents[2] / 4)]])[0] > 0)
    ts = np.linspace(-0.003, ins.depth_m, 61)
    inside = fixed_q.signed_distance(mouth + np.outer(ts, axis)) > 0  # trimesh: > 0 inside
    if peg and inside.any():
        t = float(ts[np.argmax(inside)])
        raise ConfigError(
            f"insertion: the axis from mouth_m {list(ins.mouth_m)} along {list(ins.axis)} runs "
            f"through the solid of parts.fixed ({fixed_cfg.path}) {t * 1e3:.1f} mm past the "
            f"mouth: it misses the hole (or depth_m {ins.depth_m} goes past its bottom)")
    if not peg and not inside[ts > 0.0005].all():
        raise ConfigError(
            f"insertion: parts.held ({held_cfg.path}) has a hole on its axis, so it goes onto "
            f"a peg of parts.fixed ({fixed_cfg.path}); but the axis from mouth_m "
            f"{list(ins.mouth_m)} along {list(ins.axis)} leaves that solid before depth_m "
            f"{ins.depth_m}: it misses the peg")
    # the held part along the path: it must not meet the fixed part anywhere on the way
    tcp_rot = tcp_rotation_in_fixed(axis)
    fixed_m = _manifold(fixed.mesh)
    gaps = []
    for t in np.linspace(0.0, ins.depth_m, 9)[1:]:
        at_t = _manifold(held_tcp.copy().apply_transform(_tf(tcp_rot, mouth + t * axis)))
        overlap = (at_t ^ fixed_m).volume()
        if t <= ins.depth_m - SEAT_MARGIN_M:  # short of a seat the held part may rest on
            gaps.append(float(at_t.min_gap(fixed_m, 0.005)))
        if overlap > 1e-12:
            raise ConfigError(
                f"parts.held ({held_cfg.path}): {t * 1e3:.3g} mm past the mouth on the axis it "
                f"overlaps parts.fixed ({fixed_cfg.path}) by {overlap * 1e9:.3g} mm³: it is "
                f"wider than the hole (or narrower than the peg), or its pose in the TCP frame "
                f"does not put it on the axis")
    in_f = held_tcp.copy().apply_transform(_tf(tcp_rot, mouth + ins.depth_m * axis))
    # the clearance: the narrowest gap on the way in, short of the depth (where a seat may
    # take the held part, as the gearbox's shoulder does)
    clearance = min(gaps) if gaps else float(_manifold(in_f).min_gap(fixed_m, 0.005))
    # the held part's extent about its axis (the TCP frame's z), from the TCP
    v = np.asarray(held_tcp.vertices)
    held_radius = float(np.max(np.linalg.norm(v[:, :2], axis=1)))
    held_length = float(np.max(-v[:, 2]))
    # where each part meets the other: the fixed part within the held part's reach of the
    # axis; the held part within the reach of what of the fixed part stands on the path
    # (a shaft's corners), or its own where that is wider
    fv = np.asarray(fixed.mesh.vertices) - mouth
    along = fv @ axis
    band = (along >= -NEAR_MARGIN_M) & (along <= ins.depth_m + NEAR_MARGIN_M)
    fixed_reach = np.linalg.norm(fv[band] - np.outer(along[band], axis), axis=1)
    fixed_reach = fixed_reach[fixed_reach <= held_radius + NEAR_MARGIN_M]
    held_near = float(fixed_reach.max(initial=0.0)) + NEAR_MARGIN_M
    near = held_radius + NEAR_MARGIN_M
    # the held part's axis in its own frame, and the decompositions
    held_axis_point = held.rot.T @ (np.zeros(3) - held.pos)
    held_axis_dir = held.rot.T @ np.array([0.0, 0.0, 1.0])
    held_geo = partlib.collision_geometry(held_cfg, "parts.held", held.mesh,
                                          axis_point=held_axis_point, axis_dir=held_axis_dir,
                                          near_m=min(near, held_near))
    fixed_geo = partlib.collision_geometry(fixed_cfg, "parts.fixed", fixed.mesh,
                                           axis_point=mouth, axis_dir=axis, near_m=near)
    for placed, geo in ((held, held_geo), (fixed, fixed_geo)):
        if geo.out_near_m > CLEARANCE_FRACTION * clearance:
            raise ConfigError(
                f"{placed.name} ({placed.config.path}): its collision geometry ({geo.method}, "
                f"{geo.n_pieces} pieces) stands up to {geo.out_near_m * 1e3:.3f} mm out of the "
                f"mesh within {near * 1e3:.1f} mm of the insertion axis, more than "
                f"{CLEARANCE_FRACTION:g} of the {clearance * 1e3:.3f} mm clearance: it would "
                f"close the hole; use decomposition = 'auto' or 'sectors', or a lower "
                f"coacd_threshold")
    out = TaskGeometry(held=held, fixed=fixed, mouth_f=mouth, axis_f=axis,
                       depth_m=ins.depth_m, clearance_m=clearance, held_radius_m=held_radius,
                       held_length_m=held_length, held_geometry=held_geo,
                       fixed_geometry=fixed_geo)
    if task.parts.partner is None:
        return out
    return _with_partner(out, task, held_tcp, tcp_rot, fixed_m)


def _with_partner(geo: TaskGeometry, task: TaskConfig, held_tcp: trimesh.Trimesh,
                  tcp_rot: FloatArray, fixed_m: manifold3d.Manifold) -> TaskGeometry:
    """``geo`` with the task's partner, checked: it does not overlap the fixed part, and
    as posed it is in mesh with the held part all along the way in at ψ = 0 (else the
    task could never be done); its collision geometry keeps its gaps open."""
    cfg = task.parts.partner
    assert cfg is not None
    name = "parts.partner"
    partner = Placed(name, cfg, load_mesh(cfg, name), *part_pose(cfg))
    in_layout = _manifold(partner.in_parent())
    fixed_l = fixed_m.transform(_tf(geo.fixed.rot, geo.fixed.pos)[:3, :])
    overlap = (in_layout ^ fixed_l).volume()
    if overlap > 1e-12:
        raise ConfigError(f"{name} ({cfg.path}): overlaps parts.fixed ({geo.fixed.config.path}) "
                          f"by {overlap * 1e9:.3g} mm³ as posed; check its pos_m and rpy_deg")
    to_layout = _tf(geo.fixed.rot, geo.fixed.pos)
    for t in np.linspace(0.0, geo.depth_m, 9):
        at_t = held_tcp.copy().apply_transform(_tf(tcp_rot, geo.mouth_f + t * geo.axis_f))
        overlap = (_manifold(at_t.apply_transform(to_layout)) ^ in_layout).volume()
        if overlap > 1e-12:
            raise ConfigError(
                f"{name} ({cfg.path}): parts.held, {t * 1e3:.3g} mm past the mouth at ψ = 0, "
                f"overlaps it by {overlap * 1e9:.3g} mm³: as posed it is not in mesh with the "
                f"held part (turn it by rpy_deg, or move it by pos_m)")
    reach = float(np.max(np.linalg.norm(np.asarray(partner.mesh.vertices)[:, :2], axis=1)))
    pg = partlib.collision_geometry(cfg, name, partner.mesh, axis_point=np.zeros(3),
                                    axis_dir=np.array([0.0, 0.0, 1.0]), near_m=reach)
    if pg.out_near_m > CLEARANCE_FRACTION * geo.clearance_m:
        raise ConfigError(
            f"{name} ({cfg.path}): its collision geometry ({pg.method}, {pg.n_pieces} pieces) "
            f"stands up to {pg.out_near_m * 1e3:.3f} mm out of the mesh, more than "
            f"{CLEARANCE_FRACTION:g} of the {geo.clearance_m * 1e3:.3f} mm clearance: it "
            f"would close the gaps the held part meshes into; use decomposition = 'sectors'")
    return dataclasses.replace(geo, partner=partner, partner_geometry=pg)


def _tf(rot: FloatArray, pos: FloatArray) -> FloatArray:
    tf = np.eye(4)
    tf[:3, :3], tf[:3, 3] = rot, pos
    return tf


def numbers(values: object) -> str:
    """Numbers as an MJCF attribute's text."""
    return " ".join(f"{float(v):.9g}" for v in values)  # type: ignore[attr-defined]


def _quat(rot: FloatArray) -> str:
    return numbers(rotations.matrix_to_quat_wxyz(rot))


def part_geoms(name: str, geo: PartGeometry, cls: str) -> tuple[str, str]:
    """(mesh assets, geoms) of a part's collision geometry, in its mesh frame."""
    if geo.kind in ("box", "cylinder"):
        p = geo.primitive
        return "", (f'<geom name="{name}" class="{cls}" type="{geo.kind}" size="{numbers(p["size"])}" '
                    f'pos="{numbers(p["pos"])}" quat="{numbers(p["quat"])}"/>')
    assets, geoms = [], []
    for i, piece in enumerate(geo.pieces):
        verts = " ".join(f"{c:.9g}" for v in piece for c in v)
        assets.append(f'<mesh name="{name}{i}" vertex="{verts}"/>')
        geoms.append(f'<geom name="{name}{i}" class="{cls}" type="mesh" mesh="{name}{i}"/>')
    return "".join(assets), "".join(geoms)


def inertial_xml(placed: Placed, *, mass_factor: float = 1.0) -> str:
    cfg, mesh = placed.config, placed.mesh
    volume = float(mesh.volume)
    mass = mass_factor * (cfg.mass_kg if cfg.mass_kg > 0 else cfg.density_kg_m3 * volume)
    com = np.asarray(mesh.center_mass)
    inertia = np.asarray(mesh.moment_inertia) * (mass / max(float(mesh.mass), 1e-12))
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2],
            inertia[1, 2]]
    return f'<inertial pos="{numbers(com)}" mass="{mass:.9g}" fullinertia="{numbers(full)}"/>'


def part_classes_and_assets(geo: TaskGeometry, phys: PhysicsConfig, *, bit: int,
                            group: int | None = None) -> tuple[str, str]:
    """The parts' geom classes (the held part's geoms collide with the fixed part's, on
    collision ``bit``) and the ``<asset>`` of their pieces and the floor's texture."""
    contact = f'solref="{phys.contact_solref_s} 1"'
    grp = "" if group is None else f' group="{group}"'
    parts = [("held", geo.held, bit, 0, "0.8 0.6 0.2 1"),
             ("fixed", geo.fixed, 0, bit, "0.45 0.5 0.6 1")]
    if geo.partner is not None:
        parts.append(("partner", geo.partner, 0, bit, "0.55 0.6 0.68 1"))
    classes = "".join(
        f'<default class="{name}"><geom contype="{ct}" conaffinity="{ca}" {contact} '
        f'friction="{placed.config.friction} 0.005 0.0001"{grp} density="0" rgba="{rgba}"/>'
        "</default>\n"
        for name, placed, ct, ca, rgba in parts)
    pieces = "".join(part_geoms(name, g, name)[0] for name, g in _geometries(geo))
    assets = ('<asset>\n<texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.8" '
              'rgb2="0.72 0.72 0.7" width="256" height="256"/>\n'
              '<material name="grid" texture="grid" texrepeat="8 8"/>\n'
              f"{pieces}\n</asset>")
    return classes, assets


def _geometries(geo: TaskGeometry) -> list[tuple[str, PartGeometry]]:
    out = [("held", geo.held_geometry), ("fixed", geo.fixed_geometry)]
    return out + ([("partner", geo.partner_geometry)] if geo.partner_geometry is not None else [])


# the names the simulator looks for (``sim.models``): the gearbox's installed gear and
# its shaft's bearing
PARTNER_BODY, PARTNER_JOINT, BEARING_JOINT = "installed_gear", "installed_hinge", "bearing"


def fixed_body_xml(geo: TaskGeometry) -> str:
    """The fixed part at its pose in the layout frame; on a bearing about the insertion
    axis where ``[parts.fixed.bearing]`` says so."""
    cfg = geo.fixed.config
    geoms = part_geoms("fixed", geo.fixed_geometry, "fixed")[1]
    bearing = getattr(cfg, "bearing", None)
    joint = "" if bearing is None else (
        f'<joint name="{BEARING_JOINT}" type="hinge" pos="{numbers(geo.mouth_f)}" '
        f'axis="{numbers(geo.axis_f)}" frictionloss="{bearing.frictionloss_nm:.9g}" '
        f'damping="{bearing.damping_nms:.9g}" armature="{bearing.armature_kg_m2:.9g}"/>'
        f"{inertial_xml(geo.fixed)}")
    return (f'<body name="fixed" pos="{numbers(geo.fixed.pos)}" quat="{_quat(geo.fixed.rot)}">'
            f"{joint}{geoms}</body>")


def partner_body_xml(geo: TaskGeometry, tooth_phase_rad: float) -> str:
    """The partner at its pose in the layout frame, on its joint (a hinge about its z
    axis, or none), turned by ``tooth_phase_rad`` about it: the hinge's zero is the
    layout's phase. "" without a partner."""
    if geo.partner is None or geo.partner_geometry is None:
        return ""
    p, cfg = geo.partner, geo.partner.config
    assert isinstance(cfg, PartnerConfig)
    joint = "" if cfg.joint != "hinge" else (
        f'<joint name="{PARTNER_JOINT}" type="hinge" axis="0 0 1" '
        f'frictionloss="{cfg.frictionloss_nm:.9g}" damping="{cfg.damping_nms:.9g}" '
        f'armature="{cfg.armature_kg_m2:.9g}"/>')
    turn = (math.cos(tooth_phase_rad / 2), 0.0, 0.0, math.sin(tooth_phase_rad / 2))
    inertial = inertial_xml(p) if cfg.joint == "hinge" else ""
    return (f'<body name="{PARTNER_BODY}" pos="{numbers(p.pos)}" quat="{_quat(p.rot)}">{joint}'
            f'<body name="partner" quat="{numbers(turn)}">{inertial}'
            f'{part_geoms("partner", geo.partner_geometry, "partner")[1]}</body></body>')


def check_cell_xml(ctrl: ImpedanceConfig, phys: PhysicsConfig, geo: TaskGeometry,
                   layout: Layout) -> str:
    """The cell of ``task check``: the fixed part (and a partner) at ``layout``, the held
    part on a hand of six joints (x, y, z, then turns about x, y, z at the TCP; the
    model's first six) held by position servos whose gains are the controller's default
    impedance and the arm's apparent inertia."""
    held_geoms = part_geoms("held", geo.held_geometry, "held")[1]
    classes, assets = part_classes_and_assets(geo, phys, bit=HELD_BIT)
    k_t, k_r = ctrl.stiffness_translational_n_per_m, ctrl.stiffness_rotational_nm_per_rad
    m_t, m_r = ctrl.mass_translational_kg, ctrl.mass_rotational_kg_m2
    zeta = ctrl.damping_ratio
    lq = (math.cos(layout.psi_rad / 2), 0.0, 0.0, math.sin(layout.psi_rad / 2))
    joints, actuators = [], []
    for i, (kind, ax) in enumerate([("slide", "1 0 0"), ("slide", "0 1 0"), ("slide", "0 0 1"),
                                    ("hinge", "1 0 0"), ("hinge", "0 1 0"), ("hinge", "0 0 1")]):
        m, k = (m_t[i], k_t) if kind == "slide" else (m_r[i - 3], k_r)
        name = "xyz"[i % 3] if kind == "slide" else "r" + "xyz"[i % 3]
        joints.append(f'<joint name="{name}" type="{kind}" axis="{ax}" armature="{m:.9g}"/>')
        kv = 2 * zeta * math.sqrt(k * m)
        actuators.append(f'<position name="{name}" joint="{name}" kp="{k:.9g}" kv="{kv:.9g}"/>')
    # the TCP's orientation in the world when aligned at ψ = 0
    fixed_world = rotations.rot_z(layout.psi_rad) @ geo.fixed.rot
    tcp_world = fixed_world @ tcp_rotation_in_fixed(geo.axis_f)
    return f"""<mujoco model="task-check">
<compiler angle="radian" autolimits="true"/>
<option timestep="{phys.timestep_s}" integrator="implicitfast" solver="Newton" cone="elliptic"
 iterations="{phys.solver_iterations}" ls_iterations="{phys.ls_iterations}"><flag energy="disable"/></option>
<visual><global offwidth="960" offheight="720"/></visual>
<default>
{classes}</default>
{assets}
<worldbody>
<light pos="0.5 -0.5 1.5" dir="0 0.3 -1" directional="true"/>
<geom name="table" type="plane" size="1.5 1.5 0.01" material="grid" contype="0" conaffinity="{HELD_BIT}"/>
<body name="hand" gravcomp="1">
{"".join(joints)}
<inertial pos="0 0 0" mass="0.001" diaginertia="1e-7 1e-7 1e-7"/>
<body name="tcp" quat="{_quat(tcp_world)}" gravcomp="1">
<site name="tcp" size="0.002"/>
<body name="held" pos="{numbers(geo.held.pos)}" quat="{_quat(geo.held.rot)}" gravcomp="1">
{inertial_xml(geo.held)}{held_geoms}
</body>
</body>
</body>
<body name="layout" pos="{layout.x_m:.9g} {layout.y_m:.9g} 0" quat="{numbers(lq)}">
{fixed_body_xml(geo)}
{partner_body_xml(geo, layout.tooth_phase_rad)}
</body>
</worldbody>
<actuator>{"".join(actuators)}</actuator>
</mujoco>"""
