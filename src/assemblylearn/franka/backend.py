"""A real Franka arm (FR3, or a Panda on a libfranka it accepts) through Franka's own
Python bindings, ``pylibfranka``, behind the same seam as the simulator:
``run_subtask(plan) -> TrialRecord``.

Per control tick (1 kHz, libfranka's torque interface) the backend reads the robot state,
takes libfranka's model of the arm (zero Jacobian of the end effector, mass matrix,
Coriolis vector), and runs the project's own impedance law (``control.impedance``: the
paper's ``shaped`` law or libfranka's example law) on them. libfranka adds the gravity
compensation itself, so the law's bias term is the Coriolis vector alone; J̇ q̇, which
libfranka does not give, is the finite difference of J times q̇. The TCP is the end effector
the robot is configured with (``O_T_EE``: set it in Desk, or with ``set_EE``).

What the record holds is only what a robot measures: time, joint positions and speeds, the
commanded torques, the TCP pose and its setpoint, f̂ = K (x_d − x); it has no simulator
truth (``truth`` is None), and ``status`` says whether the robot ran the subtask to its end
without a reflex (the project's 40 N force reflex, or libfranka's own, which libfranka
reports as a ``ControlException`` and which the backend maps to a safety stop and recovers
from). Whether the gear went on is
not something the arm can see; an experiment on a real cell asks its operator.

Real-time: ``realtime="ignore"`` runs without a real-time kernel (libfranka's
``RealtimeConfig.kIgnore``; fine for a protocol simulator, on a robot expect
``communication_constraints_violation`` reflexes under load); ``"enforce"`` needs a
PREEMPT_RT kernel, as Franka's documentation asks for.
"""

from __future__ import annotations

import contextlib
import gc
import math
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from assemblylearn.control.impedance import (
    force_estimate,
    impedance_setup,
)
from assemblylearn.control.kernel import FORCE, NONFINITE, OK, STOP
from assemblylearn.errors import AssemblyLearnError
from assemblylearn.franka.kernel import franka_tick, jacobian_of, jbinv_of, pose_of, warm_tick
from assemblylearn.scenario.control import ImpedanceConfig
from assemblylearn.scenario.part_mesh import Payload
from assemblylearn.scenario.search import SearchConfig
from assemblylearn.seam import rotations
from assemblylearn.seam.backend import (
    JOINT_MOVE_SETTLE_S,
    RobotState,
    joint_move_gains,
)
from assemblylearn.seam.plan import SubtaskPlan
from assemblylearn.seam.record import STOPPED_KEY, FailureKind, TrialRecord
from assemblylearn.seam.trajectory import (
    SetpointTrajectory,
    min_jerk,
    min_jerk_profile,
    move_duration_s,
)

FloatArray = NDArray[np.float64]
N_JOINTS = 7
NOMINAL_EE_M = 0.1034  # a Franka Hand's end effector beyond the flange (Desk's default)


class RobotConnectionError(AssemblyLearnError):
    """The robot (or a protocol simulator) cannot be reached or refused the connection."""


