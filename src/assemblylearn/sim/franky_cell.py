"""The simulated cell behind libfranka's protocol: ``franky-sim``'s FR3 holding this
project's gear, with this project's gearbox in its world, or a task's held part and its
fixed part (and partner).

Everything the real-robot path does (``FrankaBackend`` through Franka's ``pylibfranka``,
``FrankaCell`` / ``FrankaTrialCell`` and their operator) can then run on a cell that
assembles, not only in free space. The parts are the very MJCF the ``Simulator`` steps
(``truth_scene_xml``, ``task_scene.task_scene_xml``): its default classes (renamed under
``CLASS_PREFIX``, since the two models share class names), meshes, physics options, the
body ``gearbox`` (the fixed part and partner of a task), and the body ``gear`` (a task's
held part) with a TCP site inside franky-sim's hand, whose frame is the flange turned −45°
about z, as in this project's arm. The robot's own geoms keep franky-sim's collision bits,
which do not meet the parts' (``scene``): the arm itself does not touch the fixed part, as
in the ``Simulator``.

The cell's truth is what an operator looking at it would see: ``CellTruth`` reads the
held part's TCP and the partner's angle from the server's MuJoCo data and judges them
with the simulator's own monitors (seated, on axis, meshed).

What differs from the ``Simulator``: franky-sim's arm (its FR3 model, joint friction and
armature, its hand), libfranka's model on the client side (pinocchio's, with the payload
``set_load`` gives) instead of the controller model of this project, and a loop at the
pace the two processes manage on the machine. It is a protocol-level rehearsal of the real
cell, not the simulator the figures are measured on.
"""

from __future__ import annotations

import json
import math
import os
import signal
import threading
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from assemblylearn.errors import AssemblyLearnError
from assemblylearn.scenario.layout import Layout
from assemblylearn.scenario.loader import Scenario
from assemblylearn.sim import monitors
from assemblylearn.sim.monitors import gearbox_geometry
from assemblylearn.sim.scene import truth_panda, truth_scene_xml
from assemblylearn.sim.task_cell import BEARING_JOINT, PARTNER_JOINT
from assemblylearn.sim.task_scene import task_cell, task_monitor_geometry, task_scene_xml

CLASS_PREFIX = "gearbox_"
HAND = "robot0_hand"  # franky-sim's first robot's hand body
TCP_SITE = "gear_tcp"


@dataclass(frozen=True)
class CellTruth:
    """What the cell's operator sees (see the module docstring)."""

    geometry: monitors.GearboxGeometry
    monitors: monitors.MonitorConfig
    tcp_site: int
    installed_qadr: int | None  # None: nothing to mesh with (a task without a partner)

    def read(self, model: Any, data: Any) -> dict[str, float | bool]:
        pos = np.array(data.site_xpos[self.tcp_site])
        phase = 0.0  # in phase where the monitors do not read it (as the Simulator)
        if self.installed_qadr is not None and self.geometry.phase_from_teeth:
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, data.site_xmat[self.tcp_site])
            phase = float(monitors.phase_error(self.geometry, quat[None],
                                               np.array([data.qpos[self.installed_qadr]]))[0])
        return monitors.assess_final(self.geometry, self.monitors, tcp_pos=pos, phase_rad=phase)


def _rename_classes(elem: ET.Element) -> None:
    for e in elem.iter():
        for attr in ("class", "childclass"):
            if attr in e.attrib:
                e.attrib[attr] = CLASS_PREFIX + e.attrib[attr]


def _scene_xml(scenario: Scenario, layout: Layout) -> str:
    """The cell the ``Simulator`` steps at ``layout``: the gearbox's, or a task's parts."""
    cfg = scenario.sim_config()
    if not scenario.is_mesh_task:
        return truth_scene_xml(cfg, layout)
    return task_scene_xml(cfg, task_cell(cfg), layout, truth_panda(cfg))


