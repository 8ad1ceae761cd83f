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

from assemblylearn.franka.backend import FrankaBackend, RobotConnectionError
from assemblylearn.optimization.costs import insertion_cost
from assemblylearn.seam.plan import SubtaskPlan
from assemblylearn.seam.trajectory import min_jerk
from assemblylearn.workers import stop_process

FRANKY_SIM = Path(sys.executable).with_name("franky-sim")


def _stop(proc: subprocess.Popen[str]) -> None:
    """Stop a server by its PID: SIGTERM, then SIGKILL after 10 s."""
    stop_process(proc)


def _loopback() -> str:
    """A fresh 127.a.b.c address: no clash with another server on this machine."""
    return f"127.{secrets.randbelow(250) + 1}.{secrets.randbelow(250) + 1}.{secrets.randbelow(250) + 1}"


def _start(args: list[str], log: Path) -> subprocess.Popen[str]:
    """A server started with ``args``, its output into ``log`` (a pipe nobody reads could
    fill and stall it), once it says clients may connect; killed if it does not in 120 s."""
    out = log.open("w")
    proc = subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT, text=True)
    out.close()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if "Connect to the server" in log.read_text():
            return proc
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    _stop(proc)
    pytest.fail("the protocol simulator did not start: " + log.read_text())


