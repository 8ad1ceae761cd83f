"""``Skill``: the subtask sequence with its parameters, and running it on a backend.

A skill is a nominal skill (the learned setpoints) plus, per subtask, what optimization
changed: a shift of the setpoint in x, y and a turn in ψ, a change of its final depth,
the impedance stiffness, and a ψ wiggle α sin(ω t). This module does not know how the
nominal skill was learned, nor how the parameters were found.

Shifting a subtask: the whole setpoint is moved by (dx, dy) and turned by dψ about the
world z axis through its final position, so that x_f moves exactly by the offsets; a
final-depth change dz is blended in along the path (0 at the start, dz at the end, in
proportion to the distance travelled). The plan starts with a short minimum-jerk move
from wherever the robot is to the (shifted) setpoint's start.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from assemblylearn.config import require
from assemblylearn.scenario.search import SearchConfig, SearchParameters
from assemblylearn.seam import rotations
from assemblylearn.seam.backend import Backend
from assemblylearn.seam.plan import SUBTASKS, SubtaskPlan
from assemblylearn.seam.record import FailureKind, TrialRecord
from assemblylearn.seam.trajectory import SetpointTrajectory, min_jerk, with_psi_wiggle
from assemblylearn.skill.nominal import NominalSkill
from assemblylearn.skill.search import run_search_insertion

FloatArray = NDArray[np.float64]

# what each subtask should achieve, as a simulator's monitors judge it on the true state
# (recorded, never acted on: ``run_skill``): the approach only has to finish, the insertion
# to put the gear on the shaft by 5 mm, the push to seat and mesh it
SUBTASK_GOALS = {"approach": ("reach", 0.0), "insert": ("engage", 0.005), "push": ("seat", 0.0)}


@dataclass(frozen=True, kw_only=True)
class SubtaskParameters:
    """What optimization sets for one subtask; the defaults reproduce the nominal skill.

    dx_m, dy_m: shift of the setpoint [m]; dpsi_rad: its turn about world z [rad].
    dz_final_m: change of the final height, blended in along the path [m].
    stiffness: K as 6 values [N/m ×3, N·m/rad ×3], or None for the backend's default.
    wiggle_amplitude_rad, wiggle_omega_rad_s: ψ(t) += α sin(ω t) over the subtask.
    search: the search's tuned parameters (insertion with a search only), or None for the
        search's defaults.
    max_pressing_force_n: where set, the setpoint never lies more than f / K_z below the
        robot's height where the subtask starts (K_z its stiffness), the final depth raised
        as needed: blocked anywhere on its way down, the arm presses with at most f [N].
    """

    dx_m: float = 0.0
    dy_m: float = 0.0
    dpsi_rad: float = 0.0
    dz_final_m: float = 0.0
    stiffness: tuple[float, float, float, float, float, float] | None = None
    wiggle_amplitude_rad: float = 0.0
    wiggle_omega_rad_s: float = 1.0
    search: SearchParameters | None = None
    max_pressing_force_n: float | None = None

    def __post_init__(self) -> None:
        for name in ("dx_m", "dy_m", "dpsi_rad", "dz_final_m", "wiggle_amplitude_rad",
                     "wiggle_omega_rad_s"):
            require(math.isfinite(getattr(self, name)), f"{name} must be finite")
        if self.stiffness is not None:
            require(len(self.stiffness) == 6 and all(k > 0 for k in self.stiffness),
                    f"stiffness must be 6 positive values, got {self.stiffness}")
        require(self.wiggle_amplitude_rad >= 0, "wiggle_amplitude_rad must be >= 0")
        f = self.max_pressing_force_n
        require(f is None or (math.isfinite(f) and f > 0),
                f"max_pressing_force_n must be positive, got {f!r}")

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "dx_m": self.dx_m, "dy_m": self.dy_m, "dpsi_rad": self.dpsi_rad,
            "dz_final_m": self.dz_final_m,
            "stiffness": None if self.stiffness is None else list(self.stiffness),
            "wiggle_amplitude_rad": self.wiggle_amplitude_rad,
            "wiggle_omega_rad_s": self.wiggle_omega_rad_s}
        if self.search is not None:
            out["search"] = self.search.to_dict()
        if self.max_pressing_force_n is not None:  # left out: skills saved before it
            out["max_pressing_force_n"] = self.max_pressing_force_n
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SubtaskParameters:
        k = data.get("stiffness")
        return cls(dx_m=float(data["dx_m"]), dy_m=float(data["dy_m"]),
                   dpsi_rad=float(data["dpsi_rad"]), dz_final_m=float(data["dz_final_m"]),
                   stiffness=None if k is None else tuple(float(v) for v in k),  # type: ignore[arg-type]
                   wiggle_amplitude_rad=float(data["wiggle_amplitude_rad"]),
                   wiggle_omega_rad_s=float(data["wiggle_omega_rad_s"]),
                   search=None if data.get("search") is None
                   else SearchParameters.from_dict(data["search"]),
                   max_pressing_force_n=None if data.get("max_pressing_force_n") is None
                   else float(data["max_pressing_force_n"]))


def blend(pos: FloatArray) -> FloatArray:
    """How much of ``dz_final_m`` each sample of the path ``pos`` takes: the fraction of the
    path travelled there, 0 at its start, 1 at its end, shape (n,)."""
    step = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    travelled = np.concatenate([[0.0], np.cumsum(step)])
    return travelled / travelled[-1] if travelled[-1] > 0 else np.linspace(0, 1, len(pos))


def shifted_setpoint(pos: FloatArray, quat: FloatArray, dt_s: float,
                     p: SubtaskParameters) -> SetpointTrajectory:
    """The nominal samples moved as ``p`` says (see the module docstring)."""
    pivot = pos[-1]
    rz = rotations.rot_z(p.dpsi_rad)
    moved = (pos - pivot) @ rz.T + pivot + np.array([p.dx_m, p.dy_m, 0.0])
    if p.dz_final_m:
        moved[:, 2] += blend(pos) * p.dz_final_m
    turned = rotations.quat_multiply(rotations.euler_to_quat_wxyz(0.0, 0.0, p.dpsi_rad), quat)
    traj = SetpointTrajectory.from_samples(moved, turned, dt_s)
    if p.wiggle_amplitude_rad > 0:
        traj = with_psi_wiggle(traj, amplitude_rad=p.wiggle_amplitude_rad,
                               omega_rad_s=p.wiggle_omega_rad_s)
    return traj


@dataclass(frozen=True, kw_only=True, eq=False)
class Skill:
    """A nominal skill with per-subtask parameters (missing subtasks: the nominal)."""

    nominal: NominalSkill
    parameters: Mapping[str, SubtaskParameters] = field(default_factory=dict)
    transition_s: float = 0.4
    search: SearchConfig | None = None

    def params(self, subtask: str) -> SubtaskParameters:
        return self.parameters.get(subtask, SubtaskParameters())

    def with_parameters(self, subtask: str, p: SubtaskParameters) -> Skill:
        return Skill(nominal=self.nominal, parameters={**self.parameters, subtask: p},
                     transition_s=self.transition_s, search=self.search)

    @property
    def searches(self) -> bool:
        """Whether the insertion runs as a search (``skill.search``)."""
        return self.search is not None and self.search.enabled

    def setpoint(self, subtask: str) -> SetpointTrajectory:
        nom = self.nominal[subtask]
        return shifted_setpoint(nom.pos_m, nom.quat_wxyz, nom.dt_s, self.params(subtask))

    def plan(self, subtask: str, *, start_pos: FloatArray, start_quat: FloatArray,
             default_stiffness: FloatArray) -> SubtaskPlan:
        """The backend plan of ``subtask`` from the robot's current pose."""
        p = self.params(subtask)
        k = np.asarray(default_stiffness if p.stiffness is None else p.stiffness, dtype=float)
        traj = self.setpoint(subtask)
        if p.max_pressing_force_n is not None:
            # the least rise of dz_final that lifts every sample to the floor, each sample
            # rising by its share of it (``blend``)
            floor = float(start_pos[2]) - p.max_pressing_force_n / float(k[2])
            nom = self.nominal[subtask]
            share = blend(nom.pos_m)
            low = (traj.pos[:, 2] < floor) & (share > 0)
            if low.any():
                rise = float(np.max((floor - traj.pos[low, 2]) / share[low]))
                traj = shifted_setpoint(nom.pos_m, nom.quat_wxyz, nom.dt_s,
                                        replace(p, dz_final_m=p.dz_final_m + rise))
        if subtask == "push" and self.searches:
            traj = follow_shaft(traj, start_pos, start_quat)
        lead = min_jerk(pos0=start_pos, quat0=start_quat, pos1=traj.pos[0], quat1=traj.quat[0],
                        duration_s=self.transition_s, dt_s=traj.dt_s)
        goal, engagement = SUBTASK_GOALS[subtask]
        return SubtaskPlan(subtask=subtask, setpoint=lead.then(traj), stiffness=k, goal=goal,
                           engagement_m=engagement)

    def subtasks(self) -> list[str]:
        return [s for s in SUBTASKS if s in self.nominal.subtasks]


