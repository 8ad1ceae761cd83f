"""The real-robot code path, driven against ``franky-sim``: a server that speaks
libfranka's network protocol from MuJoCo. The client is Franka's own ``pylibfranka``; the
server runs as a subprocess on a loopback address of its own and is stopped by its PID."""

from __future__ import annotations

import json
import os
import secrets
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pylibfranka", reason="the [franka] extra")  # installed by .ci/run

from assemblylearn.optimization.costs import insertion_cost
from assemblylearn.robot.franka import FrankaBackend, RobotConnectionError
from assemblylearn.skill.plan import SubtaskPlan
from assemblylearn.skill.trajectory import min_jerk

FRANKY_SIM = Path(sys.executable).with_name("franky-sim")


@pytest.fixture(scope="module")
def robot_ip() -> Iterator[str]:
    """A franky-sim server on 127.a.b.c (a fresh loopback address: no clash with another
    server), ready when it says so; killed by its PID afterwards."""
    ip = f"127.{secrets.randbelow(250) + 1}.{secrets.randbelow(250) + 1}.{secrets.randbelow(250) + 1}"
    proc = subprocess.Popen([str(FRANKY_SIM), "-s", "mujoco", "--hostname", ip],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert proc.stdout is not None
        deadline = time.monotonic() + 60
        lines = []
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            lines.append(line)
            if "Connect to the server" in line:
                break
            if proc.poll() is not None:
                pytest.fail("franky-sim exited: " + "".join(lines))
        else:
            pytest.fail("franky-sim did not start: " + "".join(lines))
        yield ip
    finally:
        os.kill(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()


def test_robot_check_connects_reads_and_holds(robot_ip: str) -> None:
    res = subprocess.run([sys.executable, "-m", "assemblylearn.cli.app", "robot", "check",
                          "--robot-ip", robot_ip, "--json"], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["connected"] and out["robot"] == robot_ip and out["reflex"] is None
    assert len(out["tcp_pose"]["position_m"]) == 3
    assert out["tracking_error_mm"] < 5.0
    assert out["control_rate_hz"] > 200  # 1 kHz asked; a loaded 2-core machine gives less


def test_a_free_space_approach_tracks_its_setpoint_and_returns(robot_ip: str) -> None:
    robot = FrankaBackend(robot_ip)
    p0, q0 = robot.tcp_pose()
    sp = min_jerk(pos0=p0, quat0=q0, pos1=p0 + np.array([0.0, 0.03, -0.05]), quat1=q0,
                  duration_s=2.0, dt_s=0.001, hold_s=0.5)
    for law in ("shaped", "franka"):
        rec = robot.run_subtask(SubtaskPlan(subtask="approach", setpoint=sp, goal="reach",
                                            stiffness=robot.control.stiffness(), law=law))
        assert rec.status == "success", rec.reason
        assert rec.summary["tracking_error_mm"] < 8.0
        assert np.linalg.norm(rec.x_pos[-1] - sp.pos[-1]) < 0.005
        # the record holds only what the robot measured: no simulator truth, and the
        # costs score it from that alone
        assert np.all(np.isnan(rec.engagement_m)) and rec.q_scene.shape[1] == 0
        assert np.isfinite(insertion_cost(rec).value)
        robot.move_to_joints(robot.q_posture, 2.0)
        assert np.linalg.norm(robot.tcp_pose()[0] - p0) < 0.003


def test_a_setpoint_the_arm_cannot_follow_trips_the_force_reflex(robot_ip: str) -> None:
    robot = FrankaBackend(robot_ip)
    p0, q0 = robot.tcp_pose()
    n = 1500
    far = np.tile(p0 + np.array([0.0, 0.0, -0.05]), (n, 1))  # a 5 cm step: 125 N at 2500 N/m
    from assemblylearn.skill.trajectory import SetpointTrajectory

    sp = SetpointTrajectory.from_samples(far, np.tile(q0, (n, 1)), 0.001)
    rec = robot.run_subtask(SubtaskPlan(subtask="push", setpoint=sp, goal="reach",
                                        stiffness=robot.control.stiffness()))
    assert rec.status == "failed" and rec.reason.startswith("safety stop")
    assert rec.failure_time_s is not None and rec.failure_time_s < 0.05
    robot.move_to_joints(robot.q_posture, 2.0)


def test_an_address_without_a_robot_is_a_clear_error() -> None:
    with pytest.raises(RobotConnectionError, match=r"robot at 127\.0\.0\.2"):
        FrankaBackend("127.0.0.2")