@pytest.fixture(scope="module")
def robot_ip(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A franky-sim server on 127.a.b.c (a fresh loopback address: no clash with another
    server), ready when it says so; stopped by its PID afterwards."""
    ip = _loopback()
    proc = _start([str(FRANKY_SIM), "-s", "mujoco", "--hostname", ip],
                  tmp_path_factory.mktemp("franky") / "server.log")
    try:
        yield ip
    finally:
        _stop(proc)


def test_robot_check_connects_reads_and_holds(robot_ip: str) -> None:
    res = subprocess.run([sys.executable, "-m", "assemblylearn.cli.app", "robot", "check",
                          "--robot-ip", robot_ip, "--descent-mm", "20", "--json"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["connected"] and out["robot"] == robot_ip and out["reflex"] is None
    assert len(out["tcp_pose"]["position_m"]) == 3
    assert out["tracking_error_mm"] < 5.0
    assert out["control_rate_hz"] > 200  # 1 kHz asked; a loaded 2-core machine gives less
    # the free descent: franky-sim's arm lags its setpoint (joint friction the model lacks)
    assert 0.0 < out["free_descent_press_n"] < 20.0
    assert out["suggested_contact_force_n"] >= max(3.0, 2 * out["free_descent_press_n"])
    robot = FrankaBackend(robot_ip)  # and it came back up to where it started
    assert np.linalg.norm(robot.tcp_pose()[0] - out["tcp_pose"]["position_m"]) < 0.003


def _no_mujoco(*args: str, stdin: str = "", timeout: float = 300) -> subprocess.CompletedProcess[str]:
    """``assemblylearn ARGS`` in a process where MuJoCo cannot be imported."""
    return subprocess.run([sys.executable, "-m", "tests.support.no_mujoco", *args],
                          capture_output=True, text=True, input=stdin, timeout=timeout,
                          cwd=Path(__file__).resolve().parents[2])


def test_the_real_arm_path_runs_with_mujoco_unimportable(tmp_path: Path) -> None:
    """``robot check`` and ``execute --backend franka`` on a robot's computer, where MuJoCo
    is not installed: nothing on the arm's path imports it (the protocol simulator serving
    the arm is another process, a server of its own: the execution moves its arm)."""
    blocked = _no_mujoco("sim", "trial", "--json")
    assert blocked.returncode != 0 and "mujoco is not importable here" in blocked.stderr
    robot_ip = _loopback()
    server = _start([str(FRANKY_SIM), "-s", "mujoco", "--hostname", robot_ip],
                    tmp_path / "server.log")
    try:
        _arm_path_without_mujoco(robot_ip, tmp_path)
    finally:
        _stop(server)


def _arm_path_without_mujoco(robot_ip: str, tmp_path: Path) -> None:
    from assemblylearn.evaluation.rundir import RunDir
    from assemblylearn.scenario.loader import load_scenario
    from assemblylearn.sim.scripted import scripted_plans
    from assemblylearn.sim.simulator import Simulator
    from assemblylearn.skill.nominal import nominal_from_plans, save_nominal_skill

    res = _no_mujoco("robot", "check", "--robot-ip", robot_ip, "--scenario", "paper", "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["connected"]
    # a run directory made where MuJoCo is (the skill), executed where it is not
    paper = load_scenario("paper")
    rd = RunDir(tmp_path / "run")
    rd.write_info({"scenario": "paper", "seed": 0, "search": False}, scenario=paper)
    save_nominal_skill(nominal_from_plans(scripted_plans(
        Simulator(paper.sim_config(), paper.layout.nominal()), paper.trial)), rd.skill("00"))
    res = _no_mujoco("execute", str(rd.root), "--subject", "00", "--skill", "nominal",
                     "--backend", "franka", "--robot-ip", robot_ip, "--reps", "1", "--json",
                     stdin="\ny\n")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["successes"] == 1 and out["reps"] == 1, out
    assert "is the gear on the shaft" in res.stderr


def test_a_free_space_approach_tracks_its_setpoint_and_returns(robot_ip: str) -> None:
    from assemblylearn.franka.kernel import franka_tick

    robot = FrankaBackend(robot_ip)
    compiled = len(franka_tick.signatures)  # the backend compiled its tick when it connected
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
        assert rec.truth is None
        assert np.isfinite(insertion_cost(rec).value)
        robot.move_to_joints(robot.q_posture, 2.0)
        assert np.linalg.norm(robot.tcp_pose()[0] - p0) < 0.003
    assert len(franka_tick.signatures) == compiled  # nothing compiled inside a motion


def test_a_setpoint_the_arm_cannot_follow_trips_the_force_reflex(robot_ip: str) -> None:
    robot = FrankaBackend(robot_ip)
    p0, q0 = robot.tcp_pose()
    n = 1500
    far = np.tile(p0 + np.array([0.0, 0.0, -0.05]), (n, 1))  # a 5 cm step: 125 N at 2500 N/m
    from assemblylearn.seam.trajectory import SetpointTrajectory

    sp = SetpointTrajectory.from_samples(far, np.tile(q0, (n, 1)), 0.001)
    rec = robot.run_subtask(SubtaskPlan(subtask="push", setpoint=sp, goal="reach",
                                        stiffness=robot.control.stiffness()))
    assert rec.status == "failed" and rec.reason.startswith("safety stop")
    assert rec.failure_time_s is not None and rec.failure_time_s < 0.05
    robot.move_to_joints(robot.q_posture, 2.0)


def test_a_scenarios_force_reflex_is_the_arms(robot_ip: str, tmp_path: Path) -> None:
    """[monitors] safety_force_n set in a scenario stops the arm, not only the simulator: a
    5 mm setpoint step (12.5 N at 2500 N/m) trips a 6 N reflex and not the default 40 N."""
    from assemblylearn.franka.cells import franka_backend
    from assemblylearn.scenario.loader import load_scenario
    from assemblylearn.seam.trajectory import SetpointTrajectory

    low = tmp_path / "low.toml"
    low.write_text('base = "paper-fr3"\n[monitors]\nsafety_force_n = 6.0\n')
    for scenario, trips in ((load_scenario(low), True), (load_scenario("paper-fr3"), False)):
        robot = franka_backend(robot_ip, scenario)
        assert robot.cfg.safety_force_n == scenario.monitors.safety_force_n
        p0, q0 = robot.tcp_pose()
        n = 1500
        sp = SetpointTrajectory.from_samples(np.tile(p0 + np.array([0.0, 0.0, 0.005]), (n, 1)),
                                             np.tile(q0, (n, 1)), 0.001)
        rec = robot.run_subtask(SubtaskPlan(subtask="approach", setpoint=sp, goal="reach",
                                            stiffness=robot.control.stiffness()))
        assert (rec.status == "failed" and rec.reason.startswith("safety stop")) == trips, rec.reason
        robot.move_to_joints(robot.q_posture, 2.0)
        del robot  # the arm takes one client at a time: this one lets go before the next


SILENCED_MOTION = """
import sys, time
import numpy as np
from assemblylearn.franka.backend import FrankaBackend, RobotConnectionError
from assemblylearn.workers import stop_process
from assemblylearn.seam.plan import SubtaskPlan
from assemblylearn.seam.trajectory import min_jerk