@dataclass(frozen=True, kw_only=True)
class FrankaConfig:
    """How the backend talks to the arm.

    realtime: ``ignore`` (no real-time kernel) or ``enforce``.
    safety_force_n: the project's force reflex on ‖f̂_xyz‖ [N] (the simulator's 40 N).
    collision_torque_nm, collision_force_n: libfranka's collision thresholds (its own
        reflex), per joint [N·m] and per Cartesian axis [N, N·m].
    posture_stiffness_nm_per_rad, posture_damping_nms_per_rad: the null-space spring.
    q_posture: its rest posture [rad], shape (7,); None: the posture at connection.
    connect_timeout_s: the connection's deadline (``probe_fci``) [s].
    ee_offset_m: the TCP this far beyond the nominal end effector along its z axis
        (libfranka's ``set_EE``; Desk's nominal end effector of a Franka Hand is 0.1034 m
        beyond the flange, turned −45°: ``NOMINAL_EE_M``); None: the robot's end effector
        as configured.
    """

    realtime: str = "ignore"
    safety_force_n: float = 40.0
    collision_torque_nm: float = 40.0
    collision_force_n: float = 60.0
    posture_stiffness_nm_per_rad: float = 10.0
    posture_damping_nms_per_rad: float = 2.0
    q_posture: tuple[float, ...] | None = None
    ee_offset_m: float | None = None
    # how long the connection and libfranka's handshake may take before the arm is taken
    # as unreachable [s]; 0: no check, libfranka's own (which can wait minutes on a silent peer)
    connect_timeout_s: float = 10.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.connect_timeout_s <= 600.0:
            raise ValueError(f"connect_timeout_s must lie in [0, 600] s, got {self.connect_timeout_s!r}")
        if self.realtime not in ("ignore", "enforce"):
            raise ValueError(f"realtime must be 'ignore' or 'enforce', got {self.realtime!r}")
        if self.ee_offset_m is not None and not abs(self.ee_offset_m) <= 0.2:
            raise ValueError(f"ee_offset_m must lie within ±0.2 m, got {self.ee_offset_m!r}")