def _geometry(scenario: Scenario, layout: Layout) -> monitors.GearboxGeometry:
    if not scenario.is_mesh_task:
        return gearbox_geometry(scenario.scene, layout)
    return task_monitor_geometry(task_cell(scenario.sim_config()), layout)


def add_cell(sim: Any, scenario: Scenario, layout: Layout) -> None:
    """Put the gearbox at ``layout`` into franky-sim's world and the gear into its hand
    (``sim``: a ``franky_sim.mujoco_simulator.MujocoSimulator`` with one robot added, not
    yet started)."""
    ours = ET.fromstring(_scene_xml(scenario, layout))
    scene: ET.Element = sim.scene
    # physics options: the gearbox's contacts were tuned with them
    opt_ours, opt = ours.find("option"), scene.find("option")
    if opt is None:
        opt = ET.SubElement(scene, "option")
    assert opt_ours is not None
    opt.attrib.update({k: v for k, v in opt_ours.attrib.items() if k != "timestep"})
    for child in opt_ours:
        opt.append(child)
    # default classes (not the arm's), renamed
    default = scene.find("default")
    if default is None:  # pragma: no cover - franky-sim's scene has one
        default = ET.SubElement(scene, "default")
    ours_default = ours.find("default")
    assert ours_default is not None
    for cls in list(ours_default):
        if cls.get("class", "").startswith("panda"):
            continue
        _rename_classes(cls)
        default.append(cls)
    asset = scene.find("asset")
    assert asset is not None
    ours_asset = ours.find("asset")
    assert ours_asset is not None
    for mesh in list(ours_asset):
        if mesh.tag == "mesh":
            asset.append(mesh)
    world = ours.find("worldbody")
    assert world is not None
    gearbox = world.find("body[@name='gearbox']")
    gear = next((b for b in world.iter("body") if b.get("name") == "gear"), None)
    hand_ours = next((b for b in world.iter("body") if b.get("name") == "hand"), None)
    if gearbox is None or gear is None or hand_ours is None:
        raise AssemblyLearnError("the scene has no gearbox, gear or hand body")  # pragma: no cover
    tcp = hand_ours.find("site[@name='tcp']")
    assert tcp is not None
    hand = next((b for b in scene.iter("body") if b.get("name") == HAND), None)
    if hand is None:
        raise AssemblyLearnError(f"franky-sim's world has no body {HAND!r}: add the robot first")
    _rename_classes(gearbox)
    _rename_classes(gear)
    hand.append(gear)
    ET.SubElement(hand, "site", name=TCP_SITE, pos=tcp.get("pos", "0 0 0"), size="0.004")
    sim.worldbody.append(gearbox)


def cell_truth(scenario: Scenario, layout: Layout, model: Any) -> CellTruth:
    """The operator's view of the started cell (``model``: franky-sim's MjModel)."""
    hinge = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, PARTNER_JOINT)
    return CellTruth(geometry=_geometry(scenario, layout),
                     monitors=scenario.monitors, tcp_site=model.site(TCP_SITE).id,
                     installed_qadr=None if hinge < 0 else int(model.jnt_qposadr[hinge]))


def check_servable(scenario: Scenario) -> None:
    """The protocol simulator can serve ``scenario``'s cell: an FR3, franky-sim installed."""
    if scenario.robot != "fr3":
        raise AssemblyLearnError(f"scenario {scenario.name!r} is for a {scenario.robot}: the "
                                 "protocol simulator serves an FR3 (robot = \"fr3\")")
    try:
        import franky_sim  # noqa: F401
    except ImportError as exc:  # pragma: no cover - the [franka] extra
        raise AssemblyLearnError("serving a cell needs franky-sim: "
                                 "pip install 'assemblylearn[franka]'") from exc


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data))
    os.replace(tmp, path)


