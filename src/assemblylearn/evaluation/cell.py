"""The cell: what an execution needs from the world besides a robot.

A backend runs subtasks (``run_subtask(plan) -> TrialRecord``); a ``Cell`` does the rest of an
experiment: it places the parts for each repetition and brings the robot to where the skill
starts, and it judges whether the assembly succeeded.

* ``SimCell``: the simulated cell. Each repetition is a fresh simulator at the protocol's
  execution layout (the parts re-placed, unknown to the robot), and the simulator's monitors
  judge (seated, meshed, no safety stop).
* ``FrankaCell``: a real arm and a person. The operator re-places the parts when asked, the arm
  moves slowly to the skill's start, and success is the robot's own check (no reflex, every
  subtask ran) and then the operator's answer: nobody else can see whether the gear went on.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

from assemblylearn.skill.backend import Backend
from assemblylearn.skill.record import TrialRecord

if TYPE_CHECKING:
    from assemblylearn.robot.franka import FrankaBackend

FloatArray = NDArray[np.float64]


class Cell(Protocol):
    """See the module docstring."""

    name: str

    def start_repetition(self, rep: int, start_pos: FloatArray, start_quat: FloatArray
                         ) -> tuple[Backend, dict[str, float]]:
        """The parts placed for repetition ``rep`` and the robot near the skill's start pose;
        the backend to run on, and what is known of the layout (empty on a real cell)."""
        ...

    def judge(self, records: list[TrialRecord], n_subtasks: int) -> tuple[bool, str]:
        """Whether the repetition assembled the gear, and why not ("" on success)."""
        ...


class TrialCell(Protocol):
    """What an optimization needs from the world: one backend whose subtask trials each
    start where the subtask starts.

    prepare: bring the robot near the skill's start pose before the first subtask
        (simulator: it starts there; robot: a slow move).
    checkpoint / restore: remember the state a subtask starts from, and bring the cell back
        to it (simulator: its state; robot: a joint motion back, the gear held).
    before_push: set up the installed gear for a pushing trial with ``params``.
    layout: what is known of where the parts are (empty on a real cell).
    """

    backend: Backend
    layout: dict[str, float]

    def prepare(self, start_pos: FloatArray, start_quat: FloatArray) -> None: ...

    def checkpoint(self) -> object: ...

    def restore(self, token: object) -> None: ...

    def before_push(self, params: dict[str, float]) -> None: ...


class SimTrialCell:
    """The simulated cell at a subject's optimization layout. Each pushing trial meets the
    installed gear at a tooth phase drawn from its parameters, as a real cell leaves it
    wherever the last push turned it (so that a resumed trial sees the same phase)."""

    def __init__(self, scenario: object, layout: object) -> None:
        from assemblylearn.sim.layout import Layout
        from assemblylearn.sim.scenario import Scenario
        from assemblylearn.sim.simulator import Simulator

        if not isinstance(scenario, Scenario) or not isinstance(layout, Layout):
            raise TypeError("SimTrialCell needs a Scenario and a Layout")
        self.sim = Simulator(scenario.sim_config(), layout)
        self.backend: Backend = self.sim
        self.pitch_rad = scenario.scene.gear.pitch_angle_rad
        self.layout = dataclasses.asdict(layout)

    def prepare(self, start_pos: FloatArray, start_quat: FloatArray) -> None:
        """The simulated arm starts at the layout's start pose."""

    def checkpoint(self) -> object:
        return self.sim.snapshot()

    def restore(self, token: object) -> None:
        self.sim.restore(token)  # type: ignore[arg-type]

    def before_push(self, params: dict[str, float]) -> None:
        self.sim.set_tooth_phase(phase_of(params, self.pitch_rad))


LIFT_M = 0.045  # above a 30 mm shaft with margin: the held gear is clear of it


def lift(robot: FrankaBackend, lift_m: float = LIFT_M) -> None:
    """Raise the TCP straight up by ``lift_m`` at its orientation (so that a gear on the
    shaft comes off along the shaft's axis before any other motion), ~30 mm/s."""
    pos, quat = robot.tcp_pose()
    robot.move_to_pose(pos + np.array([0.0, 0.0, lift_m]), quat,
                       duration_s=max(1.0, lift_m / 0.03))


class FrankaTrialCell:
    """A real arm: a trial's start is its joint configuration, which the arm moves back to
    between trials, first lifting the held gear straight off the shaft (``lift``); the
    installed gear stays where the last push left it."""

    def __init__(self, backend: object, *, move_s: float = 4.0) -> None:
        from assemblylearn.robot.franka import FrankaBackend

        if not isinstance(backend, FrankaBackend):
            raise TypeError(f"FrankaTrialCell needs a FrankaBackend, got {type(backend).__name__}")
        self.robot = backend
        self.backend: Backend = backend
        self.move_s = move_s
        self.layout: dict[str, float] = {}

    def prepare(self, start_pos: FloatArray, start_quat: FloatArray) -> None:
        self.robot.move_to_pose(start_pos, start_quat, duration_s=max(self.move_s, 3.0))

    def checkpoint(self) -> object:
        return self.robot.joint_positions()

    def restore(self, token: object) -> None:
        lift(self.robot)
        self.robot.move_to_joints(np.asarray(token, dtype=float), self.move_s)

    def before_push(self, params: dict[str, float]) -> None:
        """Nothing to do: the real installed gear is where it is."""


