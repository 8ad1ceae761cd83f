"""``Demonstration``: one recorded kinesthetic demonstration of one subtask.

Pose conventions are those of ``assemblylearn.seam.rotations``: positions [m] in the
robot base frame, quaternions ``wxyz``, Euler angles (φ, θ, ψ) extrinsic x-y-z
(``R = Rz(ψ) Ry(θ) Rx(φ)``), unwrapped along time.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from assemblylearn.errors import DemonstrationError
from assemblylearn.seam import rotations
from assemblylearn.seam.plan import SUBTASKS

FloatArray = NDArray[np.float64]

QUAT_NORM_TOL = 1e-6


# what a recording of a Panda's end effector can be: rates a controller or logger runs
# at, and positions in the base frame (the arm reaches 0.855 m; 2 m allows for a base
# frame placed away from the arm). Outside these the units are wrong.
RATE_RANGE_HZ = (10.0, 10_000.0)
REACH_M = 2.0


@dataclass(frozen=True, kw_only=True, eq=False)
class Demonstration:
    """A demonstration: the robot's measured TCP pose over the subtask's recording time.

    subject: who taught it. subtask: ``approach``, ``insert`` or ``push``.
    t: sample times, shape (n,) [s], strictly increasing, starting at 0.
    pos: TCP positions, shape (n, 3) [m]; quat: orientations, shape (n, 4) ``wxyz``.
    rate_hz: the (uniform) sample rate [Hz].
    layout: where the gearbox stood while teaching (x_m, y_m, psi_rad, ...), or {}.
    provenance: ``simulated-teacher``, ``csv:FILE`` or ``rosbag:FILE#TOPIC``.
    metadata: anything else, JSON-serialisable. A synthetic demonstration's ground truth
        (whether and how it was flawed) sits under ``metadata["ground_truth"]``, which
        the learner never reads.
    """

    subject: str
    subtask: str
    t: FloatArray
    pos: FloatArray
    quat: FloatArray
    rate_hz: float
    layout: dict[str, float] = field(default_factory=dict)
    provenance: str = ""
    metadata: dict[str, Any] = field(default_factory=dict)
    source: str = "<memory>"  # where it was read from, for error messages (not stored)

    def __post_init__(self) -> None:
        where = f"{self.source}: demonstration of subject {self.subject!r}, {self.subtask!r}"
        if not (isinstance(self.subject, str) and self.subject.strip()
                and self.subject.isprintable() and "/" not in self.subject):
            # new IDs are digits (the command line checks); files with other names still read
            raise DemonstrationError(f"{where}: the subject must be a printable ID like 00")
        if self.subtask not in SUBTASKS:
            raise DemonstrationError(f"{where}: subtask must be one of {SUBTASKS}")
        t = np.asarray(self.t, dtype=np.float64)
        pos = np.asarray(self.pos, dtype=np.float64)
        quat = np.asarray(self.quat, dtype=np.float64)
        n = t.shape[0] if t.ndim == 1 else -1
        if n < 2:
            raise DemonstrationError(f"{where}: field 't' must hold >= 2 samples, shape (n,)")
        if pos.shape != (n, 3):
            raise DemonstrationError(f"{where}: field 'pos' must have shape ({n}, 3), "
                                     f"got {pos.shape}")
        if quat.shape != (n, 4):
            raise DemonstrationError(f"{where}: field 'quat' must have shape ({n}, 4), "
                                     f"got {quat.shape}")
        for name, arr in (("t", t), ("pos", pos), ("quat", quat)):
            bad = np.nonzero(~np.isfinite(arr.reshape(n, -1)).all(axis=1))[0]
            if bad.size:
                raise DemonstrationError(f"{where}: field '{name}' has NaN or inf at sample "
                                         f"{int(bad[0])}")
        steps = np.diff(t)
        bad = np.nonzero(steps <= 0)[0]
        if bad.size:
            raise DemonstrationError(
                f"{where}: field 't' must increase strictly; sample {int(bad[0]) + 1} "
                f"({float(t[bad[0] + 1]):g} s) does not come after {float(t[bad[0]]):g} s")
        norms = np.linalg.norm(quat, axis=1)
        bad = np.nonzero(np.abs(norms - 1.0) > QUAT_NORM_TOL)[0]
        if bad.size:
            raise DemonstrationError(f"{where}: field 'quat' is not a unit quaternion at sample "
                                     f"{int(bad[0])} (norm {norms[bad[0]]:.6f})")
        if not (RATE_RANGE_HZ[0] <= self.rate_hz <= RATE_RANGE_HZ[1]):
            raise DemonstrationError(f"{where}: field 'rate_hz' must lie in {RATE_RANGE_HZ[0]:g}-"
                                     f"{RATE_RANGE_HZ[1]:g} Hz, got {self.rate_hz}")
        reach = float(np.max(np.abs(pos)))  # per coordinate: a norm of 1e300 overflows
        if reach > REACH_M:
            hint = ("positions look like millimetres" if reach < 1e3 * REACH_M
                    else "positions are far beyond any arm")
            raise DemonstrationError(f"{where}: field 'pos' has a coordinate of {reach:.4g} m, beyond "
                                     f"the arm's reach ({REACH_M:g} m allowed): {hint}; positions "
                                     "must be in metres")
        if abs(float(np.median(steps)) * self.rate_hz - 1.0) > 1e-3:
            raise DemonstrationError(f"{where}: field 'rate_hz' = {self.rate_hz} does not match "
                                     f"the time stamps' median step {np.median(steps):.6g} s")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "pos", pos)
        object.__setattr__(self, "quat", quat)

    @property
    def n_samples(self) -> int:
        return int(self.t.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])

    @cached_property
    def pose(self) -> FloatArray:
        """(x, y, z, φ, θ, ψ) per sample, shape (n, 6) [m, rad], angles unwrapped."""
        return rotations.pose6_from_pos_quat(self.pos, self.quat, unwrap=True)

    def same_data(self, other: Demonstration) -> bool:
        """True if both hold exactly the same samples, fields and metadata."""
        return (self.subject == other.subject and self.subtask == other.subtask
                and self.rate_hz == other.rate_hz and self.layout == other.layout
                and self.provenance == other.provenance and self.metadata == other.metadata
                and np.array_equal(self.t, other.t) and np.array_equal(self.pos, other.pos)
                and np.array_equal(self.quat, other.quat))


def subject_number(subject: str) -> int:
    """The number that seeds a subject's layouts and trials: an ID of digits is its value
    (``07`` → 7, as the campaign numbers its subjects); any other ID (``alice``) a number
    from its SHA-256, above every campaign's, the same on every machine."""
    if subject.isascii() and subject.isdigit():
        return int(subject)
    return 1_000_000 + int.from_bytes(hashlib.sha256(subject.encode()).digest()[:4], "big")