robot = FrankaBackend(sys.argv[1])
p0, q0 = robot.tcp_pose()
sp = min_jerk(pos0=p0, quat0=q0, pos1=p0, quat1=q0, duration_s=1.0, dt_s=0.001, hold_s=9.0)
print("moving", flush=True)
t0 = time.monotonic()
try:
    robot.run_subtask(SubtaskPlan(subtask="approach", setpoint=sp, goal="reach",
                                  stiffness=robot.control.stiffness()))
except RobotConnectionError as exc:
    print(f"lost after {time.monotonic() - t0:.2f} s: {exc}", flush=True)
    sys.exit(3)
print("finished", flush=True)
"""


def test_an_arm_that_falls_silent_mid_motion_ends_the_motion(tmp_path: Path) -> None:
    """The motion's watchdog: a server that stops answering in the middle of a 10 s motion
    (SIGSTOP) ends it within libfranka's receive timeout with a RobotConnectionError, not a
    hang. A server of its own, so that the stopped one harms no other test."""
    ip = _loopback()
    server = _start([str(FRANKY_SIM), "-s", "mujoco", "--hostname", ip], tmp_path / "server.log")
    client = subprocess.Popen([sys.executable, "-c", SILENCED_MOTION, ip], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    try:
        assert client.stdout is not None
        assert client.stdout.readline().strip() == "moving", client.stderr.read()
        time.sleep(1.0)
        os.kill(server.pid, signal.SIGSTOP)
        t0 = time.monotonic()
        out, err = client.communicate(timeout=60)
        assert client.returncode == 3, (out, err)
        assert "lost after" in out and time.monotonic() - t0 < 5.0
    finally:
        if client.poll() is None:
            client.kill()
            client.wait()
        os.kill(server.pid, signal.SIGCONT)
        _stop(server)


def test_an_address_without_a_robot_is_a_clear_error() -> None:
    with pytest.raises(RobotConnectionError, match=r"robot at 127\.0\.0\.2: nothing accepts "
                                                   r"a connection on libfranka's port 1337"):
        FrankaBackend("127.0.0.2")


def test_a_peer_that_accepts_and_never_answers_ends_within_the_timeout() -> None:
    """A listener on libfranka's port that accepts and then says nothing (libfranka alone
    waits minutes there, deaf to Ctrl-C): robot check ends within its --timeout + 2 s with
    one line, and Ctrl-C ends it at once."""
    import socket

    ip = _loopback()
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    server.bind((ip, 1337))
    server.listen(8)  # the kernel accepts; nobody ever reads or writes
    try:
        t0 = time.monotonic()
        res = subprocess.run([sys.executable, "-m", "assemblylearn.cli.app", "robot", "check",
                              "--robot-ip", ip, "--timeout", "3"],
                             capture_output=True, text=True, timeout=60)
        took = time.monotonic() - t0
        assert res.returncode == 2 and "Traceback" not in res.stderr
        lines = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
        assert len(lines) == 1 and "does not answer libfranka's handshake within 3 s" in lines[0]
        assert took < 3 + 2 + 4  # the deadline + 2 s, and the interpreter's own start
        # SIGINT as a terminal's Ctrl-C delivers it, even where this test runs with it
        # ignored (a background job inherits SIG_IGN, and Python then keeps it)
        proc = subprocess.Popen([sys.executable, "-m", "assemblylearn.cli.app", "robot", "check",
                                 "--robot-ip", ip, "--timeout", "60"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        try:
            # connected, waiting for the handshake: its child (libfranka, deaf to Ctrl-C) runs
            children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
            deadline = time.monotonic() + 30
            while not children.read_text().split():
                assert proc.poll() is None and time.monotonic() < deadline
                time.sleep(0.05)
            time.sleep(1.0)
            proc.send_signal(signal.SIGINT)
            t0 = time.monotonic()
            _, err = proc.communicate(timeout=30)
            assert time.monotonic() - t0 < 2.0 and proc.returncode == 130
            assert "Traceback" not in err and err.strip().splitlines()[-1].startswith("interrupted")
        finally:
            if proc.poll() is None:  # nothing of it outlives the test
                proc.kill()
                proc.communicate()
    finally:
        server.close()


GUIDED_SERVER = """
import sys, time
from pathlib import Path
import mujoco
from franky_sim import SimulationServer
from franky_sim.mujoco_simulator import MujocoSimulator

