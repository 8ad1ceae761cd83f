"""Bring your own recordings: CSV files and ROS 1 / ROS 2 bags → ``Demonstration``.

CSV: a header row, then one sample per row, with either the columns
``t,x,y,z,qw,qx,qy,qz`` (time [s], position [m], unit quaternion) or ``t`` and the 16
values of the column-major 4×4 end-effector pose ``O_T_EE_0 … O_T_EE_15`` as franka_ros
publishes it (``O_T_EE[12:15]`` is the position). Extra columns are ignored.

Bags: read with the ``rosbags`` package (ROS 1 ``.bag``, ROS 2 folders, ``.db3`` or
``.mcap``). Topics of type ``franka_msgs/FrankaState`` (field ``O_T_EE``) or
``geometry_msgs/PoseStamped``; the header stamp is the sample time. FrankaState's
definition is taken from the bag when it carries one, otherwise from franka_ros's
(shipped in ``demos/msg``).

Samples are resampled onto a uniform grid at ``rate_hz`` (linear in position, slerp in
orientation; SciPy), starting at t = 0.
"""

from __future__ import annotations

import csv
import io
import math
import struct
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from assemblylearn.demos.record import QUAT_NORM_TOL, RATE_RANGE_HZ, Demonstration
from assemblylearn.errors import DemonstrationError
from assemblylearn.seam import rotations

FloatArray = NDArray[np.float64]
QUAT_COLUMNS = ("t", "x", "y", "z", "qw", "qx", "qy", "qz")
OTEE_COLUMNS = ("t", *(f"O_T_EE_{i}" for i in range(16)))
ROTATION_TOL = 1e-3


def check_rate(rate_hz: float, option: str = "--rate-hz") -> float:
    """A resampling rate in ``RATE_RANGE_HZ`` [Hz]."""
    lo, hi = RATE_RANGE_HZ
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and lo <= rate_hz <= hi):
        raise DemonstrationError(f"{option} must be a rate between {lo:g} Hz and {hi:g} Hz, "
                                 f"got {rate_hz!r}")
    return float(rate_hz)


def check_units(t: FloatArray, where: str) -> None:
    """Refuse time stamps whose unit cannot be seconds (positions: ``Demonstration`` checks
    the arm's reach)."""
    steps = np.diff(t)
    rate = 1.0 / float(np.median(steps)) if steps.size else math.nan
    lo, hi = RATE_RANGE_HZ
    if not lo <= rate <= hi:
        hint = ("time stamps look like milliseconds" if 1e-3 * lo <= rate < lo
                else "time stamps look like microseconds or nanoseconds" if rate > hi
                else "the recording is far too slow for a demonstration")
        raise DemonstrationError(f"{where}: the time stamps imply {rate:.4g} Hz, outside "
                                 f"{lo:g}-{hi:g} Hz: {hint}; time must be in seconds")


def _read_text(path: Path) -> str:
    """A text file's contents: UTF-8 (with or without a byte-order mark) or UTF-16 with
    its byte-order mark, as spreadsheet programs export CSV."""
    if path.is_dir():
        raise DemonstrationError(f"{path}: is a directory, expected a CSV file")
    raw = path.read_bytes()
    try:
        if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
            return raw.decode("utf-16")
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DemonstrationError(f"{path}: not a text file in UTF-8 or UTF-16 (byte "
                                 f"{exc.start}: {raw[exc.start:exc.start + 1]!r})") from None
FRANKA_STATE = "franka_msgs/msg/FrankaState"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"


