"""``NominalSkill``: one subject's learned setpoints per subtask, and their HDF5 storage.

A nominal trajectory is what the robot executes before any optimization: the smoothed
setpoint x_d(t) of a subtask, sampled at the control rate, and its final pose x_f, around
which the optimization's ranges are centred. It also carries the learning report (which
demonstration each DoF came from, every demonstration's log-likelihood, and whatever else
the learner chose to record, as JSON), but not how to learn: this package does not know.

File layout (``skill-ID.h5``): root attributes ``schema = "assemblylearn.NominalSkill"``,
``schema_version``, ``subject``, ``provenance_json``; one group per subtask under
``nominal/`` with datasets ``t_s``, ``pos_m``, ``quat_wxyz`` and attributes ``rate_hz``,
``selected_json``, ``log_likelihood_json``, ``sources_json``, ``details_json``. Writing goes
to a temporary file beside the target, renamed over it only once complete.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from assemblylearn.errors import RecordError
from assemblylearn.seam import rotations
from assemblylearn.seam.plan import DOF_NAMES, SUBTASKS, SubtaskPlan
from assemblylearn.seam.trajectory import SetpointTrajectory
from assemblylearn.storage import atomic_h5, open_h5

FloatArray = NDArray[np.float64]

SCHEMA = "assemblylearn.NominalSkill"
SCHEMA_VERSION = 1
_QUAT_NORM_TOL = 1e-6


@dataclass(frozen=True, kw_only=True, eq=False)
class NominalTrajectory:
    """One subtask's nominal setpoint and its learning report.

    subtask : ``approach``, ``insert`` or ``push``.
    rate_hz : float
        Sample rate [Hz]; ``t_s = k / rate_hz``.
    t_s : array, shape (n,) [s]
    pos_m : array, shape (n, 3) [m]
    quat_wxyz : array, shape (n, 4), unit quaternions ``wxyz``
    selected : dict DoF name (x, y, z, phi, theta, psi) → index of the demonstration it
        came from (0-based, in the demonstrations' order).
    log_likelihood : dict DoF name → every demonstration's log-likelihood [nats].
    sources : where the demonstrations came from, in index order.
    details : anything else about the learning, JSON-serialisable.
    """

    subtask: str
    rate_hz: float
    t_s: FloatArray
    pos_m: FloatArray
    quat_wxyz: FloatArray
    selected: dict[str, int]
    log_likelihood: dict[str, tuple[float, ...]]
    sources: tuple[str, ...] = ()
    details: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = f"nominal trajectory of {self.subtask!r}"
        if self.subtask not in SUBTASKS:
            raise ValueError(f"{where}: subtask must be one of {SUBTASKS}")
        t = np.asarray(self.t_s, dtype=np.float64)
        pos = np.asarray(self.pos_m, dtype=np.float64)
        quat = np.asarray(self.quat_wxyz, dtype=np.float64)
        n = t.shape[0] if t.ndim == 1 else -1
        if n < 2:
            raise ValueError(f"{where}: t_s must have shape (n >= 2,), got {t.shape}")
        if pos.shape != (n, 3) or quat.shape != (n, 4):
            raise ValueError(f"{where}: pos_m and quat_wxyz must have shapes ({n}, 3) and "
                             f"({n}, 4), got {pos.shape} and {quat.shape}")
        for name, arr in (("t_s", t), ("pos_m", pos), ("quat_wxyz", quat)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{where}: {name} contains NaN or inf")
        if np.max(np.abs(np.linalg.norm(quat, axis=1) - 1.0)) > _QUAT_NORM_TOL:
            raise ValueError(f"{where}: quat_wxyz are not unit quaternions")
        if not (self.rate_hz > 0 and np.isfinite(self.rate_hz)):
            raise ValueError(f"{where}: rate_hz must be > 0, got {self.rate_hz}")
        if set(self.selected) != set(DOF_NAMES) or set(self.log_likelihood) != set(DOF_NAMES):
            raise ValueError(f"{where}: selected and log_likelihood need the DoFs {DOF_NAMES}")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "pos_m", pos)
        object.__setattr__(self, "quat_wxyz", quat)

    @property
    def n_samples(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def final_pos_m(self) -> FloatArray:
        """x_f's position, shape (3,) [m]."""
        return self.pos_m[-1].copy()

    @property
    def final_quat_wxyz(self) -> FloatArray:
        """x_f's orientation, shape (4,) ``wxyz``."""
        return self.quat_wxyz[-1].copy()

    @property
    def final_pose(self) -> FloatArray:
        """x_f as (x, y, z, φ, θ, ψ), shape (6,) [m, rad]: extrinsic x-y-z angles, unwrapped
        along the trajectory (so on the same branch as its samples, φ near +π tool down)."""
        return rotations.pose6_from_pos_quat(self.pos_m, self.quat_wxyz, unwrap=True)[-1]

    def setpoint(self) -> SetpointTrajectory:
        """The setpoint at the control rate, with derivatives, for a backend."""
        return SetpointTrajectory.from_samples(self.pos_m, self.quat_wxyz, self.dt_s)


@dataclass(frozen=True, kw_only=True, eq=False)
class NominalSkill:
    """One subject's nominal skill: a ``NominalTrajectory`` per subtask (in SUBTASKS order).

    provenance: where it came from (demonstrations file, learning settings), JSON-serialisable.
    """

    subject: str
    subtasks: Mapping[str, NominalTrajectory]
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.subtasks:
            raise ValueError(f"nominal skill of subject {self.subject!r} has no subtask")
        for name, traj in self.subtasks.items():
            if name != traj.subtask:
                raise ValueError(f"subtask key {name!r} holds the trajectory of {traj.subtask!r}")
        ordered = {s: self.subtasks[s] for s in SUBTASKS if s in self.subtasks}
        object.__setattr__(self, "subtasks", ordered)

    def __getitem__(self, subtask: str) -> NominalTrajectory:
        try:
            return self.subtasks[subtask]
        except KeyError:
            raise KeyError(f"nominal skill of subject {self.subject!r} has no subtask "
                           f"{subtask!r} (it has {list(self.subtasks)})") from None

    def final_pose(self, subtask: str) -> FloatArray:
        """x_f of ``subtask``, shape (6,) [m, rad]."""
        return self[subtask].final_pose


def save_nominal_skill(skill: NominalSkill, path: str | Path) -> None:
    """Write ``skill`` to ``path`` atomically (a temporary file beside it, then a rename)."""
    path = Path(path)
    with atomic_h5(path) as f:
        f.attrs["schema"] = SCHEMA
        f.attrs["schema_version"] = SCHEMA_VERSION
        f.attrs["subject"] = skill.subject
        f.attrs["provenance_json"] = json.dumps(skill.provenance, sort_keys=True)
        root = f.create_group("nominal")
        for name, traj in skill.subtasks.items():
            g = root.create_group(name)
            for key, arr in (("t_s", traj.t_s), ("pos_m", traj.pos_m),
                             ("quat_wxyz", traj.quat_wxyz)):
                g.create_dataset(key, data=arr, compression="gzip", compression_opts=4,
                                 shuffle=True)
            g.attrs["rate_hz"] = traj.rate_hz
            g.attrs["selected_json"] = json.dumps(traj.selected)
            g.attrs["log_likelihood_json"] = json.dumps(
                {k: list(v) for k, v in traj.log_likelihood.items()})
            g.attrs["sources_json"] = json.dumps(list(traj.sources))
            g.attrs["details_json"] = json.dumps(traj.details, sort_keys=True)


def load_nominal_skill(path: str | Path) -> NominalSkill:
    """Read a skill written by ``save_nominal_skill``; RecordError for anything else."""
    path = Path(path)
    f, found = open_h5(path, what="nominal skill", schema=SCHEMA)
    with f:
        if isinstance(found, bool) or found != SCHEMA_VERSION:
            raise RecordError(f"{path}: nominal skill schema_version {found!r}, this version "
                              f"reads {SCHEMA_VERSION}")
        if "nominal" not in f or not len(f["nominal"]):
            raise RecordError(f"{path}: nominal skill holds no subtask (group 'nominal')")
        subtasks = {}
        for name, g in f["nominal"].items():
            try:
                subtasks[name] = NominalTrajectory(
                    subtask=name, rate_hz=float(g.attrs["rate_hz"]), t_s=g["t_s"][()],
                    pos_m=g["pos_m"][()], quat_wxyz=g["quat_wxyz"][()],
                    selected={k: int(v) for k, v in json.loads(str(g.attrs["selected_json"])).items()},
                    log_likelihood={k: tuple(float(x) for x in v) for k, v in
                                    json.loads(str(g.attrs["log_likelihood_json"])).items()},
                    sources=tuple(json.loads(str(g.attrs["sources_json"]))),
                    details=json.loads(str(g.attrs["details_json"])))
            except KeyError as exc:
                raise RecordError(f"{path}:/nominal/{name}: missing field {exc}") from exc
            except ValueError as exc:
                raise RecordError(f"{path}:/nominal/{name}: {exc}") from exc
        try:
            return NominalSkill(subject=str(f.attrs["subject"]), subtasks=subtasks,
                                provenance=json.loads(str(f.attrs.get("provenance_json", "{}"))))
        except (KeyError, ValueError) as exc:
            raise RecordError(f"{path}: {exc}") from exc


def nominal_from_plans(plans: Sequence[SubtaskPlan], *, subject: str = "scripted") -> NominalSkill:
    """Subtask plans (a scripted robot program's, say) as a nominal skill, with no
    demonstrations and no learning: a reference skill for tests and benchmarks of what runs
    on top of a nominal skill."""
    trajs = {}
    for p in plans:
        sp = p.setpoint
        trajs[p.subtask] = NominalTrajectory(
            subtask=p.subtask, rate_hz=1 / sp.dt_s,
            t_s=np.arange(sp.n_samples, dtype=np.float64) * sp.dt_s,
            pos_m=sp.pos, quat_wxyz=sp.quat, selected=dict.fromkeys(DOF_NAMES, 0),
            log_likelihood={d: (0.0,) for d in DOF_NAMES}, details={"source": "scripted"})
    return NominalSkill(subject=subject, subtasks=trajs)
