"""Learning a nominal skill from demonstrations: the paper's §III, end to end.

``learn_subtask``: the demonstrations of one subtask → per DoF (x, y, z, φ, θ, ψ), the
selected demonstration (``selection``), recomposed into one pose trajectory and smoothed
(``smoothing``) → a ``NominalTrajectory``. ``learn_skill``: every subtask of one subject's
demonstrations file → a ``NominalSkill``.

Conventions. The demonstrations are put on one time grid, ``k / rate_hz`` for k < n with
n the shortest demonstration's sample count (the paper records every demonstration for a
fixed time; any longer one is cut to the shortest). Orientations are the demonstrations'
unwrapped extrinsic x-y-z Euler angles (``Demonstration.pose``); since φ sits near ±π with
the tool pointing down, each demonstration's angles are shifted by whole turns so that
they start within half a turn of the first demonstration's, or the same orientation could
read as two angles 2π apart. The smoothed angles are turned back into quaternions through
``assemblylearn.seam.rotations``. Demonstration indices are 0-based, in the given order
(file order for ``learn_skill``). The ground truth that synthetic demonstrations carry in
their metadata is never read.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from assemblylearn.config import to_mapping
from assemblylearn.demos.record import SUBTASKS, Demonstration
from assemblylearn.demos.storage import read_demonstrations
from assemblylearn.errors import LearningError
from assemblylearn.learning.config import LearningConfig, Selection
from assemblylearn.learning.selection import DofSelection, select_dof
from assemblylearn.learning.smoothing import SmoothedSignal, smooth_signal
from assemblylearn.seam import rotations
from assemblylearn.seam.plan import DOF_NAMES
from assemblylearn.skill.nominal import NominalSkill, NominalTrajectory

FloatArray = NDArray[np.float64]

_ANGLE_DOFS = (3, 4, 5)
_RATE_REL_TOL = 1e-9


def quat_from_euler_series(euler: FloatArray) -> FloatArray:
    """Extrinsic x-y-z Euler angles, shape (n, 3) [rad] → quaternions ``wxyz``, shape (n, 4).

    ``R = Rz(ψ) Ry(θ) Rx(φ)``, i.e. q = q_z(ψ) ⊗ q_y(θ) ⊗ q_x(φ); continuous in the angles.
    """
    e = np.asarray(euler, dtype=np.float64)
    axes = np.eye(3)
    qx = rotations.quat_from_rotvec(e[:, 0:1] * axes[0])
    qy = rotations.quat_from_rotvec(e[:, 1:2] * axes[1])
    qz = rotations.quat_from_rotvec(e[:, 2:3] * axes[2])
    q = rotations.quat_multiply(qz, rotations.quat_multiply(qy, qx))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _where(demo: Demonstration, index: int) -> str:
    return f"demonstration {index} ({demo.source})"


def check_demonstrations(demos: Sequence[Demonstration], *, config: LearningConfig,
                         source: str = "<memory>") -> tuple[str, float, int]:
    """Validate one subtask's demonstrations; (subtask, rate [Hz], common sample count).

    Raises LearningError naming the file, demonstration, field and value at fault.
    """
    demos = list(demos)
    if not demos:
        raise LearningError(f"{source}: no demonstrations to learn from")
    subtask = demos[0].subtask
    others = sorted({d.subtask for d in demos} - {subtask})
    if others:
        raise LearningError(f"{source}: demonstrations of several subtasks given together "
                            f"({[subtask, *others]}); learn one subtask at a time")
    if len(demos) < 2:
        raise LearningError(f"{source}: subtask {subtask!r} has {len(demos)} demonstration; "
                            f"selecting the most consistent one needs at least 2")
    rate = float(demos[0].rate_hz)
    for i, d in enumerate(demos):
        if abs(d.rate_hz - rate) > _RATE_REL_TOL * rate:
            raise LearningError(f"{source}: subtask {subtask!r}: unequal rates, {_where(d, i)} "
                                f"at rate_hz = {d.rate_hz:g}, {_where(demos[0], 0)} at {rate:g}")
    for i, d in enumerate(demos):
        if d.n_samples < config.min_samples:
            raise LearningError(
                f"{source}: subtask {subtask!r}: {_where(d, i)} has {d.n_samples} samples "
                f"({d.duration_s:.3f} s); {config.n_subintervals} sub-intervals of at least "
                f"{config.min_segment_samples} samples (the STFT window) need "
                f"{config.min_samples}")
        for name, arr in (("pos", d.pos), ("quat", d.quat)):
            bad = np.argwhere(~np.isfinite(arr))
            if bad.size:
                raise LearningError(f"{source}: subtask {subtask!r}: {_where(d, i)} has NaN or "
                                    f"inf in field {name!r} at sample {int(bad[0, 0])}, "
                                    f"column {int(bad[0, 1])}")
    return subtask, rate, min(d.n_samples for d in demos)


def demonstration_poses(demos: Sequence[Demonstration], n_samples: int) -> FloatArray:
    """The demonstrations' poses on the common grid, shape (n_demos, n_samples, 6) [m, rad],
    angles on the first demonstration's branch (see module docstring)."""
    poses = np.stack([d.pose[:n_samples] for d in demos])                  # (n_demos, n, 6)
    for j in _ANGLE_DOFS:
        turns = np.round((poses[:, 0, j] - poses[0, 0, j]) / (2.0 * np.pi))
        poses[:, :, j] -= 2.0 * np.pi * turns[:, None]
    return poses