@contextlib.contextmanager
def gc_paused() -> Iterator[None]:
    """Garbage collection off for a motion: a collection pause would be a missed tick."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def _pose(state: Any) -> tuple[FloatArray, FloatArray]:
    """TCP position [m] and quaternion wxyz of a robot state."""
    return pose_of(state.O_T_EE)


FCI_PORT = 1337  # libfranka's command connection (TCP)
# libfranka's handshake, in a child process that can be abandoned: on a peer that accepts
# the connection and never answers, libfranka's connect blocks for minutes with the GIL held,
# so that neither a deadline nor Ctrl-C could end it in this process
_HANDSHAKE = ("import sys, pylibfranka as pf; "
              "pf.Robot(sys.argv[1], pf.RealtimeConfig.kIgnore).read_once()")


def probe_fci(ip: str, timeout_s: float) -> None:
    """RobotConnectionError, within ``timeout_s`` (twice at most: the connection, then the
    handshake), unless the arm (or a protocol simulator) at ``ip`` answers libfranka's
    handshake: says whether nothing listens, nothing answers, or the peer is silent."""
    try:
        with socket.create_connection((ip, FCI_PORT), timeout=timeout_s):
            pass
    except ConnectionRefusedError:
        raise RobotConnectionError(
            f"robot at {ip}: nothing accepts a connection on libfranka's port {FCI_PORT}: the "
            "arm is off or booting, FCI is not enabled in Desk, or the address is another "
            "machine's") from None
    except TimeoutError:
        raise RobotConnectionError(f"robot at {ip}: no answer on port {FCI_PORT} within "
                                   f"{timeout_s:g} s: check the address and the network") from None
    except OSError as exc:
        raise RobotConnectionError(f"robot at {ip}: {exc.strerror or exc}") from None
    try:
        res = subprocess.run([sys.executable, "-c", _HANDSHAKE, ip], capture_output=True,
                             text=True, timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired:
        raise RobotConnectionError(
            f"robot at {ip}: accepts the connection but does not answer libfranka's handshake "
            f"within {timeout_s:g} s: is it a Franka arm with FCI enabled, with no other "
            "program connected to it?") from None
    if res.returncode != 0:
        said = [ln for ln in res.stderr.strip().splitlines() if ln.strip()]
        raise RobotConnectionError(f"robot at {ip}: {said[-1] if said else 'the handshake failed'}")


class FrankaBackend:
    """The arm at ``ip`` under the project's impedance control (see the module docstring)."""

    def __init__(self, ip: str, *, control: ImpedanceConfig | None = None,
                 cfg: FrankaConfig | None = None, load: Payload | None = None) -> None:
        """load: the payload libfranka compensates (``set_load``), in the flange frame: its
        mass, centre of mass and inertia tensor about it; None: none set."""
        try:
            import pylibfranka as pf
        except ImportError as exc:  # pragma: no cover - the [franka] extra
            raise RobotConnectionError("the franka backend needs pylibfranka: "
                                       "pip install 'assemblylearn[franka]'") from exc
        self._pf = pf
        self.ip = ip
        self.control = control or ImpedanceConfig()
        self.cfg = cfg or FrankaConfig()
        realtime = (pf.RealtimeConfig.kIgnore if self.cfg.realtime == "ignore"
                    else pf.RealtimeConfig.kEnforce)
        if self.cfg.connect_timeout_s > 0:
            probe_fci(ip, self.cfg.connect_timeout_s)
        try:
            self.robot = pf.Robot(ip, realtime)
            self.model = self.robot.load_model()
            c = self.cfg
            self.robot.set_collision_behavior([c.collision_torque_nm] * 7, [c.collision_torque_nm] * 7,
                                              [c.collision_force_n] * 6, [c.collision_force_n] * 6)
            if load is not None:  # libfranka's inertia: 3 x 3, column-major
                self.robot.set_load(load.mass_kg, list(load.com_m),
                                    [float(load.inertia_kg_m2[r][c])
                                     for c in range(3) for r in range(3)])
            if c.ee_offset_m is not None:
                self.robot.set_EE([1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
                                   0.0, 0.0, float(c.ee_offset_m), 1.0])
            state = self.robot.read_once()
        except (pf.FrankaException, pf.NetworkException, pf.RealtimeException,
                pf.CommandException) as exc:  # libfranka's exceptions share no base here
            raise RobotConnectionError(f"robot at {ip}: {exc}") from exc
        self.q_posture = (np.asarray(self.cfg.q_posture, dtype=float) if self.cfg.q_posture
                          else np.asarray(state.q, dtype=float))
        self._last_state = state
        warm_tick()  # compiled (or loaded from Numba's cache) now, not in a motion's first tick

    # ------------------------------------------------------------------ state
    @property
    def _lost(self) -> tuple[type[BaseException], ...]:
        """libfranka's exceptions for a connection that is gone or refused (they share no
        base class in pylibfranka)."""
        pf = self._pf
        return (pf.NetworkException, pf.FrankaException, pf.CommandException,
                pf.RealtimeException, pf.InvalidOperationException)

    def connect(self) -> None:
        """Connected by the constructor (libfranka's ``Robot``); nothing more to do."""

    def close(self) -> None:
        """libfranka's connection ends with its ``Robot``; dropped here."""
        self.__dict__.pop("robot", None)

    def _read(self) -> Any:
        """libfranka's ``RobotState`` now."""
        try:
            self._last_state = self.robot.read_once()
        except self._lost as exc:
            raise RobotConnectionError(f"robot at {self.ip}: {exc}") from exc
        return self._last_state

    def read_state(self) -> RobotState:
        state = self._read()
        pos, quat = _pose(state)
        return RobotState(q=np.asarray(state.q, dtype=float), dq=np.asarray(state.dq, dtype=float),
                          tcp_pos=pos, tcp_quat=quat)

    def tcp_pose(self) -> tuple[FloatArray, FloatArray]:
        """Measured TCP (position [m], quaternion wxyz): libfranka's ``O_T_EE``."""
        return _pose(self._read())

    def joint_positions(self) -> FloatArray:
        return np.asarray(self._read().q, dtype=float)

    def recover(self) -> None:
        """Clear a reflex so that the next motion can start (libfranka's error recovery)."""
        self.robot.automatic_error_recovery()

    # ------------------------------------------------------------------ motions
    def hold(self, seconds: float, stiffness: FloatArray | None = None) -> TrialRecord:
        """Hold the current TCP pose in impedance for ``seconds``."""
        pos, quat = self.tcp_pose()
        n = max(2, int(round(seconds * 1000)) + 1)
        sp = SetpointTrajectory.from_samples(np.tile(pos, (n, 1)), np.tile(quat, (n, 1)), 0.001)
        plan = SubtaskPlan(subtask="approach", setpoint=sp, goal="reach",
                           stiffness=self.control.stiffness() if stiffness is None else stiffness)
        return self.run_subtask(plan)

    def move_to_pose(self, pos: FloatArray, quat: FloatArray, *, duration_s: float = 5.0) -> None:
        """A slow minimum-jerk Cartesian move of the TCP to (pos, quat) (to where a skill
        starts); raises RobotConnectionError if a reflex stops it."""
        p0, q0 = self.tcp_pose()
        sp = min_jerk(pos0=p0, quat0=q0, pos1=np.asarray(pos, dtype=float),
                      quat1=np.asarray(quat, dtype=float), duration_s=duration_s, dt_s=0.001,
                      hold_s=0.3)
        rec = self.run_subtask(SubtaskPlan(subtask="approach", setpoint=sp, goal="reach",
                                           stiffness=self.control.stiffness()))
        if rec.status != "success":
            raise RobotConnectionError(f"robot at {self.ip}: the move to the start stopped: "
                                       f"{rec.reason}")

    def move_to_joints(self, q_goal: FloatArray, duration_s: float = 4.0) -> None:
        """A minimum-jerk joint motion to ``q_goal`` under joint impedance (to a subtask's
        recorded start); raises RobotConnectionError if a reflex stops it."""
        pf = self._pf
        q0 = self.joint_positions()
        q_goal = np.asarray(q_goal, dtype=float)
        n = max(2, int(round(duration_s * 1000)))
        s, ds, _ = min_jerk_profile(n)
        kq, dq_gain = joint_move_gains()
        t = 0.0
        ticks = n + int(round(JOINT_MOVE_SETTLE_S * 1000))  # the motion, then it settles
        with gc_paused():
            try:
                ctrl = self.robot.start_torque_control()
                for j in range(ticks):
                    state, dt = ctrl.readOnce()
                    t += dt.to_sec()
                    k = min(int(round(t * 1000)), n - 1)
                    qd = q0 + s[k] * (q_goal - q0)
                    dqd = ds[k] * (q_goal - q0) / duration_s
                    q, dq = np.asarray(state.q), np.asarray(state.dq)
                    tau = kq * (qd - q) + dq_gain * (dqd - dq) + np.asarray(self.model.coriolis(state))
                    cmd = pf.Torques(tau.tolist())
                    done = t >= duration_s + JOINT_MOVE_SETTLE_S or j == ticks - 1
                    cmd.motion_finished = done
                    ctrl.writeOnce(cmd)
                    if done:
                        break
            except pf.ControlException as exc:
                self.recover()
                raise RobotConnectionError(f"robot at {self.ip}: joint motion stopped: {exc}") from exc
            except self._lost as exc:
                raise RobotConnectionError(f"robot at {self.ip}: {exc}") from exc

    def run_subtask(self, plan: SubtaskPlan) -> TrialRecord:
        """Run ``plan`` from the current state; a reflex is a failed record, never raised.

        Each tick copies libfranka's state and model lists into arrays allocated here and
        hands them to the compiled tick (``franka.kernel.franka_tick``); garbage collection
        is paused for the motion.
        """
        pf = self._pf
        sp = plan.setpoint
        n = sp.n_samples
        law = plan.law or self.control.law
        shaped = law == "shaped"
        stiff = np.ascontiguousarray(plan.stiffness, dtype=float)
        state = self._read()
        jac0 = self._jacobian(state)
        jbinv0 = self._jbinv(state, jac0)
        _, _, gains = impedance_setup(self.control, stiffness=stiff, damping=plan.damping,
                                      law=law, jac=jac0, jac_binv=jbinv0)
        gains = np.ascontiguousarray(gains)
        kn = float(self.cfg.posture_stiffness_nm_per_rad)
        dn = float(self.cfg.posture_damping_nms_per_rad)
        stop_at = plan.stop_array()
        sp_pos, sp_vel, sp_acc = (np.ascontiguousarray(a, dtype=float)
                                  for a in (sp.pos, sp.vel, sp.acc))
        sp_qinv = np.ascontiguousarray(rotations.quat_conjugate(sp.quat))
        q_post = np.ascontiguousarray(self.q_posture, dtype=float)
        # everything the loop touches, allocated before it starts; a row per tick, with room
        # for ticks libfranka repeats (zero duration) beyond the plan's samples
        rows = n + n // 4 + 100
        log_t = np.zeros(rows)
        log_x = np.zeros((rows, 7))
        log_q = np.zeros((rows, N_JOINTS))
        log_dq = np.zeros((rows, N_JOINTS))
        log_tau = np.zeros((rows, N_JOINTS))
        # row 0 is the state the plan starts from until the first tick overwrites it (a
        # motion refused at its first tick still leaves a record of where the arm was)
        log_x[0, :3], log_x[0, 3:] = _pose(state)
        log_q[0], log_dq[0] = state.q, state.dq
        o_t_ee, jac_cm, mass_cm = np.zeros(16), np.zeros(42), np.zeros(49)
        cor, q, dq, tau = (np.zeros(N_JOINTS) for _ in range(4))
        jj, jbinv, chol = np.zeros((12, N_JOINTS)), np.zeros((6, N_JOINTS)), np.zeros((7, 7))
        jac_prev = np.ascontiguousarray(jac0)
        xpos, xmat = np.zeros(3), np.zeros(9)
        limit = float(self.cfg.safety_force_n)
        model = self.model
        code = OK
        t = 0.0
        j = 0
        ticks = 0
        wall0 = time.perf_counter()
        fail: str = ""
        with gc_paused():
            try:
                ctrl = self.robot.start_torque_control()
                while True:
                    state, dt = ctrl.readOnce()
                    step = dt.to_sec()
                    t += step
                    ticks += 1
                    k = min(int(round(t / sp.dt_s)), n - 1)
                    o_t_ee[:] = state.O_T_EE
                    q[:] = state.q
                    dq[:] = state.dq
                    jac_cm[:] = model.zero_jacobian(state)
                    mass_cm[:] = model.mass(state)
                    cor[:] = model.coriolis(state)
                    code = franka_tick(k, j, step, shaped, o_t_ee, jac_cm, mass_cm, cor, q, dq,
                                       jj, jac_prev, jbinv, chol, xpos, xmat, sp_pos, sp_qinv,
                                       sp_vel, sp_acc, gains, q_post, kn, dn, tau, log_x,
                                       log_tau, log_q, log_dq, stiff, limit, stop_at)
                    log_t[j] = t
                    j += 1
                    done = code != OK or k >= n - 1 or j >= rows
                    cmd = pf.Torques(tau)
                    cmd.motion_finished = done
                    ctrl.writeOnce(cmd)
                    if done:
                        break
                success_rate = float(state.control_command_success_rate)
            except pf.ControlException as exc:
                code, fail = FORCE, f"safety stop: libfranka reflex: {exc}"
                success_rate = math.nan
                self.recover()
            except self._lost as exc:  # not a trial's failure: the robot is gone
                raise RobotConnectionError(f"robot at {self.ip}: {exc}") from exc
        wall = time.perf_counter() - wall0
        m = max(j, 1)
        t_end = float(log_t[m - 1])
        reason, kind = "", None
        if code == FORCE:
            f = float(np.linalg.norm(stiff[:3] * (sp_pos[min(int(round(t_end / sp.dt_s)), n - 1)]
                                                  - log_x[m - 1, :3])))
            reason = fail or (f"safety stop: |f̂| {f:.1f} N over {limit:g} N at t={t_end:.3f} s")
            kind = FailureKind.SAFETY_STOP
        elif code == NONFINITE:
            # on an arm it is the controller's own computation (the robot's state is finite)
            reason = f"instability: non-finite joint state or torque at t={t_end:.3f} s"
            kind = FailureKind.INSTABILITY
        extra = {STOPPED_KEY: t_end} if code == STOP else {}
        # setpoint samples at the recorded times
        idx = np.minimum(np.round(log_t[:m] / sp.dt_s).astype(int), n - 1)
        x_pos, x_quat = log_x[:m, :3], log_x[:m, 3:]
        err = rotations.pose_error(x_pos, x_quat, sp.pos[idx], sp.quat[idx])
        return TrialRecord(
            subtask=plan.subtask, t=log_t[:m].copy(), x_pos=x_pos.copy(), x_quat=x_quat.copy(),
            xd_pos=sp.pos[idx].copy(), xd_quat=sp.quat[idx].copy(),
            f_hat=force_estimate(stiff, err), tau=log_tau[:m].copy(), q=log_q[:m].copy(),
            dq=log_dq[:m].copy(),
            status="failed" if reason else "success", reason=reason, failure_kind=kind,
            failure_time_s=t_end if reason else None,
            wall_time_s=wall,
            summary={"backend": "franka", "robot_ip": self.ip, "law": law,
                     "control_rate_hz": ticks / wall if wall > 0 else 0.0,
                     "control_command_success_rate": success_rate,
                     "tracking_error_mm": 1e3 * float(np.max(np.linalg.norm(err[:, :3], axis=1))),
                     **extra})

    # ------------------------------------------------------------------ model
    def _jacobian(self, state: Any) -> FloatArray:
        """Zero Jacobian of the end effector, shape (6, 7)."""
        return jacobian_of(self.model.zero_jacobian(state))

    def _jbinv(self, state: Any, jac: FloatArray) -> FloatArray:
        """J B⁻¹, shape (6, 7)."""
        return jbinv_of(self.model.mass(state), jac)