def follow_shaft(traj: SetpointTrajectory, start_pos: FloatArray, start_quat: FloatArray
                 ) -> SetpointTrajectory:
    """``traj`` moved in x, y and turned about world z so that it starts where the robot is:
    after a search by touch the gear is on the shaft, so the shaft's axis is where the TCP
    is (within the clearance), whatever the taught setpoints said. The push then follows
    the shaft the search found."""
    psi_now = rotations.pose6_from_pos_quat(np.asarray(start_pos)[None],
                                            np.asarray(start_quat)[None])[0, 5]
    psi_sp = rotations.pose6_from_pos_quat(traj.pos[:1], traj.quat[:1])[0, 5]
    dpsi = float(np.angle(np.exp(1j * (psi_now - psi_sp))))
    pivot = traj.pos[0]
    moved = (traj.pos - pivot) @ rotations.rot_z(dpsi).T + pivot
    moved[:, :2] += np.asarray(start_pos)[:2] - pivot[:2]
    turned = rotations.quat_multiply(rotations.euler_to_quat_wxyz(0.0, 0.0, dpsi), traj.quat)
    return SetpointTrajectory.from_samples(moved, turned, traj.dt_s)


def run_skill(skill: Skill, backend: Backend, *, default_stiffness: FloatArray,
              subtasks: list[str] | None = None) -> list[TrialRecord]:
    """Execute the skill's subtasks in order from the robot's current state, as the arm
    would: stop at the first failure the robot itself sees (``stops_the_sequence``); a
    simulator's verdict on the true state (``FailureKind.GOAL``: an insertion it sees
    blocked on the shaft's top or off the shaft) is recorded and the sequence goes on.
    Returns the records of the subtasks that ran. With a search (``Skill.search``), the
    insertion is a search by touch (``skill.search``)."""
    records = []
    for sub in subtasks or skill.subtasks():
        pos, quat = backend.tcp_pose()
        plan = skill.plan(sub, start_pos=np.asarray(pos), start_quat=np.asarray(quat),
                          default_stiffness=default_stiffness)
        if sub == "insert" and skill.searches:
            assert skill.search is not None
            rec = run_search_insertion(plan, backend, cfg=skill.search,
                                       params=skill.params(sub).search)
        else:
            rec = backend.run_subtask(plan)
        records.append(rec)
        if stops_the_sequence(rec):
            break
    return records


def stops_the_sequence(record: TrialRecord) -> bool:
    """Whether a subtask's failure ends the sequence: one the robot sees (a reflex, its
    instability, a timeout, the search's own verdicts), and the simulator's own trouble (its
    state cannot go on). A failure of unknown kind (a record written before kinds) stops it."""
    if record.succeeded:
        return False
    kind = record.failure_kind
    return kind is None or kind.robot_sees or kind is FailureKind.SIMULATION