def pose_from_o_t_ee(o_t_ee: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Column-major 4×4 pose(s), shape (..., 16) → position (..., 3) [m], quaternion (..., 4)."""
    m = np.asarray(o_t_ee, dtype=float)
    mat = m.reshape(*m.shape[:-1], 4, 4).swapaxes(-1, -2)  # column-major → row-major
    return mat[..., :3, 3].copy(), rotations.matrix_to_quat_wxyz(mat[..., :3, :3])


def _rotation_errors(o_t_ee: FloatArray) -> NDArray[np.int_]:
    mat = o_t_ee.reshape(-1, 4, 4).swapaxes(-1, -2)[:, :3, :3]
    ortho = np.abs(np.einsum("nij,nkj->nik", mat, mat) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(mat)
    bottom = np.abs(o_t_ee.reshape(-1, 16)[:, [3, 7, 11, 15]] - [0, 0, 0, 1]).max(axis=1)
    return np.nonzero((ortho > ROTATION_TOL) | (np.abs(det - 1) > ROTATION_TOL)
                      | (bottom > ROTATION_TOL))[0]


def resample(t: FloatArray, pos: FloatArray, quat: FloatArray, rate_hz: float
             ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Uniform samples at ``rate_hz`` over [t0, t_end], times shifted to start at 0."""
    t = np.asarray(t, dtype=float) - float(t[0])
    n = int(math.floor(t[-1] * rate_hz + 1e-6)) + 1
    grid = np.minimum(np.arange(n) / rate_hz, t[-1])  # float round-off at the last sample
    pos_u = np.stack([np.interp(grid, t, pos[:, k]) for k in range(3)], axis=1)
    xyzw = np.asarray(quat)[:, [1, 2, 3, 0]]
    rot = Slerp(t, Rotation.from_quat(xyzw))(grid)
    q = rot.as_quat()[:, [3, 0, 1, 2]]
    q[q[:, 0] < 0] *= -1
    return grid, pos_u, q


def _check_times(t: FloatArray, where: str, row_of: Any) -> None:
    steps = np.diff(t)
    bad = np.nonzero(steps <= 0)[0]
    if bad.size:
        i = int(bad[0]) + 1
        kind = "duplicate" if steps[bad[0]] == 0 else "non-monotonic"
        raise DemonstrationError(f"{where}: {kind} time stamp at {row_of(i)} "
                                 f"({float(t[i]):g} s after {float(t[i - 1]):g} s)")


def import_csv(path: str | Path, *, subject: str, subtask: str, rate_hz: float = 1000.0,
               layout: dict[str, float] | None = None) -> Demonstration:
    """A ``Demonstration`` from a CSV file (see the module docstring for the columns)."""
    path = Path(path)
    if not path.exists():
        raise DemonstrationError(f"{path}: no such file")
    check_rate(rate_hz)
    rows = list(csv.reader(io.StringIO(_read_text(path), newline="")))
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise DemonstrationError(f"{path}: empty file, expected a header row and samples")
    header = [c.strip() for c in rows[0]]
    columns: tuple[str, ...]
    if all(c in header for c in QUAT_COLUMNS):
        columns = QUAT_COLUMNS
    elif all(c in header for c in OTEE_COLUMNS):
        columns = OTEE_COLUMNS
    else:
        missing_q = [c for c in QUAT_COLUMNS if c not in header]
        missing_t = [c for c in OTEE_COLUMNS if c not in header]
        missing = missing_q if len(missing_q) <= len(missing_t) else missing_t
        hint = ""
        if len(header) == 1 and any(d in header[0] for d in ";\t|"):
            hint = (f" (the header is one column {header[0][:40]!r}: the file seems to be "
                    "separated by another character than ','; this reader takes commas)")
        raise DemonstrationError(
            f"{path}: missing columns {missing}; expected {','.join(QUAT_COLUMNS)} or t and "
            f"O_T_EE_0 … O_T_EE_15 (column-major 4×4){hint}")
    idx = [header.index(c) for c in columns]
    if len(rows) < 3:
        raise DemonstrationError(f"{path}: needs at least 2 samples, got {len(rows) - 1}")
    data = np.empty((len(rows) - 1, len(columns)))
    for r, row in enumerate(rows[1:], start=2):
        for k, (c, j) in enumerate(zip(columns, idx, strict=True)):
            cell = row[j].strip() if j < len(row) else ""
            try:
                v = float(cell)
            except ValueError:
                raise DemonstrationError(f"{path}: row {r}, column '{c}': not a number "
                                         f"({cell!r})") from None
            if not math.isfinite(v):
                raise DemonstrationError(f"{path}: row {r}, column '{c}': {cell} is not finite")
            data[r - 2, k] = v
    def row_of(i: int) -> str:
        return f"row {i + 2}"

    t = data[:, 0]
    _check_times(t, str(path), row_of)
    check_units(t, str(path))
    if columns == QUAT_COLUMNS:
        pos, quat = data[:, 1:4], data[:, 4:8]
        norms = np.linalg.norm(quat, axis=1)
        bad = np.nonzero(np.abs(norms - 1) > QUAT_NORM_TOL * 1e3)[0]  # CSV: 1e-3 of rounding
        if bad.size:
            raise DemonstrationError(f"{path}: row {int(bad[0]) + 2}, columns qw..qz: not a "
                                     f"unit quaternion (norm {norms[bad[0]]:.6f})")
        quat = quat / norms[:, None]
    else:
        bad = _rotation_errors(data[:, 1:])
        if bad.size:
            raise DemonstrationError(f"{path}: row {int(bad[0]) + 2}, columns O_T_EE_*: not a "
                                     f"rigid transform (rotation not orthonormal or last row "
                                     f"not 0 0 0 1)")
        pos, quat = pose_from_o_t_ee(data[:, 1:])
    tu, pu, qu = resample(t, pos, quat, rate_hz)
    return Demonstration(subject=subject, subtask=subtask, t=tu, pos=pu, quat=qu,
                         rate_hz=rate_hz, layout=layout or {}, provenance=f"csv:{path.name}",
                         metadata={"source_samples": int(t.size),
                                   "source_rate_hz": float((t.size - 1) / (t[-1] - t[0]))},
                         source=str(path))


def _franka_definitions() -> dict[str, Any]:
    from rosbags.typesys import get_types_from_msg

    root = resources.files("assemblylearn") / "demos" / "msg"
    types: dict[str, Any] = {}
    types.update(get_types_from_msg((root / "Errors.msg").read_text(), "franka_msgs/msg/Errors"))
    types.update(get_types_from_msg((root / "FrankaState.msg").read_text(), FRANKA_STATE))
    return types


def franka_typestore(store: Any) -> Any:
    """A rosbags typestore that also knows franka_ros's FrankaState (for writers and tests)."""
    store.register(_franka_definitions())
    return store


def import_rosbag(path: str | Path, *, topic: str, subject: str, subtask: str,
                  rate_hz: float = 1000.0, layout: dict[str, float] | None = None
                  ) -> Demonstration:
    """A ``Demonstration`` from one topic of a ROS 1 or ROS 2 bag."""
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    if not path.exists():
        raise DemonstrationError(f"{path}: no such bag")
    check_rate(rate_hz)
    if path.is_dir() and not (path / "metadata.yaml").exists():
        raise DemonstrationError(f"{path}: not a ROS 2 bag folder (it has no metadata.yaml)")
    stamps: list[int] = []  # nanoseconds: exact, subtracted before going to float
    poses: list[FloatArray] = []
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            conns = [c for c in reader.connections if c.topic == topic]
            if not conns:
                topics = sorted({c.topic for c in reader.connections})
                raise DemonstrationError(f"{path}: no topic {topic!r} in the bag; it has {topics}")
            msgtype = conns[0].msgtype
            if msgtype not in (FRANKA_STATE, POSE_STAMPED):
                raise DemonstrationError(f"{path}: topic {topic!r} is {msgtype}; expected "
                                         f"{FRANKA_STATE} or {POSE_STAMPED}")
            if msgtype == FRANKA_STATE and not any(getattr(c, "msgdef", None) and
                                                   getattr(c.msgdef, "data", "") for c in conns):
                reader.typestore.register(_franka_definitions())
            for conn, bag_ns, raw in reader.messages(connections=conns):
                msg: Any = reader.deserialize(raw, conn.msgtype)
                stamp = msg.header.stamp
                t_ns = stamp.sec * 1_000_000_000 + stamp.nanosec \
                    if (stamp.sec or stamp.nanosec) else bag_ns
                if msgtype == FRANKA_STATE:
                    m = np.asarray(msg.O_T_EE, dtype=np.float64)
                    if _rotation_errors(m).size:
                        raise DemonstrationError(f"{path}: topic {topic!r}, message "
                                                 f"{len(stamps)}: O_T_EE is not a rigid transform")
                    p, q = pose_from_o_t_ee(m)
                    poses.append(np.concatenate([p, q]))
                else:
                    pp, oo = msg.pose.position, msg.pose.orientation
                    poses.append(np.array([pp.x, pp.y, pp.z, oo.w, oo.x, oo.y, oo.z]))
                stamps.append(t_ns)
    except (AnyReaderError, UnicodeDecodeError, ValueError, KeyError, struct.error) as exc:
        # rosbags reports a damaged or foreign file in several ways
        raise DemonstrationError(f"{path}: not a readable ROS 1 or ROS 2 bag "
                                 f"({type(exc).__name__}: {exc})") from exc
    if len(stamps) < 2:
        raise DemonstrationError(f"{path}: topic {topic!r} has {len(stamps)} message(s), "
                                 f"need at least 2")
    ns = np.asarray(stamps, dtype=np.int64)
    t = (ns - ns[0]).astype(np.float64) * 1e-9
    arr = np.asarray(poses)
    bad = np.nonzero(~np.isfinite(arr).all(axis=1))[0]
    if bad.size:
        raise DemonstrationError(f"{path}: topic {topic!r}, message {int(bad[0])}: NaN or inf")
    norms = np.linalg.norm(arr[:, 3:], axis=1)
    bad = np.nonzero(np.abs(norms - 1) > 1e-3)[0]
    if bad.size:
        raise DemonstrationError(f"{path}: topic {topic!r}, message {int(bad[0])}: "
                                 f"pose.orientation is not a unit quaternion "
                                 f"(norm {norms[bad[0]]:.6f})")
    _check_times(t, f"{path}: topic {topic!r}", lambda i: f"message {i}")
    check_units(t, f"{path}: topic {topic!r}")
    tu, pu, qu = resample(t, arr[:, :3], arr[:, 3:] / norms[:, None], rate_hz)
    return Demonstration(subject=subject, subtask=subtask, t=tu, pos=pu, quat=qu,
                         rate_hz=rate_hz, layout=layout or {},
                         provenance=f"rosbag:{path.name}#{topic}",
                         metadata={"source_samples": int(t.size), "msgtype": msgtype},
                         source=str(path))