ip, marker = sys.argv[1], Path(sys.argv[2])
with MujocoSimulator() as sim:
    sim.add_robot()
    with SimulationServer(sim, hostname_candidates=[ip]) as server:
        hand = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, "robot0_hand")
        print("Connect to the server", flush=True)
        pushed_at = None
        while True:
            server.run_once()
            if pushed_at is None and marker.exists():
                pushed_at = time.monotonic()
                sim.data.xfrc_applied[hand, :3] = [0.0, 8.0, 0.0]  # a hand pushes sideways
            elif pushed_at is not None and time.monotonic() - pushed_at > 1.0:
                sim.data.xfrc_applied[hand, :3] = 0.0  # and lets go
"""


def test_teaching_records_where_a_hand_guides_the_arm(tmp_path: Path) -> None:
    """A protocol simulator whose world pushes the arm's hand as a person would (8 N
    sideways for a second, once the recording has begun); the recording must follow."""
    from assemblylearn.demos.storage import append_demonstrations, read_demonstrations
    from assemblylearn.franka.teach import record_demonstration

    script, marker = tmp_path / "guided.py", tmp_path / "push-now"
    script.write_text(GUIDED_SERVER)
    ip = _loopback()
    with subprocess.Popen([sys.executable, str(script), ip, str(marker)], stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True) as proc:
        try:
            assert proc.stdout is not None
            assert "Connect to the server" in proc.stdout.readline()
            robot = FrankaBackend(ip)
            start = robot.tcp_pose()[0]

            def progress(t: float) -> None:
                if t > 0.3:
                    marker.touch()

            demo = record_demonstration(robot, subject="03", subtask="approach", seconds=2.5,
                                        progress=progress)
        finally:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
            if proc.stdout is not None:
                proc.stdout.close()
    assert demo.rate_hz == 1000.0 and abs(demo.duration_s - 2.5) < 0.01
    moved = demo.pos[-1] - start
    assert moved[1] > 0.01, moved  # it followed the push in +y
    assert abs(moved[2]) < 0.02, moved  # and did not fall: the arm compensates its gravity
    out = tmp_path / "subject-03.h5"
    assert append_demonstrations(out, [demo]) == 1
    assert read_demonstrations(out)[0].provenance == f"franka:{ip}"


def test_demos_record_appends_a_demonstration(robot_ip: str, tmp_path: Path) -> None:
    """Two recordings into RUN/demos/subject-03.h5: both kept, and RUN is a run directory
    of the scenario given, which learn, optimize and execute take."""
    out = tmp_path / "cell" / "demos" / "subject-03.h5"
    args = [sys.executable, "-m", "assemblylearn.cli.app", "demos", "record", "--robot-ip",
            robot_ip, "--subject", "03", "--subtask", "insert", "--seconds", "0.5",
            "--countdown", "0", "--out", str(out), "--json"]
    for n in (1, 2):
        res = subprocess.run(args, capture_output=True, text=True, timeout=120)
        assert res.returncode == 0, res.stderr
        got = json.loads(res.stdout)
        assert got["n_demonstrations"] == n and got["rate_hz"] == 1000.0
        assert abs(got["n_samples"] - 500) <= 2  # 0.5 s at 1 kHz
    info = json.loads((tmp_path / "cell" / "run.json").read_text())
    assert info["scenario"] == "paper" and info["search"] is False and info["seed"] == 0


@pytest.mark.slow
def test_a_skill_executes_on_the_arm_with_its_operator(robot_ip: str) -> None:
    """The execution's real-robot path: the operator re-places the parts, the arm moves to
    the skill's start, runs approach → insertion → push, and the operator judges."""
    from assemblylearn.evaluation.execute import execute_skill
    from assemblylearn.franka.cells import FrankaCell
    from assemblylearn.scenario.loader import load_scenario
    from assemblylearn.sim.scripted import scripted_plans
    from assemblylearn.sim.simulator import Simulator
    from assemblylearn.skill.nominal import nominal_from_plans
    from assemblylearn.skill.skill import Skill

    paper = load_scenario("paper")
    skill = Skill(nominal=nominal_from_plans(scripted_plans(
        Simulator(paper.sim_config(), paper.layout.nominal()), paper.trial)))
    asked: list[str] = []
    answers = iter(["", "maybe", "y", "", "n"])

    def operator(question: str) -> str:
        asked.append(question)
        return next(answers)

    cell = FrankaCell(FrankaBackend(robot_ip, control=paper.control), ask=operator, move_s=3.0)
    res = execute_skill(paper, skill, seed=0, subject=0, reps=2, cell=cell)
    assert [r.success for r in res.repetitions] == [True, False]
    assert res.repetitions[1].reason == "push: the operator saw it not assembled"
    assert res.repetitions[1].failure == "push: goal"  # a verdict on the true state
    assert "re-place the parts" in asked[0] and "[y/n]" in asked[1] and asked[2] == asked[1]
    assert res.repetitions[0].layout == {}  # a real cell does not know where the parts are


