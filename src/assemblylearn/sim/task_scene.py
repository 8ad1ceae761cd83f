"""A task of meshes as the simulated arm's cell: the held part at the Panda's TCP, the
fixed part at the layout, and what the monitors need to know of them.

The bodies keep the gearbox's names where the simulator and the teacher look for them:
the held part is the body ``gear`` (the hand's tool), the fixed part hangs under the body
``gearbox`` at the layout, and a partner (``[parts.partner]``) is the body
``installed_gear``, on the hinge ``installed_hinge`` where it turns. A task has no bearing.
The monitors' facts come from the parts and from ``task_check.measured``: the mouth is
the "shaft top", the insertion depth below it the "seat", the measured capture radius and
fall radius where the gearbox states its chamfers and its gear's reach.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from assemblylearn.errors import ConfigError
from assemblylearn.robot.panda import (
    PandaConfig,
    panda_actuators_xml,
    panda_defaults_xml,
    panda_mjcf_body,
)
from assemblylearn.scenario.layout import Layout
from assemblylearn.scenario.search import SearchConfig
from assemblylearn.scenario.sim import SimConfig
from assemblylearn.scenario.task import TaskConfig
from assemblylearn.seam import rotations
from assemblylearn.sim.models import CellModels
from assemblylearn.sim.monitors import GearboxGeometry
from assemblylearn.sim.task_cell import (
    BEARING_JOINT,
    PARTNER_JOINT,
    TaskGeometry,
    fixed_body_xml,
    inertial_xml,
    numbers,
    part_classes_and_assets,
    part_geoms,
    partner_body_xml,
    task_geometry,
)
from assemblylearn.sim.task_check import TaskCheck, measured

GEAR_BIT = 2  # the held part's geoms collide with the fixed part's, as the gearbox's do
VERTICAL_TOLERANCE_DEG = 1.0  # the arm's monitors measure the insertion along the world z


@dataclass(frozen=True)
class TaskCell:
    """A task's checked parts and measurements, for one simulated cell."""

    task: TaskConfig
    geometry: TaskGeometry
    check: TaskCheck

    def held_mass_kg(self) -> float:
        cfg, mesh = self.geometry.held.config, self.geometry.held.mesh
        return cfg.mass_kg if cfg.mass_kg > 0 else cfg.density_kg_m3 * float(mesh.volume)


def task_cell(cfg: SimConfig) -> TaskCell:
    """The task of ``cfg`` checked and measured (both cached); ConfigError where the arm's
    cell cannot take it yet."""
    task = cfg.task
    assert task is not None
    geo = task_geometry(task)
    axis = geo.fixed.rot @ geo.axis_f
    tilt = math.degrees(math.acos(min(1.0, -float(axis[2]))))
    if tilt > VERTICAL_TOLERANCE_DEG:
        raise ConfigError(f"task {task.name!r}: the insertion axis is {tilt:.1f}° from vertical; "
                          f"the simulated arm inserts straight down (within "
                          f"{VERTICAL_TOLERANCE_DEG:g}°), task check takes up to 30°")
    return TaskCell(task=task, geometry=geo,
                    check=measured(task, cfg.control, cfg.scene.physics))


def _held_body(cell: TaskCell, tcp_offset_m: float, *, collide: bool,
               mass_factor: float = 1.0) -> str:
    held = cell.geometry.held
    pos = np.array([0.0, 0.0, tcp_offset_m]) + held.pos
    quat = rotations.matrix_to_quat_wxyz(held.rot)
    geoms = part_geoms("held", cell.geometry.held_geometry, "held")[1] if collide else ""
    return (f'<body name="gear" pos="{numbers(pos)}" quat="{numbers(quat)}">'
            f"{inertial_xml(held, mass_factor=mass_factor)}{geoms}</body>")


def task_scene_xml(cfg: SimConfig, cell: TaskCell, layout: Layout, panda: PandaConfig) -> str:
    """The arm holding the task's part, the fixed part at ``layout``, as one MJCF document."""
    p = cfg.scene.physics
    classes, assets = part_classes_and_assets(cell.geometry, p, bit=GEAR_BIT, group=3)
    lq = (math.cos(layout.psi_rad / 2), 0.0, 0.0, math.sin(layout.psi_rad / 2))
    arm = panda_mjcf_body(panda, tool_xml=_held_body(cell, panda.tcp_offset_m, collide=True))
    return f"""<mujoco model="task-{cell.task.name}">
<compiler angle="radian" autolimits="true"/>
<option timestep="{p.timestep_s}" integrator="implicitfast" solver="Newton" cone="elliptic"
 iterations="{p.solver_iterations}" ls_iterations="{p.ls_iterations}"><flag energy="disable"/></option>
<visual><global offwidth="960" offheight="720"/><quality shadowsize="2048"/></visual>
<default>
{panda_defaults_xml()}
<default class="visual"><geom contype="0" conaffinity="0" group="1" density="0"/></default>
{classes}</default>
{assets}
<worldbody>
<light pos="0.5 -0.5 1.5" dir="0 0.3 -1" directional="true"/>
<geom name="table" class="visual" type="plane" size="1.5 1.5 0.01" material="grid"/>
{arm}
<body name="gearbox" pos="{layout.x_m:.9g} {layout.y_m:.9g} 0" quat="{numbers(lq)}">
{fixed_body_xml(cell.geometry)}
{partner_body_xml(cell.geometry, layout.tooth_phase_rad)}
</body>
</worldbody>
{panda_actuators_xml()}
</mujoco>"""