@dataclass(frozen=True, eq=False)
class SubtaskLearning:
    """Everything learned for one subtask.

    subtask : str
    rate_hz : float
    sources : tuple of str
        Where each demonstration came from, in index order.
    poses : array, shape (n_demos, n, 6)
        The demonstrations on the common grid [m, rad].
    dofs : dict DoF name → DofSelection
    raw : array, shape (n, 6)
        The recomposed selection: column j is DoF j of demonstration ``dofs[name].selected``
        [m, rad].
    smoothed : dict DoF name → SmoothedSignal
    trajectory : NominalTrajectory
        The smoothed nominal setpoint and its learning report.
    seconds : float
        Wall time of learning this subtask [s].
    """

    subtask: str
    rate_hz: float
    sources: tuple[str, ...]
    poses: FloatArray
    dofs: dict[str, DofSelection]
    raw: FloatArray
    smoothed: dict[str, SmoothedSignal]
    trajectory: NominalTrajectory
    seconds: float

    @property
    def selected(self) -> dict[str, int]:
        return {k: v.selected for k, v in self.dofs.items()}

    @property
    def log_likelihood(self) -> dict[str, list[float]]:
        return {k: v.log_likelihood.tolist() for k, v in self.dofs.items()}

    @property
    def smoothed_pose(self) -> FloatArray:
        """shape (n, 6) [m, rad]."""
        return np.stack([self.smoothed[k].values for k in DOF_NAMES], axis=1)


def select_subtask(demos: Sequence[Demonstration], config: LearningConfig, *,
                   source: str = "<memory>", rule: Selection | None = None
                   ) -> tuple[FloatArray, dict[str, DofSelection], float]:
    """The selection alone (no smoothing): (poses, shape (n_demos, n, 6); per-DoF
    selections; rate [Hz]). DoF j's LBG draws come from ``default_rng((seed, j))``, so a
    DoF's result does not depend on which other DoFs or subtasks are learned."""
    _, rate, n = check_demonstrations(demos, config=config, source=source)
    poses = demonstration_poses(demos, n)
    dofs = {name: select_dof(poses[:, :, j], rate_hz=rate, config=config,
                             rng=np.random.default_rng((config.seed, j)), rule=rule)
            for j, name in enumerate(DOF_NAMES)}
    return poses, dofs, rate


def learn_subtask(demos: Sequence[Demonstration], config: LearningConfig | None = None, *,
                  source: str = "<memory>") -> SubtaskLearning:
    """Learn one subtask's nominal trajectory from its demonstrations (≥ 2, one rate)."""
    cfg = LearningConfig() if config is None else config
    t0 = time.perf_counter()
    demos = list(demos)
    poses, dofs, rate = select_subtask(demos, cfg, source=source)
    raw = np.stack([poses[dofs[name].selected, :, j] for j, name in enumerate(DOF_NAMES)],
                   axis=1)                                                  # (n, 6)
    smoothed = {name: smooth_signal(raw[:, j], rate_hz=rate, rule=cfg.spline_rule,
                                    lam_s3=cfg.spline_lam_s3, cutoff_hz=cfg.spline_cutoff_hz,
                                    block_s=cfg.spline_block_s)
                for j, name in enumerate(DOF_NAMES)}
    pose = np.stack([smoothed[name].values for name in DOF_NAMES], axis=1)  # (n, 6)
    n = pose.shape[0]
    details: dict[str, Any] = {
        "selection": cfg.selection,
        "score": {k: v.score.tolist() for k, v in dofs.items()},
        "deviation": {k: v.deviation.tolist() for k, v in dofs.items()},
        "tied": {k: list(v.tied) for k, v in dofs.items()},
        "hmm_iterations": {k: v.hmm.n_iter for k, v in dofs.items()},
        "hmm_converged": {k: v.hmm.converged for k, v in dofs.items()},
        "hmm_messages": {k: list(v.hmm.log_messages) for k, v in dofs.items() if v.hmm.log_messages},
        "hmm_repaired_states": {k: list(v.hmm.repaired_states) for k, v in dofs.items()
                                if v.hmm.repaired_states},
        "smoothing": {k: {"rule": s.rule, "lam_s3": s.lam_s3, "effective_dof": s.effective_dof,
                          "block_samples": s.block_samples, "rms_deviation": s.rms_deviation,
                          "peak_acc_raw": s.peak_acc_raw, "peak_acc_smooth": s.peak_acc_smooth,
                          "acceleration_reduced": s.acceleration_reduced}
                      for k, s in smoothed.items()},
    }
    traj = NominalTrajectory(
        subtask=demos[0].subtask, rate_hz=rate, t_s=np.arange(n) / rate, pos_m=pose[:, :3],
        quat_wxyz=quat_from_euler_series(pose[:, 3:]),
        selected={k: v.selected for k, v in dofs.items()},
        log_likelihood={k: tuple(v.log_likelihood.tolist()) for k, v in dofs.items()},
        sources=tuple(d.source for d in demos), details=details)
    return SubtaskLearning(subtask=traj.subtask, rate_hz=rate, sources=traj.sources, poses=poses,
                           dofs=dofs, raw=raw, smoothed=smoothed, trajectory=traj,
                           seconds=time.perf_counter() - t0)