def test_the_protocol_simulators_world_holds_the_gear_and_the_gearbox() -> None:
    """franky-sim's world with this project's cell in it: the gear and its TCP inside the
    hand, the gearbox at the layout, the same solids as the Simulator's scene, and the
    cell's truth reading the gear where the arm holds it."""
    import mujoco
    from franky_sim.mujoco_simulator import MujocoSimulator

    from assemblylearn.scenario.loader import load_scenario
    from assemblylearn.sim.franky_cell import HAND, TCP_SITE, add_cell, cell_truth, replace_parts
    from assemblylearn.sim.simulator import Simulator

    sc = load_scenario("paper-fr3")
    layout = sc.layout.nominal()
    ours = Simulator(sc.sim_config(), layout).model
    with MujocoSimulator() as sim:
        sim.add_robot()
        add_cell(sim, sc, layout)
        sim.start()
        m, d = sim.model, sim.data
        hand = m.body(HAND).id
        assert m.body_parentid[m.body("gear").id] == hand
        assert m.site_bodyid[m.site(TCP_SITE).id] == hand
        for name in ("gearbox", "shaft", "installed_gear", "gear_teeth", "installed_teeth"):
            b = m.body(name).id
            assert (np.count_nonzero(m.geom_bodyid == b)
                    == np.count_nonzero(ours.geom_bodyid == ours.body(name).id)), name
        np.testing.assert_allclose(d.xpos[m.body("gearbox").id], [layout.x_m, layout.y_m,
                                                                  sc.scene.housing.height_m])
        gear_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in
                      (m.body("gear").id, m.body("gear_teeth").id) and m.geom_contype[g]]
        robot_geoms = [g for g in range(m.ngeom) if m.geom_contype[g] and
                       m.body_rootid[m.geom_bodyid[g]] == m.body_rootid[hand]
                       and g not in gear_geoms]
        shaft_tip = m.geom("shaft_tip").id
        # the gear meets the shaft; the arm's own geoms meet neither gear nor gearbox
        assert all(m.geom_contype[g] & m.geom_conaffinity[shaft_tip] for g in gear_geoms)
        for g in robot_geoms:
            assert not (m.geom_contype[g] & m.geom_conaffinity[shaft_tip]
                        or m.geom_contype[shaft_tip] & m.geom_conaffinity[g])
            assert all(not (m.geom_contype[g] & m.geom_conaffinity[h]
                            or m.geom_contype[h] & m.geom_conaffinity[g]) for h in gear_geoms)
        mujoco.mj_forward(m, d)
        seen = cell_truth(sc, layout, m).read(m, d)
        assert not seen["seated"] and seen["engagement_m"] < -0.05  # held high above it
        # the operator re-places the parts: the shaft back at 0 on its bearing, the
        # installed gear at the asked tooth phase, both at rest
        bearing, hinge = m.joint("bearing"), m.joint("installed_hinge")
        d.qpos[bearing.qposadr[0]], d.qpos[hinge.qposadr[0]] = 0.08, -0.2
        d.qvel[bearing.dofadr[0]] = d.qvel[hinge.dofadr[0]] = 0.5
        replace_parts(m, d, layout, tooth_phase_rad=0.03)
        assert d.qpos[bearing.qposadr[0]] == 0.0 and d.qvel[bearing.dofadr[0]] == 0.0
        assert d.qpos[hinge.qposadr[0]] == pytest.approx(0.03 - layout.tooth_phase_rad)
        assert d.qvel[hinge.dofadr[0]] == 0.0


