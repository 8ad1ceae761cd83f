"""Importers: CSV and ROS 1 / ROS 2 bags, golden values and clear errors."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from assemblylearn.demos.importers import (
    OTEE_COLUMNS,
    franka_typestore,
    import_csv,
    import_rosbag,
    pose_from_o_t_ee,
)
from assemblylearn.errors import DemonstrationError
from assemblylearn.seam import rotations

FRANKA_TOPIC = "/franka_state_controller/franka_states"
MSG_DIR = Path(__file__).parents[2] / "src/assemblylearn/demos/msg"


def _golden_pose(t: float) -> tuple[np.ndarray, np.ndarray]:
    """Tool down, turned 30° + 5°·t about world z, moving 1 cm/s in x."""
    r = rotations.euler_to_matrix(math.pi, 0.0, math.radians(30 + 5 * t))
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = [0.5 + 0.01 * t, -0.1, 0.25]
    return m, rotations.matrix_to_quat_wxyz(r)


def test_o_t_ee_golden_values() -> None:
    m, quat = _golden_pose(0.0)
    pos, q = pose_from_o_t_ee(m.T.reshape(-1))  # franka_ros publishes column-major
    assert np.allclose(pos, [0.5, -0.1, 0.25])
    assert np.allclose(q, quat)
    # R = Rz(30°) Rx(π): w = 0, (x, y, z) = (cos 15°, sin 15°, 0)
    assert np.allclose(q, [0.0, math.cos(math.radians(15)), math.sin(math.radians(15)), 0.0])
    phi, theta, psi = rotations.quat_wxyz_to_euler(q)
    assert abs(abs(phi) - math.pi) < 1e-12 and abs(theta) < 1e-12
    assert psi == pytest.approx(math.radians(30))


def _write_csv(path: Path, rows: list[list[str]]) -> Path:
    path.write_text("\n".join(",".join(r) for r in rows) + "\n")
    return path


def _quat_rows(n: int = 50, rate: float = 500.0) -> list[list[str]]:
    rows = [["t", "x", "y", "z", "qw", "qx", "qy", "qz", "comment"]]
    for i in range(n):
        t = i / rate
        m, q = _golden_pose(t)
        rows.append([f"{t:.6f}", *(f"{v:.9f}" for v in m[:3, 3]), *(f"{v:.12f}" for v in q), "ok"])
    return rows


def test_csv_quaternion_columns_resampled_to_1khz(tmp_path: Path) -> None:
    d = import_csv(_write_csv(tmp_path / "a.csv", _quat_rows()), subject="07", subtask="insert")
    assert d.rate_hz == 1000.0 and np.allclose(np.diff(d.t), 1e-3)
    assert d.n_samples == 99  # 49 steps of 2 ms
    k = 50  # t = 0.05 s, between two source samples at 500 Hz
    m, q = _golden_pose(d.t[k])
    assert np.allclose(d.pos[k], m[:3, 3], atol=1e-9)
    assert abs(abs(np.dot(d.quat[k], q)) - 1) < 1e-9
    assert d.pose[k, 5] == pytest.approx(math.radians(30 + 5 * d.t[k]), abs=1e-9)


def test_csv_o_t_ee_columns(tmp_path: Path) -> None:
    rows = [list(OTEE_COLUMNS)]
    for i in range(20):
        m, _ = _golden_pose(i / 1000)
        rows.append([f"{i / 1000:.6f}", *(f"{v:.12f}" for v in m.T.reshape(-1))])
    d = import_csv(_write_csv(tmp_path / "b.csv", rows), subject="07", subtask="push")
    m, q = _golden_pose(0.0)
    assert np.allclose(d.pos[0], m[:3, 3]) and np.allclose(d.quat[0], q)


@pytest.mark.parametrize(("edit", "message"), [
    (lambda r: [row[:4] + row[5:] for row in r], r"missing columns \['qw'\]"),
    (lambda r: r[:3] + [r[3][:2] + ["abc"] + r[3][3:]] + r[4:],
     r"row 4, column 'y': not a number \('abc'\)"),
    (lambda r: r[:5] + [r[3]] + r[6:], r"non-monotonic time stamp at row 6"),
    (lambda r: r[:5] + [r[4]] + r[6:], r"duplicate time stamp at row 6"),
    (lambda r: r[:7] + [r[7][:3] + ["nan"] + r[7][4:]] + r[8:], r"row 8, column 'z': nan is not finite"),
    (lambda r: r[:2] + [r[2][:4] + ["0.9", "0.9", "0", "0", ""]] + r[3:],
     r"row 3, columns qw\.\.qz: not a unit quaternion"),
    (lambda r: [], r"empty file"),
])
def test_csv_bad_input_names_file_and_row(tmp_path: Path, edit, message: str) -> None:
    path = _write_csv(tmp_path / "bad.csv", edit(_quat_rows()))
    with pytest.raises(DemonstrationError, match=re.escape(str(path)) + ".*" + message):
        import_csv(path, subject="07", subtask="insert")


def _franka_state(ts, t: float, ros1: bool):
    fs = ts.types["franka_msgs/msg/FrankaState"]
    errors = ts.types["franka_msgs/msg/Errors"]
    header = ts.types["std_msgs/msg/Header"]
    stamp = ts.types["builtin_interfaces/msg/Time"](sec=int(t), nanosec=int(round((t % 1) * 1e9)))
    hdr = header(seq=0, stamp=stamp, frame_id="panda_link0") if ros1 else \
        header(stamp=stamp, frame_id="panda_link0")
    values: dict[str, object] = {"header": hdr, "robot_mode": 3}
    for line in (MSG_DIR / "FrankaState.msg").read_text().splitlines():
        arr = re.fullmatch(r"float64\[(\d+)\] (\w+)", line)
        scalar = re.fullmatch(r"float64 (\w+)", line)
        if arr:
            values[arr.group(2)] = np.zeros(int(arr.group(1)))
        elif scalar:
            values[scalar.group(1)] = 0.0
    no_errors = errors(*([False] * len(dataclasses.fields(errors))))
    values["current_errors"] = values["last_motion_errors"] = no_errors
    m, _ = _golden_pose(t)
    values["O_T_EE"] = m.T.reshape(-1).copy()
    return fs(**values)


def _pose_stamped(ts, t: float, ros1: bool):
    m, q = _golden_pose(t)
    header = ts.types["std_msgs/msg/Header"]
    stamp = ts.types["builtin_interfaces/msg/Time"](sec=int(t), nanosec=int(round((t % 1) * 1e9)))
    hdr = header(seq=0, stamp=stamp, frame_id="base") if ros1 else header(stamp=stamp, frame_id="base")
    point = ts.types["geometry_msgs/msg/Point"](x=m[0, 3], y=m[1, 3], z=m[2, 3])
    quat = ts.types["geometry_msgs/msg/Quaternion"](x=q[1], y=q[2], z=q[3], w=q[0])
    pose = ts.types["geometry_msgs/msg/Pose"](position=point, orientation=quat)
    return ts.types["geometry_msgs/msg/PoseStamped"](header=hdr, pose=pose)


def _write_bag(path: Path, ros1: bool, n: int = 30) -> Path:
    if ros1:
        from rosbags.rosbag1 import Writer

        ts = franka_typestore(get_typestore(Stores.ROS1_NOETIC))
        writer = Writer(path)
        serialize = ts.serialize_ros1
    else:
        from rosbags.rosbag2 import Writer

        ts = franka_typestore(get_typestore(Stores.ROS2_HUMBLE))
        writer = Writer(path, version=9)
        serialize = ts.serialize_cdr
    with writer:
        fc = writer.add_connection(FRANKA_TOPIC, "franka_msgs/msg/FrankaState", typestore=ts)
        pc = writer.add_connection("/tcp_pose", "geometry_msgs/msg/PoseStamped", typestore=ts)
        for i in range(n):
            t = 100.0 + i / 1000
            ns = int(round(t * 1e9))
            writer.write(fc, ns, serialize(_franka_state(ts, t, ros1),
                                           "franka_msgs/msg/FrankaState"))
            writer.write(pc, ns, serialize(_pose_stamped(ts, t, ros1),
                                           "geometry_msgs/msg/PoseStamped"))
    return path


@pytest.mark.parametrize("ros1", [True, False])
@pytest.mark.parametrize("topic", [FRANKA_TOPIC, "/tcp_pose"])
def test_bag_written_with_rosbags_imports_to_the_same_poses(tmp_path: Path, ros1: bool,
                                                             topic: str) -> None:
    bag = _write_bag(tmp_path / ("demo.bag" if ros1 else "demo_bag"), ros1)
    d = import_rosbag(bag, topic=topic, subject="07", subtask="insert")
    assert d.n_samples == 30 and d.t[0] == 0.0
    for k in (0, 17, 29):
        m, q = _golden_pose(100.0 + k / 1000)
        assert np.allclose(d.pos[k], m[:3, 3], atol=1e-9)
        assert abs(abs(np.dot(d.quat[k], q)) - 1) < 1e-9
    assert d.provenance.endswith(f"#{topic}")


def test_bag_without_the_topic_names_it(tmp_path: Path) -> None:
    bag = _write_bag(tmp_path / "demo.bag", ros1=True)
    with pytest.raises(DemonstrationError, match=r"demo\.bag: no topic '/nope' in the bag"):
        import_rosbag(bag, topic="/nope", subject="07", subtask="insert")
