"""``task check``: compile a task's cell and measure what the pipeline needs from its parts.

Every measurement is a descent along the insertion axis in ``task_cell``'s check cell:
the held part starts ``APPROACH_M`` above the mouth at an offset normal to the axis and
its setpoint runs down to ``PRESS_M`` past the insertion depth at ``SPEED_M_S``, then
holds; where the TCP comes to rest says what happened.

- depth: at zero offset, how far past the mouth the held part got, and the largest
  interpenetration of any contact between the parts on the way;
- capture radius: the largest offset still guided to depth, by bisection in ±x and ±y of
  the fixed part's frame (the median of the four);
- top: where a descent ``TOP_OFFSET_FACTOR`` × the capture radius off the axis stops,
  as a height above the mouth (what the search by touch reads as "on the part, off the
  hole");
- fall radius: how far off the axis the held part still stops on that surface, by
  bisection in the four directions (the median), beyond which it goes down beside it.

MuJoCo's warnings are counted over every descent; a check passes with none.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from assemblylearn.config import to_mapping
from assemblylearn.errors import ConfigError
from assemblylearn.provenance import digest
from assemblylearn.scenario.control import ImpedanceConfig
from assemblylearn.scenario.layout import Layout
from assemblylearn.scenario.loader import Scenario
from assemblylearn.scenario.scene import PhysicsConfig
from assemblylearn.scenario.task import TaskConfig
from assemblylearn.seam import rotations
from assemblylearn.sim.parts import PartGeometry, cache_dir, cached_json
from assemblylearn.sim.task_cell import TaskGeometry, check_cell_xml, scenario_task, task_geometry

APPROACH_M = 0.010
PRESS_M = 0.002  # past the depth: 5 N at the default 2500 N/m once the part is in
SPEED_M_S = 0.02
HOLD_S = 0.2
# a descent is over once the TCP has stopped this long, short of its setpoint by
# STUCK_LAG_M (pressing on something), or at the setpoint's end
SETTLE_S = 0.1
STUCK_LAG_M = 0.003
SETTLED_SPEED_M_S = 0.001
DEPTH_TOLERANCE_M = 0.0005  # "at depth": within this of it
TOP_OFFSET_FACTOR = 3.0  # × the capture radius: off the hole, beside it
BISECTION_STEPS = 8
FALL_DROP_M = 0.002  # a descent that ends this far below the top went down beside it
MAX_PENETRATION_M = 0.0005  # no descent may push one part this far into the other
MEASURE_VERSION = 1
# where the simulated cell's measurements are made: the parts' own frame on the table
MEASURE_LAYOUT = Layout(x_m=0.5, y_m=0.0, psi_rad=0.0, tooth_phase_rad=0.0)
DIRECTIONS = ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))


@dataclass(frozen=True)
class Descent:
    offset_m: float
    direction: tuple[float, float]
    depth_m: float  # how far past the mouth the TCP came to rest (< 0: above it)
    lateral_m: float  # its distance from the axis at rest
    penetration_m: float  # the deepest contact between the parts on the way
    warnings: int


@dataclass(frozen=True)
class PartReport:
    name: str
    file: str
    kind: str
    method: str
    pieces: int
    worst_error_mm: float
    near_axis_error_mm: float
    seconds: float


@dataclass(frozen=True)
class TaskCheck:
    """What ``task check`` measured; ``passed`` when the insertion reaches its depth
    within ``DEPTH_TOLERANCE_M``, interpenetrates by no more than the clearance, and MuJoCo
    warned of nothing."""

    task: str
    clearance_mm: float
    depth_mm: float
    depth_reached_mm: float
    insertion_penetration_mm: float  # the deepest contact of the insertion at the mouth
    max_penetration_mm: float  # of any descent
    capture_radius_mm: float
    capture_by_direction_mm: list[float]
    top_height_mm: float  # above the mouth, where a descent off it stops
    top_offset_mm: float
    fall_radius_mm: float
    fall_by_direction_mm: list[float]
    warnings: int
    descents: int
    parts: list[PartReport] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.problems

    def to_json(self) -> dict[str, Any]:
        return {**asdict(self), "passed": self.passed}


class CheckCell:
    """The compiled check cell and its descents."""

    def __init__(self, ctrl: ImpedanceConfig, phys: PhysicsConfig, geo: TaskGeometry,
                 layout: Layout) -> None:
        self.geo = geo
        self.xml = check_cell_xml(ctrl, phys, geo, layout)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        held = m.body("held").id
        self._is_held = np.asarray(m.geom_bodyid) == held
        self.mouth, self.axis = geo.mouth_in_world(layout)
        # the fixed frame's axes in the world, for the directions
        self._dirs = rotations.rot_z(layout.psi_rad) @ geo.fixed.rot
        self.descents = 0

    def _offset(self, offset_m: float, direction: tuple[float, float]) -> np.ndarray:
        d = self._dirs @ np.array([direction[0], direction[1], 0.0])
        d -= (d @ self.axis) * self.axis
        return offset_m * d / np.linalg.norm(d)

    def descend(self, offset_m: float, direction: tuple[float, float] = (1.0, 0.0)) -> Descent:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        start = self.mouth + self._offset(offset_m, direction) - APPROACH_M * self.axis
        travel = APPROACH_M + self.geo.depth_m + PRESS_M
        d.qpos[:3] = start
        d.ctrl[:3] = start
        mujoco.mj_forward(m, d)
        dt = m.opt.timestep
        n_move = int(math.ceil(travel / SPEED_M_S / dt))
        n = n_move + int(HOLD_S / dt)
        deepest = 0.0
        still = 0
        settle = int(SETTLE_S / dt)
        for i in range(n):
            s = min(1.0, (i + 1) / n_move)
            d.ctrl[:3] = start + s * travel * self.axis
            mujoco.mj_step(m, d)
            if d.ncon:
                dist = d.contact.dist[:d.ncon]
                g = d.contact.geom[:d.ncon]
                between = self._is_held[g[:, 0]] != self._is_held[g[:, 1]]
                if between.any():
                    deepest = max(deepest, -float(dist[between].min()))
            if not np.all(np.isfinite(d.qpos)):
                break
            lag = float((d.ctrl[:3] - d.qpos[:3]) @ self.axis)
            slow = float(np.linalg.norm(d.qvel[:3])) < SETTLED_SPEED_M_S
            still = still + 1 if slow and (lag > STUCK_LAG_M or s >= 1.0) else 0
            if still >= settle:
                break
        rel = d.qpos[:3] - self.mouth
        along = float(rel @ self.axis)
        lateral = float(np.linalg.norm(rel - along * self.axis))
        self.descents += 1
        return Descent(offset_m=offset_m, direction=direction, depth_m=along,
                       lateral_m=lateral, penetration_m=deepest,
                       warnings=int(sum(w.number for w in d.warning)))


def _bisect(test: Any, lo: float, hi: float, steps: int = BISECTION_STEPS) -> float:
    """The largest x in [lo, hi] with test(x) true, given test(lo) and not test(hi)."""
    for _ in range(steps):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if test(mid) else (lo, mid)
    return lo


def check_task(scenario: Scenario, *, progress: Any = None) -> tuple[TaskCheck, CheckCell]:
    """Measure the task ``scenario`` (see the module docstring) at its nominal layout."""
    return check_parts(scenario_task(scenario), scenario.control, scenario.scene.physics,
                       scenario.layout.nominal(), progress=progress)


def check_parts(task: TaskConfig, ctrl: ImpedanceConfig, phys: PhysicsConfig, layout: Layout,
                *, progress: Any = None) -> tuple[TaskCheck, CheckCell]:
    """Measure ``task`` (see the module docstring) with the parts at ``layout``."""
    geo = task_geometry(task)
    cell = CheckCell(ctrl, phys, geo, layout)
    warnings = 0
    problems: list[str] = []

    deepest = 0.0

    def run(offset: float, direction: tuple[float, float] = (1.0, 0.0)) -> Descent:
        nonlocal warnings, deepest
        out = cell.descend(offset, direction)
        warnings += out.warnings
        deepest = max(deepest, out.penetration_m)
        if progress is not None:
            progress()
        return out

    def at_depth(x: Descent) -> bool:
        return x.depth_m >= geo.depth_m - DEPTH_TOLERANCE_M and x.lateral_m < geo.held_radius_m

    zero = run(0.0)
    if not at_depth(zero):
        problems.append(f"an insertion at the mouth stopped {zero.depth_m * 1e3:.2f} mm past it, "
                        f"not at its depth {geo.depth_m * 1e3:g} mm")
    if zero.penetration_m > geo.clearance_m:
        problems.append(f"the insertion at the mouth interpenetrated the parts by "
                        f"{zero.penetration_m * 1e3:.3f} mm, more than the "
                        f"{geo.clearance_m * 1e3:.3f} mm clearance")
    hi = max(geo.held_radius_m, 4 * geo.clearance_m)
    captures = []
    for direction in DIRECTIONS:
        if at_depth(run(hi, direction)):
            captures.append(hi)  # guided in from as far as the bisection looks
            continue
        captures.append(_bisect(lambda r, dr=direction: at_depth(run(r, dr)), 0.0, hi))
    capture = statistics.median(captures)
    top_offset = TOP_OFFSET_FACTOR * max(capture, geo.clearance_m)
    tops = [run(top_offset, dr) for dr in DIRECTIONS]
    top = statistics.median(-t.depth_m for t in tops)
    if any(at_depth(t) for t in tops):
        problems.append(f"a descent {top_offset * 1e3:.1f} mm off the axis went in, beyond "
                        f"the capture radius the bisection found")

    def on_top(r: float, direction: tuple[float, float]) -> bool:
        return -run(r, direction).depth_m >= top - FALL_DROP_M

    extent = float(np.max(np.linalg.norm(geo.fixed.mesh.vertices[:, :2] - geo.mouth_f[:2],
                                         axis=1)))
    far = extent + geo.held_radius_m + 0.005
    falls = []
    for direction in DIRECTIONS:
        if on_top(far, direction):
            falls.append(far)
        else:
            falls.append(_bisect(lambda r, dr=direction: on_top(r, dr), top_offset, far,
                                 steps=BISECTION_STEPS - 2))
    if deepest > MAX_PENETRATION_M:
        problems.append(f"a descent interpenetrated the parts by {deepest * 1e3:.3f} mm, "
                        f"more than {MAX_PENETRATION_M * 1e3:g} mm: one passes through the other")
    if warnings:
        problems.append(f"MuJoCo warned {warnings} times over the descents")
    parts = [_part_report("parts.held", str(geo.held.config.path), geo.held_geometry),
             _part_report("parts.fixed", str(geo.fixed.config.path), geo.fixed_geometry)]
    if geo.partner is not None and geo.partner_geometry is not None:
        parts.append(_part_report("parts.partner", str(geo.partner.config.path),
                                  geo.partner_geometry))
    result = TaskCheck(
        task=task.name, clearance_mm=geo.clearance_m * 1e3, depth_mm=geo.depth_m * 1e3,
        depth_reached_mm=zero.depth_m * 1e3,
        insertion_penetration_mm=zero.penetration_m * 1e3,
        max_penetration_mm=deepest * 1e3,
        capture_radius_mm=capture * 1e3,
        capture_by_direction_mm=[c * 1e3 for c in captures],
        top_height_mm=top * 1e3, top_offset_mm=top_offset * 1e3,
        fall_radius_mm=statistics.median(falls) * 1e3,
        fall_by_direction_mm=[f * 1e3 for f in falls], warnings=warnings,
        descents=cell.descents, parts=parts, problems=problems)
    return result, cell


def _part_report(name: str, file: str, g: PartGeometry) -> PartReport:
    return PartReport(name=name, file=Path(file).name, kind=g.kind, method=g.method,
                      pieces=g.n_pieces, worst_error_mm=max(0.0, g.worst_error_m * 1e3),
                      near_axis_error_mm=max(0.0, g.out_near_m * 1e3), seconds=g.seconds)


def measured(task: TaskConfig, ctrl: ImpedanceConfig, phys: PhysicsConfig) -> TaskCheck:
    """``check_parts`` of ``task`` at a layout of its own, made once per task, stiffness and
    physics and cached (``parts.cache_dir``): what the simulated arm's cell, its monitors
    and the search read of the task. A task that does not pass its check is refused."""
    key = digest({"version": MEASURE_VERSION, "task": to_mapping(task),
                  "control": to_mapping(ctrl), "physics": to_mapping(phys)})
    path = cache_dir() / "checks" / f"{key.split(':')[1]}.json"

    def load(data: dict[str, Any]) -> TaskCheck:
        data.pop("passed", None)
        return TaskCheck(**{**data, "parts": [PartReport(**p) for p in data["parts"]]})

    result = cached_json(path, make=lambda: check_parts(task, ctrl, phys, MEASURE_LAYOUT)[0],
                         load=load, dump=TaskCheck.to_json)
    if not result.passed:
        raise ConfigError(f"task {task.name!r} does not pass its check ("
                          + "; ".join(result.problems) + "): run 'assemblylearn task check'")
    return result
