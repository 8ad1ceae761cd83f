"""TrialRecord: everything one executed subtask produced, and its HDF5 storage."""

from __future__ import annotations

import enum
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from assemblylearn.errors import RecordError
from assemblylearn.storage import atomic_h5, open_h5

FloatArray = NDArray[np.float64]


class FailureKind(enum.StrEnum):
    """Who saw a trial fail, and how.

    The robot's own: ``SAFETY_STOP`` (a reflex: the estimated force, a saturated joint
    torque, libfranka's collision and limit reflexes), ``INSTABILITY`` (its joints jumped or
    ran beyond their speed limits), ``TIMEOUT``. Not the robot's: ``SIMULATION`` (the
    simulator's own trouble: MuJoCo's warnings, a non-finite state, a scene joint that
    jumped; a real arm would not have failed there) and ``GOAL`` (a verdict on the true
    state: the simulator's monitors, blocked, off the shaft, not meshed; on a real cell the
    operator's). The search's own verdicts, from
    what the robot measured (``skill.search``): ``SEARCH`` (the descent stopped where no
    shaft can be, or the spiral found no hole) and ``NOT_ENGAGED`` (the engagement probe
    moved freely).
    """

    SAFETY_STOP = "safety stop"
    INSTABILITY = "instability"
    TIMEOUT = "timeout"
    SIMULATION = "simulation"
    GOAL = "goal"
    SEARCH = "search"
    NOT_ENGAGED = "not engaged"

    @property
    def robot_sees(self) -> bool:
        return self in (FailureKind.SAFETY_STOP, FailureKind.INSTABILITY, FailureKind.TIMEOUT,
                        FailureKind.SEARCH, FailureKind.NOT_ENGAGED)

    @classmethod
    def of_legacy(cls, status: str, reason: str) -> FailureKind | None:
        """The kind of a failure recorded before kinds were (schema 1 and early schema 2
        records): the reason's leading words, a verdict on the true state if they name no
        kind, None on success."""
        if status == "success":
            return None
        head = reason.strip()
        return next((k for k in cls if head.startswith(k.value)), cls.GOAL)


TRIAL_RECORD_SCHEMA = 2  # 1: the simulator's truth as top-level fields (still read)
_ARRAYS = ("t", "x_pos", "x_quat", "xd_pos", "xd_quat", "f_hat", "tau", "q", "dq")
_TRUTH_ARRAYS = ("q_scene", "engagement_m", "axis_error_m", "phase_error_rad")


@dataclass(kw_only=True)
class SimTruth:
    """What only a simulator knows of a trial: for its monitors, the reports and videos.
    A cost never reads it; a real robot's records have none.

    q_scene: the other joints of the simulated world (shaft bearing, installed gear),
        shape (n, k) [rad], for replay and video.
    engagement_m, axis_error_m, phase_error_rad: the state monitors, shape (n,).
    final: the monitors' values at the end (seated, meshed, what the gear touches, ...),
        JSON-serialisable.
    """

    q_scene: FloatArray
    engagement_m: FloatArray
    axis_error_m: FloatArray
    phase_error_rad: FloatArray
    final: dict[str, Any] = field(default_factory=dict)


STOPPED_KEY = "stopped_s"  # a record's summary: when the plan's stop condition held [s]


@dataclass(frozen=True, kw_only=True)
class StopEvent:
    """The plan's stop condition (``SubtaskPlan.stop``) ended the subtask at ``t_s`` [s],
    from the subtask's start: a guarded move that met what it was looking for."""

    t_s: float


@dataclass(frozen=True, kw_only=True)
class FailureEvent:
    """A failed subtask: who saw it fail and how (``kind``), when [s], and why in words."""

    kind: FailureKind | None
    t_s: float | None
    reason: str