def task_controller_xml(cfg: SimConfig, cell: TaskCell, panda: PandaConfig, *,
                        mass_factor: float) -> str:
    """The controller's model: the arm and the part it believes it holds (its mass times
    ``mass_factor``), no joint friction, nothing else."""
    model_panda = PandaConfig(frictionloss_nm=0.0, damping_nms=0.0,
                              tcp_offset_m=panda.tcp_offset_m,
                              armature_kg_m2=panda.armature_kg_m2, robot=panda.robot)
    body = _held_body(cell, panda.tcp_offset_m, collide=False, mass_factor=mass_factor)
    return (
        '<mujoco model="panda_controller_model"><compiler angle="radian" autolimits="true"/>'
        f'<option timestep="{cfg.scene.physics.timestep_s}"/>'
        f'<default>{panda_defaults_xml()}<default class="visual"><geom contype="0" '
        'conaffinity="0" density="0"/></default></default>'
        f"<worldbody>{panda_mjcf_body(model_panda, tool_xml=body)}</worldbody>"
        "</mujoco>"
    )


def task_monitor_geometry(cell: TaskCell, layout: Layout) -> GearboxGeometry:
    """The monitors' facts of the task at ``layout``, in the world frame."""
    mouth, _ = cell.geometry.mouth_in_world(layout)
    x, y, top = (float(v) for v in mouth)
    chk = cell.check
    partner = cell.geometry.partner
    # where the held part meets a partner's teeth: the partner's top (nan: no partner)
    teeth_top = math.nan if partner is None else float(
        np.max(partner.in_parent().vertices[:, 2]))
    period = cell.task.parts.partner.period_rad if cell.task.parts.partner else 0.0
    return GearboxGeometry(
        shaft_xy_m=(float(x), float(y)), shaft_top_z_m=top,
        seat_z_m=top - cell.geometry.depth_m,
        teeth_top_z_m=teeth_top,
        hole_half_m=cell.geometry.clearance_m + cell.geometry.held_radius_m,
        capture_radius_m=chk.capture_radius_mm / 1000,
        shaft_half_diag_m=0.0, gear_tip_radius_m=chk.fall_radius_mm / 1000,
        pitch_rad=period or 2 * math.pi, line_of_centres_rad=0.0, installed_offset_rad=0.0,
        held_name="part", fixed_name="fixed part", partner_name="partner part",
        phase_from_teeth=False)


def task_search(search: SearchConfig, cell: TaskCell) -> SearchConfig:
    """The search by touch for the task's parts, from ``task check``'s measurements where
    the gearbox's settings state its parts' own: the capture radius; the fall radius, which
    is also where the spiral gives up (no stop on the fixed part's top lies further off its
    axis); the spiral's pitch and path speed shrunk in proportion to the capture radius
    (at the gearbox's 3.3 mm: 4 mm and 40 mm/s, so the turns stay as close and the capture
    disc is crossed in as long); no ψ sweep for a round part, whose turn changes nothing.
    Everything else, and a scenario's ``[search]`` choices, as declared."""
    capture = cell.check.capture_radius_mm / 1000
    fall = cell.check.fall_radius_mm / 1000
    shrink = min(1.0, capture / SearchConfig().capture_radius_m)
    d = search.defaults
    defaults = dataclasses.replace(
        d, pitch_m=d.pitch_m * shrink, speed_m_s=d.speed_m_s * shrink, radius_m=fall,
        psi_sweep_rad=0.0 if cell.task.insertion.symmetry == "round" else d.psi_sweep_rad)
    return dataclasses.replace(search, capture_radius_m=capture, fall_radius_m=fall,
                               defaults=defaults)


def task_support_labels(m: mujoco.MjModel, top_z_m: float
                        ) -> tuple[frozenset[int], list[str | None]]:
    """The held part's bodies, and per geom its support label (``monitors.SUPPORTS``): a
    piece of the fixed part that reaches the mouth's height is its top, the others its
    sides."""
    gear = m.body("gear").id
    fixed = m.body("fixed").id
    partner = m.body("partner").id if mujoco.mj_name2id(
        m, mujoco.mjtObj.mjOBJ_BODY, "partner") >= 0 else -1
    labels: list[str | None] = []
    data = mujoco.MjData(m)
    mujoco.mj_forward(m, data)
    for i in range(m.ngeom):
        if int(m.geom_bodyid[i]) == partner:
            labels.append("installed_gear")
            continue
        if int(m.geom_bodyid[i]) != fixed:
            labels.append(None)
            continue
        top = float(data.geom_xpos[i][2] + m.geom_rbound[i])
        labels.append("shaft_top" if top >= top_z_m - 0.001 else "shaft_side")
    return frozenset({gear}), labels


def task_models(cfg: SimConfig, layout: Layout, arm_truth: PandaConfig) -> CellModels:
    """The task's cell at ``layout``: the truth, and the controller's model of the arm and
    the part it was told it holds (its mass off by the mismatch's payload error)."""
    cell = task_cell(cfg)
    mm = cfg.mismatch
    factor = 1.0 + mm.payload_mass_error_fraction if mm.enabled else 1.0
    model = mujoco.MjModel.from_xml_string(task_scene_xml(cfg, cell, layout, arm_truth))
    ctrl = mujoco.MjModel.from_xml_string(
        task_controller_xml(cfg, cell, arm_truth, mass_factor=factor))
    geometry = task_monitor_geometry(cell, layout)
    bodies, labels = task_support_labels(model, geometry.shaft_top_z_m)
    def qadr(name: str) -> int | None:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        return None if j < 0 else int(model.jnt_qposadr[j])

    return CellModels(model=model, ctrl_model=ctrl, geometry=geometry, gear_bodies=bodies,
                      support_of_geom=labels, bearing_qadr=qadr(BEARING_JOINT),
                      installed_qadr=qadr(PARTNER_JOINT))