def robot_check(ip: str, *, hold_s: float = 2.0, descent_m: float = 0.0,
                descent_speed_m_s: float = 0.02, control: ImpedanceConfig | None = None,
                backend: FrankaBackend | None = None,
                connect_timeout_s: float = 10.0) -> dict[str, Any]:
    """Connect, read the state, hold the TCP pose ``hold_s`` in impedance; what it saw.

    descent_m > 0: then a free descent of that depth at ``descent_speed_m_s`` (the search by
    touch's guarded descent, in the air) and back up. ``free_descent_press_n``, the largest
    press it reads there (−f̂_z: tracking lag from the arm's unmodelled friction), is what a
    contact threshold must stand clear of: ``suggested_contact_force_n`` is twice it (at
    least the 3 N default), for ``[search] contact_force_n``.
    backend: the arm already set up (payload, end effector: ``franka.cells.franka_backend``
        for a scenario's gear); None: connect to ``ip`` as configured.
    """
    if not 0.0 <= descent_m <= 0.1:
        raise ValueError(f"descent_m must lie in [0, 0.1] m, got {descent_m!r}")
    backend = backend or FrankaBackend(ip, control=control,
                                       cfg=FrankaConfig(connect_timeout_s=connect_timeout_s))
    pos, quat = backend.tcp_pose()
    rec = backend.hold(hold_s)
    out: dict[str, Any] = {
        "connected": True, "robot": ip,
        "tcp_pose": {"position_m": [float(v) for v in pos],
                     "quaternion_wxyz": [float(v) for v in quat]},
        "control_rate_hz": rec.summary["control_rate_hz"],
        "control_command_success_rate": (None if math.isnan(rec.summary["control_command_success_rate"])
                                         else rec.summary["control_command_success_rate"]),
        "tracking_error_mm": rec.summary["tracking_error_mm"],
        "reflex": rec.reason or None, "hold_s": hold_s}
    if descent_m > 0 and rec.succeeded:
        start = backend.tcp_pose()
        low = start[0] - np.array([0.0, 0.0, descent_m])
        sp = min_jerk(pos0=start[0], quat0=start[1], pos1=low, quat1=start[1],
                      duration_s=move_duration_s(descent_m, descent_speed_m_s), dt_s=0.001,
                      hold_s=0.3)
        down = backend.run_subtask(SubtaskPlan(subtask="approach", setpoint=sp, goal="reach",
                                               stiffness=backend.control.stiffness()))
        backend.move_to_pose(start[0], start[1], duration_s=2.0)
        press = float(np.max(-down.f_hat[:, 2]))
        out.update({"free_descent_mm": 1000 * descent_m,
                    "free_descent_press_n": press,
                    "suggested_contact_force_n": max(SearchConfig().contact_force_n,
                                                     math.ceil(4.0 * press) / 2.0),
                    "reflex": rec.reason or down.reason or None})
    return out