def phase_of(params: dict[str, float], pitch_rad: float) -> float:
    """A tooth phase in [-pitch/2, pitch/2) that depends only on the trial's parameters."""
    import hashlib

    text = ",".join(f"{k}={params[k]!r}" for k in sorted(params))
    u = int(hashlib.sha256(text.encode()).hexdigest()[:12], 16) / 16**12
    return (u - 0.5) * pitch_rad


class SimCell:
    """The simulated cell of one subject of a scenario (see the module docstring)."""

    name = "sim"

    def __init__(self, scenario: object, *, seed: int, subject: int) -> None:
        from assemblylearn.sim.scenario import Scenario

        if not isinstance(scenario, Scenario):
            raise TypeError(f"SimCell needs a Scenario, got {type(scenario).__name__}")
        self.scenario, self.seed, self.subject = scenario, seed, subject

    def start_repetition(self, rep: int, start_pos: FloatArray, start_quat: FloatArray
                         ) -> tuple[Backend, dict[str, float]]:
        from assemblylearn.sim.simulator import Simulator

        layout = self.scenario.execution_layout(self.seed, self.subject, rep)
        return Simulator(self.scenario.sim_config(), layout), dataclasses.asdict(layout)

    def judge(self, records: list[TrialRecord], n_subtasks: int) -> tuple[bool, str]:
        last = records[-1]
        final = last.truth.final if last.truth is not None else {}
        ok = (len(records) == n_subtasks and last.succeeded
              and bool(final.get("seated")) and bool(final.get("meshed")))
        return ok, "" if ok else f"{last.subtask}: {last.reason}"


class FrankaCell:
    """A real arm and its operator (see the module docstring).

    ask: shows a question to the operator and returns the answer (the CLI: a terminal prompt;
        tests: scripted answers).
    move_s: how long the slow move to the skill's start takes [s].
    """

    name = "franka"

    def __init__(self, backend: object, ask: Callable[[str], str], *, move_s: float = 5.0) -> None:
        from assemblylearn.robot.franka import FrankaBackend

        if not isinstance(backend, FrankaBackend):
            raise TypeError(f"FrankaCell needs a FrankaBackend, got {type(backend).__name__}")
        self.backend, self.ask, self.move_s = backend, ask, move_s

    def start_repetition(self, rep: int, start_pos: FloatArray, start_quat: FloatArray
                         ) -> tuple[Backend, dict[str, float]]:
        lift(self.backend)  # the gear may still be on the shaft: off it along its axis first
        self.ask(f"repetition {rep}: re-place the parts as for autonomous work, keep clear of "
                 "the arm, then press Enter")
        self.backend.move_to_pose(start_pos, start_quat, duration_s=self.move_s)
        return self.backend, {}

    def judge(self, records: list[TrialRecord], n_subtasks: int) -> tuple[bool, str]:
        last = records[-1]
        if len(records) < n_subtasks or not last.succeeded:
            return False, f"{last.subtask}: {last.reason}"
        while True:
            answer = self.ask("is the gear on the shaft, seated and meshed? [y/n]").strip().lower()
            if answer in ("y", "yes"):
                return True, ""
            if answer in ("n", "no"):
                return False, "the operator saw it not assembled"


def franka_backend(ip: str, scenario: object, *, realtime: str = "ignore",
                   connect_timeout_s: float = 10.0) -> FrankaBackend:
    """The arm at ``ip`` set up for the scenario's cell: its impedance defaults, the gear as
    the payload libfranka compensates (its mass, centre of mass and inertia, held as the
    scene holds it: its bottom face at the TCP, ``tcp_offset_m`` beyond the flange) and the
    gear's bottom face as the end effector, with a Franka Hand's nominal end effector
    (Desk's default) beneath it."""
    from assemblylearn.robot.franka import NOMINAL_EE_M, FrankaBackend, FrankaConfig
    from assemblylearn.sim.scenario import Scenario

    if not isinstance(scenario, Scenario):
        raise TypeError(f"franka_backend needs a Scenario, got {type(scenario).__name__}")
    g = scenario.scene.gear
    m, r, h = g.mass_kg, g.tip_radius_m, g.thickness_m
    ixx, izz = m * (3 * r * r + h * h) / 12, m * r * r / 2  # a solid disc
    return FrankaBackend(ip, control=scenario.control,
                         cfg=FrankaConfig(realtime=realtime,
                                          ee_offset_m=scenario.tcp_offset_m - NOMINAL_EE_M,
                                          connect_timeout_s=connect_timeout_s,
                                          # the scenario's reflex and posture spring, as the
                                          # simulator's
                                          safety_force_n=scenario.monitors.safety_force_n,
                                          posture_stiffness_nm_per_rad=(
                                              scenario.control.posture_stiffness_nm_per_rad),
                                          posture_damping_nms_per_rad=(
                                              scenario.control.posture_damping_nms_per_rad)),
                         load_kg=m, load_com_m=(0.0, 0.0, scenario.tcp_offset_m - h / 2),
                         load_inertia_kg_m2=(ixx, ixx, izz))