def test_the_protocol_simulators_world_holds_a_tasks_parts(tmp_path: Path) -> None:
    """A task of meshes on an FR3 in franky-sim's world: the held part (body ``gear``)
    inside the hand, the fixed part at the layout with the Simulator's collision geometry,
    and the cell's truth judging it by the task's monitors (no partner: nothing to mesh)."""
    import mujoco
    from franky_sim.mujoco_simulator import MujocoSimulator

    from assemblylearn.scenario.loader import load_scenario
    from assemblylearn.sim.franky_cell import HAND, add_cell, cell_truth
    from assemblylearn.sim.simulator import Simulator

    sc = load_scenario(_fr3_task(tmp_path))
    layout = sc.layout.nominal()
    ours = Simulator(sc.sim_config(), layout)
    with MujocoSimulator() as sim:
        sim.add_robot()
        add_cell(sim, sc, layout)
        sim.start()
        m, d = sim.model, sim.data
        assert m.body_parentid[m.body("gear").id] == m.body(HAND).id
        for name in ("gear", "fixed"):
            assert (np.count_nonzero(m.geom_bodyid == m.body(name).id)
                    == np.count_nonzero(ours.model.geom_bodyid == ours.model.body(name).id) > 0)

        def meet(g: int, h: int) -> bool:
            return bool(m.geom_contype[g] & m.geom_conaffinity[h]
                        or m.geom_contype[h] & m.geom_conaffinity[g])

        held, fixed = ([g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body(name).id]
                       for name in ("gear", "fixed"))
        robot = [g for g in range(m.ngeom) if m.geom_contype[g] and g not in held
                 and m.body_rootid[m.geom_bodyid[g]] == m.body_rootid[m.body(HAND).id]]
        # the held part meets the fixed part; the arm's own geoms meet neither
        assert robot and all(meet(g, h) for g in held for h in fixed)
        assert not any(meet(g, h) for g in robot for h in held + fixed)
        mujoco.mj_forward(m, d)
        truth = cell_truth(sc, layout, m)
        seen = truth.read(m, d)
    assert truth.installed_qadr is None and truth.geometry == ours.geometry
    assert not seen["seated"] and seen["engagement_m"] < -0.05  # held high above it


def _fr3_task(folder: Path) -> Path:
    """The packaged round peg on an FR3: a task file of one base and one robot."""
    path = folder / "round-peg-fr3.toml"
    path.write_text('base = "round-peg"\nname = "round-peg-fr3"\nrobot = "fr3"\n')
    return path


