"""The real cells (``seam.cell``'s protocols on a Franka arm) and the arm set up for a
scenario's cell."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from assemblylearn.franka.backend import NOMINAL_EE_M, FrankaBackend, FrankaConfig
from assemblylearn.robot.panda import HAND_YAW_RAD
from assemblylearn.scenario.loader import Scenario
from assemblylearn.scenario.part_mesh import Payload, held_payload
from assemblylearn.seam.backend import Backend
from assemblylearn.seam.cell import (
    RETURN_LIFT_M,
    RETURN_LIFT_SPEED_M_S,
    RETURN_MOVE_S,
    Verdict,
    return_time_s,
)
from assemblylearn.seam.record import FailureKind, TrialRecord
from assemblylearn.seam.trajectory import move_duration_s

FloatArray = NDArray[np.float64]

GEARBOX_QUESTION = "is the gear on the shaft, seated and meshed?"


def lift(robot: FrankaBackend, lift_m: float = RETURN_LIFT_M) -> None:
    """Raise the TCP straight up by ``lift_m`` at its orientation (so that a gear on the
    shaft comes off along the shaft's axis before any other motion), at up to 50 mm/s."""
    pos, quat = robot.tcp_pose()
    robot.move_to_pose(pos + np.array([0.0, 0.0, lift_m]), quat,
                       duration_s=move_duration_s(lift_m, RETURN_LIFT_SPEED_M_S,
                                                  at_least_s=1.0))


class FrankaTrialCell:
    """A real arm: a trial's start is its joint configuration, which the arm moves back to
    between trials, first lifting the held gear straight off the shaft (``lift``); the
    installed gear stays where the last push left it."""

    def __init__(self, backend: FrankaBackend, *, move_s: float = RETURN_MOVE_S) -> None:
        self.robot = backend
        self.backend: Backend = backend
        self.move_s = move_s
        self.layout: dict[str, float] = {}
        self.return_time_s = return_time_s(move_s)

    def prepare(self, start_pos: FloatArray, start_quat: FloatArray) -> None:
        self.robot.move_to_pose(start_pos, start_quat, duration_s=max(self.move_s, 3.0))

    def checkpoint(self) -> object:
        return self.robot.joint_positions()

    def restore(self, token: object) -> None:
        lift(self.robot)
        self.robot.move_to_joints(np.asarray(token, dtype=float), self.move_s)

    def before_push(self, params: dict[str, float]) -> None:
        """Nothing to do: the real installed gear is where it is."""

    def redraw(self, params: dict[str, float], draw: int) -> None:
        """Nothing to draw: a real arm's trials are never abandoned."""


class FrankaCell:
    """A real arm and a person. The operator re-places the parts when asked, the arm moves
    slowly to the skill's start, and success is the robot's own check (no reflex, every
    subtask ran) and then the operator's answer: nobody else can see whether the gear went on.

    ask: shows a question to the operator and returns the answer (the CLI: a terminal prompt;
        tests: scripted answers).
    move_s: how long the slow move to the skill's start takes [s].
    assembled: what the operator is asked to have seen (``assembled_question``).
    """

    name = "franka"

    def __init__(self, backend: FrankaBackend, ask: Callable[[str], str], *,
                 move_s: float = 5.0, assembled: str = GEARBOX_QUESTION) -> None:
        self.backend, self.ask, self.move_s = backend, ask, move_s
        self.assembled = assembled

    def start_repetition(self, rep: int, start_pos: FloatArray, start_quat: FloatArray
                         ) -> tuple[Backend, dict[str, float]]:
        lift(self.backend)  # the gear may still be on the shaft: off it along its axis first
        self.ask(f"repetition {rep}: re-place the parts as for autonomous work, keep clear of "
                 "the arm, then press Enter")
        self.backend.move_to_pose(start_pos, start_quat, duration_s=self.move_s)
        return self.backend, {}

    def judge(self, records: list[TrialRecord], n_subtasks: int) -> Verdict:
        last = records[-1]
        if len(records) < n_subtasks or not last.succeeded:
            return Verdict.failed(last)
        while True:
            answer = self.ask(f"{self.assembled} [y/n]").strip().lower()
            if answer in ("y", "yes"):
                return Verdict(success=True)
            if answer in ("n", "no"):
                return Verdict.failed(last, kind=FailureKind.GOAL,
                                      reason="the operator saw it not assembled")


def assembled_question(scenario: Scenario) -> str:
    """What the operator of the scenario's cell judges a repetition by: the gear seated and
    meshed, or a task's held part in to its depth (and in mesh with its partner)."""
    if scenario.parts is None:
        return GEARBOX_QUESTION
    meshed = " and in mesh with the partner part" if scenario.parts.partner is not None else ""
    return f"is the held part in the fixed part to its full depth{meshed}?"


def held_load(scenario: Scenario) -> Payload:
    """What the arm holds, in the flange frame: the gear (a solid disc, its bottom face at the
    TCP) or a task's held part (its mesh, ``part_mesh.held_payload``), the TCP frame being
    the flange's turned by the hand's yaw and moved ``tcp_offset_m`` along its z."""
    if scenario.parts is not None:
        tcp = held_payload(scenario.parts.held)
    else:
        g = scenario.scene.gear
        m, r, h = g.mass_kg, g.tip_radius_m, g.thickness_m
        ixx, izz = m * (3 * r * r + h * h) / 12, m * r * r / 2
        tcp = Payload(mass_kg=m, com_m=(0.0, 0.0, -h / 2),
                      inertia_kg_m2=((ixx, 0.0, 0.0), (0.0, ixx, 0.0), (0.0, 0.0, izz)))
    c, s = math.cos(HAND_YAW_RAD), math.sin(HAND_YAW_RAD)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    com = rot @ np.asarray(tcp.com_m) + np.array([0.0, 0.0, scenario.tcp_offset_m])
    inertia = rot @ np.asarray(tcp.inertia_kg_m2) @ rot.T
    return Payload(mass_kg=tcp.mass_kg, com_m=(float(com[0]), float(com[1]), float(com[2])),
                   inertia_kg_m2=tuple((float(a), float(b), float(d)) for a, b, d in inertia))


def franka_backend(ip: str, scenario: Scenario, *, realtime: str = "ignore",
                   connect_timeout_s: float = 10.0) -> FrankaBackend:
    """The arm at ``ip`` set up for the scenario's cell: its impedance defaults, what it
    holds as the payload libfranka compensates (``held_load``) and the held part's TCP as
    the end effector, with a Franka Hand's nominal end effector (Desk's default) beneath it."""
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
                         load=held_load(scenario))