def replace_parts(model: Any, data: Any, layout: Layout, tooth_phase_rad: float) -> None:
    """The operator re-places the parts, as the simulated protocol does before each
    repetition (``Simulator.reset``, ``set_tooth_phase``): the fixed part back at its
    placement (its bearing at 0) and the partner turned to ``tooth_phase_rad``, both at
    rest. Without it the served cell keeps what every trial left: a shaft that an earlier
    insertion turned on its bearing meets the next gear's square hole turned."""
    for name, angle in ((BEARING_JOINT, 0.0),
                        (PARTNER_JOINT, tooth_phase_rad - layout.tooth_phase_rad)):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j >= 0:
            data.qpos[model.jnt_qposadr[j]] = angle
            data.qvel[model.jnt_dofadr[j]] = 0.0


def _replace_request(path: Path) -> float | None:
    """The tooth phase a re-place request asks for (``{"tooth_phase_rad": x}``), the file
    taken away; None without one (or while it is being written)."""
    try:
        asked = json.loads(path.read_text())
        phase = float(asked["tooth_phase_rad"])
    except (FileNotFoundError, json.JSONDecodeError, KeyError, TypeError, ValueError):
        return None
    path.unlink(missing_ok=True)
    return phase


def request_replace(path: Path, tooth_phase_rad: float, *, timeout_s: float = 10.0) -> None:
    """As the operator: ask the cell serving ``path`` (``serve``'s ``replace_path``) to
    re-place its parts, and wait until it has; RuntimeError if it did not in time."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps({"tooth_phase_rad": float(tooth_phase_rad)}))
    os.replace(tmp, path)
    deadline = time.monotonic() + timeout_s
    while path.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    if path.exists():
        raise RuntimeError(f"{path}: the served cell did not re-place its parts")


def serve(scenario: Scenario, layout: Layout, hostname: str, *,
          truth_path: Path | None = None, initial_q: tuple[float, ...] | None = None,
          ready: Callable[[str], None] = print, should_stop: Callable[[], bool] = lambda: False,
          replace_path: Path | None = None) -> None:
    """Serve the cell on ``hostname`` (libfranka's protocol, 1 kHz of wall-clock time) until
    ``should_stop()``, an interrupt or SIGTERM (from the main thread); ``truth_path`` (JSON,
    rewritten ten times a second): the operator's view (``CellTruth``), the simulated time
    and how many times the parts were re-placed; ``replace_path``: a file the operator
    writes (``{"tooth_phase_rad": x}``) to re-place the parts (``replace_parts``), read
    ten times a second and taken away once done."""
    check_servable(scenario)
    from franky_sim import SimulationServer
    from franky_sim.mujoco_simulator import MujocoSimulator

    kwargs = {} if initial_q is None else {"initial_q": initial_q}
    stop = [False]
    if threading.current_thread() is threading.main_thread():
        def on_term(signum: int, frame: object) -> None:  # leave through the with blocks
            stop[0] = True

        signal.signal(signal.SIGTERM, on_term)
    with MujocoSimulator() as sim:
        sim.add_robot(**kwargs)
        add_cell(sim, scenario, layout)
        with SimulationServer(sim, hostname_candidates=[hostname]) as server:
            truth = cell_truth(scenario, layout, sim.model)
            ready(f"Connect to the server using '{hostname}' as the robot IP address")
            step, last, replaced = 0, -math.inf, 0
            try:
                while not (stop[0] or should_stop()):
                    server.run_once()
                    step += 1
                    now = time.monotonic()
                    if now - last < 0.1:
                        continue
                    last = now
                    phase = None if replace_path is None else _replace_request(replace_path)
                    if phase is not None:
                        replace_parts(sim.model, sim.data, layout, phase)
                        replaced += 1
                    if truth_path is not None:
                        _write_json(truth_path, {"t_s": step * 1e-3, "replaced": replaced,
                                                 **truth.read(sim.model, sim.data)})
            except KeyboardInterrupt:
                pass