@pytest.mark.slow
def test_a_task_of_meshes_assembles_through_libfranka_on_a_simulated_cell(tmp_path: Path
                                                                          ) -> None:
    """The real-robot path takes a task of meshes: `sim serve --scenario TASK.toml` serves
    its parts, FrankaBackend sets the held part's mass properties from its mesh as the
    payload, and FrankaCell asks the operator the task's question."""
    from assemblylearn.evaluation.execute import execute_skill
    from assemblylearn.franka.cells import (
        FrankaCell,
        assembled_question,
        franka_backend,
        held_load,
    )
    from assemblylearn.scenario.loader import load_scenario
    from assemblylearn.sim.scripted import scripted_plans
    from assemblylearn.sim.simulator import Simulator
    from assemblylearn.skill.nominal import nominal_from_plans
    from assemblylearn.skill.skill import Skill

    task = _fr3_task(tmp_path)
    sc = load_scenario(task)
    skill = Skill(nominal=nominal_from_plans(scripted_plans(Simulator(sc.sim_config(),
                                                           sc.layout.nominal()), sc.trial)))
    truth, ip = tmp_path / "truth.json", _loopback()
    asked: list[str] = []

    def operator(question: str) -> str:
        if "[y/n]" not in question:
            return ""
        asked.append(question)
        time.sleep(0.3)  # the truth file is rewritten every 0.1 s
        return "y" if json.loads(truth.read_text())["seated"] else "n"

    proc = _start([sys.executable, "-m", "assemblylearn.cli.app", "sim", "serve", "--hostname",
                   ip, "--scenario", str(task), "--truth", str(truth)],
                  truth.with_name("server.log"))
    try:
        robot = franka_backend(ip, sc)
        state = robot.robot.read_once()
        load = held_load(sc)
        assert state.m_load == pytest.approx(load.mass_kg, rel=1e-6)
        np.testing.assert_allclose(state.F_x_Cload, load.com_m, atol=1e-9)
        res = execute_skill(sc, skill, seed=0, subject=0, reps=1, out_dir=tmp_path / "recs",
                            cell=FrankaCell(robot, ask=operator, move_s=3.0,
                                            assembled=assembled_question(sc)))
    finally:
        _stop(proc)
    assert res.repetitions[0].success, (res.repetitions[0].reason, asked)
    assert asked == ["is the held part in the fixed part to its full depth? [y/n]"]


def _serve_cell(ip: str, truth: Path) -> subprocess.Popen[str]:
    return _start([sys.executable, "-m", "assemblylearn.cli.app", "sim", "serve", "--hostname",
                   ip, "--scenario", "paper-fr3", "--truth", str(truth),
                   "--replace", str(truth.with_name("replace.json"))],
                  truth.with_name("server.log"))


@pytest.mark.slow
def test_the_nominal_skill_assembles_through_libfranka_on_a_simulated_cell(tmp_path: Path
                                                                           ) -> None:
    """The whole real-robot path on a cell that assembles: `sim serve` (franky-sim with the
    gear in its hand and the gearbox in its world), FrankaBackend set up for the scenario's
    gear (payload, end effector) through pylibfranka, FrankaCell with an operator whose eyes
    are the cell's truth file. The robot's records hold no simulator truth."""
    from assemblylearn.evaluation.execute import execute_skill
    from assemblylearn.franka.cells import FrankaCell, franka_backend
    from assemblylearn.scenario.loader import load_scenario
    from assemblylearn.seam.record import load_trial_record
    from assemblylearn.sim.franky_cell import request_replace
    from assemblylearn.sim.scripted import scripted_plans
    from assemblylearn.sim.simulator import Simulator
    from assemblylearn.skill.nominal import nominal_from_plans
    from assemblylearn.skill.skill import Skill

    sc = load_scenario("paper-fr3")
    skill = Skill(nominal=nominal_from_plans(scripted_plans(Simulator(sc.sim_config(),
                                                           sc.layout.nominal()), sc.trial)))
    truth, ip = tmp_path / "truth.json", _loopback()
    seen: list[dict] = []

    def operator(question: str) -> str:
        if "re-place the parts" in question:  # through the served cell's request file
            request_replace(truth.with_name("replace.json"), 0.01)
            return ""
        if "[y/n]" not in question:
            return ""
        time.sleep(0.3)  # the truth file is rewritten every 0.1 s
        seen.append(json.loads(truth.read_text()))
        return "y" if seen[-1]["seated"] and seen[-1]["meshed"] else "n"

    proc = _serve_cell(ip, truth)
    try:
        robot = franka_backend(ip, sc)
        # the end effector is the gear's bottom face: libfranka's O_T_EE and the cell agree
        held = json.loads(truth.read_text())
        assert abs(held["height_above_seat_m"]
                   - (robot.tcp_pose()[0][2] - (sc.scene.housing.height_m
                                                + sc.scene.seat_z_m))) < 1e-3
        res = execute_skill(sc, skill, seed=0, subject=0, reps=1, out_dir=tmp_path / "recs",
                            cell=FrankaCell(robot, ask=operator, move_s=3.0))
    finally:
        _stop(proc)
    assert res.repetitions[0].success, (res.repetitions[0].reason, seen)
    assert seen[-1]["replaced"] == 1
    assert seen[-1]["seated"] and seen[-1]["meshed"] and seen[-1]["axis_error_m"] < 1e-3
    for sub in ("approach", "insert", "push"):
        rec = load_trial_record(tmp_path / "recs" / f"rep-00-{sub}.h5")
        assert rec.status == "success" and rec.truth is None, (sub, rec.reason)
        assert rec.summary["control_rate_hz"] > 200
        assert rec.summary["control_command_success_rate"] > 0.9
    assert insertion_cost(load_trial_record(tmp_path / "recs" / "rep-00-insert.h5")).value < 0


