"""Offscreen video of executed subtasks, replayed from their trial records.

Rendering uses MuJoCo's ``Renderer``; on a machine without a GPU or display that
needs OSMesa (Debian package ``libosmesa6``) and ``MUJOCO_GL=osmesa``, which the
package sets by default when no display is present. A missing GL backend raises
``RenderError`` with what to install, never a bare traceback.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from assemblylearn.errors import RenderError
from assemblylearn.robot.panda import N_JOINTS
from assemblylearn.seam.record import TrialRecord
from assemblylearn.sim.simulator import Simulator

COLLISION_GROUP = 3  # the scene's collision geoms (shaft, hole, teeth) are in group 3
# a replay longer than this plays faster, so that a video takes minutes at most to make: a
# frame takes about 0.15 s under OSMesa, and a 150 s search by touch at real time (4500
# frames) took over ten minutes
MAX_VIDEO_S = 30.0


def playback_speed(records: Sequence[TrialRecord], max_s: float = MAX_VIDEO_S) -> float:
    """How many times faster than real time ``records`` play: 1, or as much as keeps the
    video within ``max_s`` seconds."""
    total = sum(float(r.t[-1] - r.t[0]) for r in records if r.t.size > 1)
    return max(1.0, total / max_s)


def _renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # MuJoCo raises plain Exceptions for GL failures
        raise RenderError(
            f"offscreen rendering is not available ({exc}). On a machine without a GPU "
            "install OSMesa (Debian: apt-get install libosmesa6) and set MUJOCO_GL=osmesa"
        ) from exc


def check_rendering() -> None:
    """Raise RenderError now, before a long simulation, if no GL backend is available."""
    m = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><geom type="sphere" size="0.1"/></worldbody></mujoco>')
    _renderer(m, 16, 16).close()


def _camera(sim: Simulator) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.lookat[:] = [sim.geometry.shaft_xy_m[0], sim.geometry.shaft_xy_m[1] + 0.03,
                     sim.geometry.seat_z_m + 0.03]
    cam.distance = 0.45
    cam.azimuth = 135.0
    cam.elevation = -22.0
    return cam


def _collision_view() -> mujoco.MjvOption:
    opt = mujoco.MjvOption()
    opt.geomgroup[COLLISION_GROUP] = 1
    return opt


def _render_sample(renderer: mujoco.Renderer, d: mujoco.MjData, record: TrialRecord, i: int,
                   cam: mujoco.MjvCamera, opt: mujoco.MjvOption) -> np.ndarray:
    """One image of ``record``'s sample ``i``: its joint state put into ``d`` and drawn."""
    if record.truth is None:
        raise RenderError(f"a {record.subtask} record without the simulator's truth (a real "
                          "robot's) holds no scene to draw")
    d.qpos[:N_JOINTS] = record.q[i]
    d.qpos[N_JOINTS:] = record.truth.q_scene[i]
    mujoco.mj_forward(renderer.model, d)
    renderer.update_scene(d, camera=cam, scene_option=opt)
    return np.asarray(renderer.render())


def render_frame(sim: Simulator, record: TrialRecord, path: str | Path, *, index: int = -1,
                 width: int = 960, height: int = 720, azimuth_deg: float = 0.0,
                 elevation_deg: float = -8.0, distance_m: float = 0.2) -> None:
    """Write one PNG of ``record``'s sample ``index`` (default: its last) replayed in ``sim``:
    by default from the side, level with the shaft's top, where a gear stops or goes on."""
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    renderer = _renderer(sim.model, height, width)
    cam = _camera(sim)
    cam.lookat[2] = sim.geometry.shaft_top_z_m
    cam.azimuth, cam.elevation, cam.distance = azimuth_deg, elevation_deg, distance_m
    try:
        imageio.imwrite(path, _render_sample(renderer, mujoco.MjData(sim.model), record, index,
                                             cam, _collision_view()))
    finally:
        renderer.close()  # explicit: its clean-up at interpreter exit raises under OSMesa


def render_records(sim: Simulator, records: Sequence[TrialRecord], path: str | Path, *,
                   fps: int = 30, width: int = 640, height: int = 480,
                   max_s: float = MAX_VIDEO_S) -> int:
    """Write an MP4 (or GIF, by suffix) of ``records`` replayed in ``sim``, at real time or,
    for a replay longer than ``max_s``, at ``playback_speed``; returns frames."""
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    d = mujoco.MjData(sim.model)
    renderer = _renderer(sim.model, height, width)
    opt = _collision_view()
    cam = _camera(sim)
    frames = 0
    speed = playback_speed(records, max_s)
    try:
        with imageio.get_writer(path, fps=fps, macro_block_size=1) as writer:
            for rec in records:
                dt = float(rec.t[1] - rec.t[0]) if rec.t.size > 1 else 1e-3
                stride = max(1, round(speed / (fps * dt)))
                for i in range(0, rec.t.size, stride):
                    writer.append_data(_render_sample(renderer, d, rec, i, cam, opt))  # type: ignore[attr-defined]
                    frames += 1
    finally:
        renderer.close()  # explicit: its clean-up at interpreter exit raises under OSMesa
    return frames
