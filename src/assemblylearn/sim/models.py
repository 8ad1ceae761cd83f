"""A simulated cell's two models, built for the gearbox (here) or a task of meshes
(``task_scene.task_models``), and what the simulator reads of them."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from assemblylearn.robot.panda import PandaConfig
from assemblylearn.scenario.layout import Layout
from assemblylearn.scenario.sim import SimConfig
from assemblylearn.sim.monitors import GearboxGeometry, gearbox_geometry
from assemblylearn.sim.scene import (
    controller_model_xml,
    support_labels,
    truth_panda,
    truth_scene_xml,
)


@dataclass(frozen=True)
class CellModels:
    """A simulated cell's two models and what the simulator reads of them: the monitors'
    geometry, the held part's bodies, each geom's support label (``monitors.SUPPORTS``),
    and the scene joints' qpos addresses (None where there is no such joint)."""

    model: mujoco.MjModel
    ctrl_model: mujoco.MjModel
    geometry: GearboxGeometry
    gear_bodies: frozenset[int]
    support_of_geom: list[str | None]
    installed_qadr: int | None
    bearing_qadr: int | None


def gearbox_models(cfg: SimConfig, layout: Layout, arm_truth: PandaConfig) -> CellModels:
    """The gearbox cell at ``layout``: the truth, and the controller's model of the arm and
    the gear it was told it holds (its mass off by the mismatch's payload error)."""
    mm = cfg.mismatch
    gear_mass = cfg.scene.gear.mass_kg
    believed = gear_mass * (1.0 + mm.payload_mass_error_fraction) if mm.enabled else gear_mass
    model = mujoco.MjModel.from_xml_string(truth_scene_xml(cfg, layout))
    ctrl = mujoco.MjModel.from_xml_string(
        controller_model_xml(cfg.scene, arm_truth, gear_mass_kg=believed))
    bodies, labels = support_labels(model)
    return CellModels(model=model, ctrl_model=ctrl, geometry=gearbox_geometry(cfg.scene, layout),
                      gear_bodies=bodies, support_of_geom=labels,
                      installed_qadr=int(model.joint("installed_hinge").qposadr[0]),
                      bearing_qadr=int(model.joint("bearing").qposadr[0]))


def cell_scene_xml(cfg: SimConfig, layout: Layout) -> str:
    """The simulated cell at ``layout`` as one MJCF document: the gearbox's, or the task's."""
    if cfg.task is None:
        return truth_scene_xml(cfg, layout)
    from assemblylearn.sim import task_scene  # trimesh and CoACD, for a task only

    return task_scene.task_scene_xml(cfg, task_scene.task_cell(cfg), layout, truth_panda(cfg))