@pytest.mark.slow
def test_an_optimization_runs_its_trials_on_the_arm_in_a_simulated_cell(tmp_path: Path) -> None:
    """The chained optimization on the real-robot path, against the served cell: each trial
    on the arm through pylibfranka, the arm lifting the gear straight off the shaft and
    moving back to the subtask's start in between (a tiny budget). The costs come from the
    robot's records alone. With a simulated twin's skill as the prior (``--prior-from``),
    the first served-cell trial is the twin's insertion, and the nominal insertion, the
    second, seats."""
    import dataclasses

    from assemblylearn.evaluation.optimize_skill import optimize_subject
    from assemblylearn.franka.cells import FrankaTrialCell, franka_backend
    from assemblylearn.optimization.config import OptimizationConfig
    from assemblylearn.optimization.store import TrialStore
    from assemblylearn.scenario.loader import load_scenario
    from assemblylearn.sim.scripted import scripted_plans
    from assemblylearn.sim.simulator import Simulator
    from assemblylearn.skill.nominal import nominal_from_plans
    from assemblylearn.skill.skill import SubtaskParameters

    sc = load_scenario("paper-fr3")
    nominal = nominal_from_plans(scripted_plans(Simulator(sc.sim_config(), sc.layout.nominal()), sc.trial))
    base = OptimizationConfig(optimizer="random", seed=0)
    cfg = dataclasses.replace(base.with_budgets(2, 2, 3),
                              push=dataclasses.replace(base.push, budget=3, confirm_candidates=1,
                                                       confirm_runs=1))
    # what the twin's optimization returned: within the capture radius of the nominal
    twin = {"insert": SubtaskParameters(dx_m=0.0005, dy_m=-0.0004, dpsi_rad=0.002)}
    truth, ip = tmp_path / "truth.json", _loopback()
    proc = _serve_cell(ip, truth)
    try:
        res = optimize_subject(sc, nominal, seed=0, subject=0, cfg=cfg,
                               directory=tmp_path / "opt",
                               cell=FrankaTrialCell(franka_backend(ip, sc), move_s=2.0),
                               twin=twin)
        after = json.loads(truth.read_text())
    finally:
        _stop(proc)
    assert res.layout == {}  # the real cell does not know where its parts are
    assert [len(res.stages[s].values) for s in ("stage1", "stage2")] == [2, 2]
    assert res.trials >= 4 and "insert" in res.parameters
    xf = nominal["insert"].final_pose
    first, second = (t.params for t in TrialStore.load(tmp_path / "opt" / "stage1").trials)
    assert first == pytest.approx({"x_m": xf[0] + 0.0005, "y_m": xf[1] - 0.0004,
                                   "psi_rad": xf[5] + 0.002})
    assert second == pytest.approx({"x_m": xf[0], "y_m": xf[1], "psi_rad": xf[5]})
    s1 = res.stages["stage1"]
    assert not s1.penalized[1] and all(np.isfinite(s1.values)), (s1.values, s1.statuses)
    assert after["engagement_m"] > 0.0  # the last trial left the gear on the shaft