@dataclass(frozen=True, eq=False)
class SkillLearning:
    """One subject's learned skill and how it was learned.

    subject : str
    source : str
        The demonstrations file (or ``<memory>``).
    config : LearningConfig
    subtasks : dict subtask → SubtaskLearning, in SUBTASKS order
    demonstrations : dict subtask → the demonstrations learned from, in index order
    skill : NominalSkill
    """

    subject: str
    source: str
    config: LearningConfig
    subtasks: dict[str, SubtaskLearning]
    demonstrations: dict[str, tuple[Demonstration, ...]]
    skill: NominalSkill

    def report(self) -> dict[str, Any]:
        """JSON-ready: per subtask and DoF, the selected demonstration (0-based, in file
        order) and every demonstration's log-likelihood; and how smoothing went."""
        return {
            "subject": self.subject,
            "demonstrations": self.source,
            "selection": self.config.selection,
            "selected": {s: r.selected for s, r in self.subtasks.items()},
            "log_likelihood": {s: r.log_likelihood for s, r in self.subtasks.items()},
            "sources": {s: list(r.sources) for s, r in self.subtasks.items()},
            "smoothing": {s: r.trajectory.details["smoothing"] for s, r in self.subtasks.items()},
            "final_pose": {s: r.trajectory.final_pose.tolist() for s, r in self.subtasks.items()},
            "seconds": sum(r.seconds for r in self.subtasks.values()),
        }


def learn_skill(demos: str | Path | Sequence[Demonstration], config: LearningConfig | None = None,
                *, subtasks: Sequence[str] = SUBTASKS) -> SkillLearning:
    """Learn every subtask in ``subtasks`` from one subject's demonstrations.

    ``demos``: a demonstrations file (``assemblylearn.demos.storage``) or the records
    themselves. Raises LearningError if a subtask has no demonstrations.
    """
    cfg = LearningConfig() if config is None else config
    if isinstance(demos, (str, Path)):
        source = str(demos)
        records = read_demonstrations(demos)
    else:
        source = "<memory>"
        records = list(demos)
    if not records:
        raise LearningError(f"{source}: holds no demonstrations")
    subjects = sorted({d.subject for d in records})
    if len(subjects) != 1:
        raise LearningError(f"{source}: demonstrations of several subjects {subjects}; "
                            f"a skill is learned per subject")
    unknown = [s for s in subtasks if s not in SUBTASKS]
    if unknown:
        raise LearningError(f"unknown subtask(s) {unknown}; expected some of {SUBTASKS}")
    by_subtask: dict[str, list[Demonstration]] = {}
    for d in records:
        by_subtask.setdefault(d.subtask, []).append(d)
    missing = [s for s in subtasks if s not in by_subtask]
    if missing:
        held = ", ".join(f"{s} ×{len(v)}" for s, v in by_subtask.items())
        raise LearningError(f"{source}: no demonstrations of subtask(s) {missing} "
                            f"(the file holds {held})")
    learned = {s: learn_subtask(by_subtask[s], cfg, source=source) for s in SUBTASKS
               if s in subtasks}
    skill = NominalSkill(subject=subjects[0],
                         subtasks={s: r.trajectory for s, r in learned.items()},
                         provenance={"demonstrations": source, "learning": to_mapping(cfg)})
    return SkillLearning(subject=subjects[0], source=source, config=cfg, subtasks=learned,
                         demonstrations={s: tuple(by_subtask[s]) for s in learned}, skill=skill)