@dataclass(kw_only=True)
class TrialRecord:
    """One executed subtask, sampled at the control rate (n samples).

    t: shape (n,) [s] from the subtask's start.
    x_pos, xd_pos: measured and commanded TCP position, shape (n, 3) [m].
    x_quat, xd_quat: measured and commanded orientation, shape (n, 4) ``wxyz``.
    f_hat: sensorless wrench estimate K (x_d − x), shape (n, 6) [N, N·m].
    tau: commanded joint torques before saturation, shape (n, 7) [N·m].
    q, dq: joint positions and speeds, shape (n, 7) [rad, rad/s].
    status: ``success`` or ``failed``; reason: why it failed ("" on success).
    failure_time_s: when the failure was detected, or None.
    failure_kind: the failure's kind (``FailureKind``), None on success (and in records
        written before kinds were recorded: ``costs.robot_failure`` then reads the reason).
    summary: what the backend reports of its own run (a real arm: control rate, libfranka's
        command success rate, tracking error), JSON-serialisable.
    truth: the simulator's ground truth (``SimTruth``), None from a real robot.

    Everything but ``truth`` is what a robot measures of itself.
    """

    subtask: str
    t: FloatArray
    x_pos: FloatArray
    x_quat: FloatArray
    xd_pos: FloatArray
    xd_quat: FloatArray
    f_hat: FloatArray
    tau: FloatArray
    q: FloatArray
    dq: FloatArray
    status: str
    reason: str
    failure_time_s: float | None = None
    summary: dict[str, Any] = field(default_factory=dict)
    wall_time_s: float = 0.0
    truth: SimTruth | None = None
    failure_kind: FailureKind | None = None

    @property
    def succeeded(self) -> bool:
        return self.status == "success"

    @property
    def stop(self) -> StopEvent | None:
        """The stop condition's event, or None if the plan ran to its end."""
        t = self.summary.get(STOPPED_KEY) if isinstance(self.summary, dict) else None
        return None if t is None else StopEvent(t_s=float(t))

    @property
    def failure(self) -> FailureEvent | None:
        """The failure's event, or None on success."""
        if self.succeeded:
            return None
        return FailureEvent(kind=self.failure_kind, t_s=self.failure_time_s, reason=self.reason)

    @property
    def sim_time_s(self) -> float:
        return float(self.t[-1]) if self.t.size else 0.0


def save_trial_record(record: TrialRecord, path: str | Path) -> None:
    """Write ``record`` to HDF5 at ``path`` atomically (temporary file, then rename)."""
    path = Path(path)
    with atomic_h5(path) as f:
        f.attrs["schema"] = "assemblylearn.TrialRecord"
        f.attrs["schema_version"] = TRIAL_RECORD_SCHEMA
        f.attrs["subtask"] = record.subtask
        f.attrs["status"] = record.status
        f.attrs["reason"] = record.reason
        f.attrs["failure_time_s"] = (np.nan if record.failure_time_s is None
                                     else record.failure_time_s)
        f.attrs["summary_json"] = json.dumps(record.summary)
        f.attrs["failure_kind"] = "" if record.failure_kind is None else record.failure_kind.value
        f.attrs["wall_time_s"] = record.wall_time_s
        for name in _ARRAYS:
            f.create_dataset(name, data=np.asarray(getattr(record, name)),
                             compression="gzip", compression_opts=4, shuffle=True)
        if record.truth is not None:
            g = f.create_group("truth")
            g.attrs["final_json"] = json.dumps(record.truth.final)
            for name in _TRUTH_ARRAYS:
                g.create_dataset(name, data=np.asarray(getattr(record.truth, name)),
                                 compression="gzip", compression_opts=4, shuffle=True)


def load_trial_record(path: str | Path) -> TrialRecord:
    """Read a TrialRecord written by ``save_trial_record``; RecordError on anything else."""
    path = Path(path)
    f, version = open_h5(path, what="trial record", schema="assemblylearn.TrialRecord")
    with f:
        if version not in (1, TRIAL_RECORD_SCHEMA):
            raise RecordError(f"{path}: trial record schema_version {version!r}, "
                              f"this version reads 1 and {TRIAL_RECORD_SCHEMA}")
        missing = [n for n in _ARRAYS if n not in f]
        if missing:
            raise RecordError(f"{path}: trial record lacks datasets {missing}")
        arrays = {n: np.asarray(f[n][()]) for n in _ARRAYS}
        summary = json.loads(str(f.attrs["summary_json"]))
        truth = None
        if version == 1:  # the truth was top-level, its final values the summary
            if all(n in f for n in _TRUTH_ARRAYS):
                truth = SimTruth(**{n: np.asarray(f[n][()]) for n in _TRUTH_ARRAYS},
                                 final=summary)
                summary = {"backend": "sim"}
        elif "truth" in f:
            g = f["truth"]
            missing = [n for n in _TRUTH_ARRAYS if n not in g] + \
                ([] if "final_json" in g.attrs else ["final_json"])
            if missing:
                raise RecordError(f"{path}: the record's truth lacks {missing}")
            truth = SimTruth(**{n: np.asarray(g[n][()]) for n in _TRUTH_ARRAYS},
                             final=json.loads(str(g.attrs["final_json"])))
        ft = float(f.attrs["failure_time_s"])
        kind = str(f.attrs.get("failure_kind", ""))
        if kind and kind not in {k.value for k in FailureKind}:
            raise RecordError(f"{path}: failure_kind {kind!r}, expected one of "
                              f"{[k.value for k in FailureKind]}")
        status = str(f.attrs["status"])
        return TrialRecord(
            failure_kind=FailureKind(kind) if kind
            else FailureKind.of_legacy(status, str(f.attrs["reason"])),
            subtask=str(f.attrs["subtask"]), status=status,
            reason=str(f.attrs["reason"]), failure_time_s=None if np.isnan(ft) else ft,
            summary=summary, wall_time_s=float(f.attrs["wall_time_s"]), truth=truth, **arrays,
        )
