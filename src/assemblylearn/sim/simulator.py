"""The simulated Panda cell: MuJoCo physics at 1 kHz under a sensorless impedance law.

Two models run side by side. The *truth* (``model``/``data``) is the arm with joint
friction, the gear with its real mass, and the gearbox. The *controller's model*
(``ctrl_model``/``ctrl_data``) is the arm and the gear it was told it holds, without
friction: every model quantity the law uses (J, B⁻¹, Coriolis + gravity, J̇q̇) comes
from it, from the measured joint positions and speeds only. No force, contact or
success signal of the truth reaches the controller.
"""

from __future__ import annotations

import math
import time
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from assemblylearn.control.impedance import (
    force_estimate,
    impedance_setup,
)
from assemblylearn.errors import LayoutError, MotionError
from assemblylearn.robot.ik import solve_tcp_ik
from assemblylearn.robot.panda import N_JOINTS, Q_READY_RAD, arm_spec
from assemblylearn.scenario.layout import Layout
from assemblylearn.scenario.sim import SimConfig
from assemblylearn.seam import rotations
from assemblylearn.seam.backend import RobotState
from assemblylearn.seam.plan import SubtaskPlan
from assemblylearn.seam.record import STOPPED_KEY, FailureKind, SimTruth, TrialRecord
from assemblylearn.seam.trajectory import SetpointTrajectory, hold, min_jerk
from assemblylearn.sim import fastloop, monitors
from assemblylearn.sim.hand import HandPlan
from assemblylearn.sim.models import gearbox_models
from assemblylearn.sim.scene import truth_panda

FloatArray = NDArray[np.float64]
Failure = tuple[int, str, FailureKind]  # (step, reason, kind) of a trial that failed

# the orientation the tool keeps over the gearbox: TCP z axis pointing down
TOOL_DOWN_QUAT = rotations.euler_to_quat_wxyz(math.pi, 0.0, 0.0)


SCENE_SPEED_LIMIT_RAD_S = 50.0  # a hand-turned shaft or meshed gear never spins this fast
TOUCH_GAP_M = 1e-4  # a gear this close to a surface at a trial's end rests on it

_WARNING_NAMES = {int(v): k for k, v in mujoco.mjtWarning.__members__.items() if k != "mjNWARNING"}


class Simulator:
    """The truth and the controller's model of one layout; steps physics at 1 kHz.

    Implements the backend seam (``run_subtask``). Not thread-safe; one per process.
    """

    def __init__(self, cfg: SimConfig, layout: Layout) -> None:
        self.cfg = cfg
        self.layout = layout
        arm_truth = truth_panda(cfg)
        self._arm = arm_spec(cfg.robot)
        if cfg.task is None:
            cell = gearbox_models(cfg, layout, arm_truth)
        else:  # a task of meshes (its trimesh and CoACD load only here)
            from assemblylearn.sim.task_scene import task_models

            cell = task_models(cfg, layout, arm_truth)
        self.model, self.ctrl_model, self.geometry = cell.model, cell.ctrl_model, cell.geometry
        self._gear_bodies, self._support_of_geom = cell.gear_bodies, cell.support_of_geom
        self._installed_qadr, self._bearing_qadr = cell.installed_qadr, cell.bearing_qadr
        self.data = mujoco.MjData(self.model)
        self.ctrl_data = mujoco.MjData(self.ctrl_model)
        self._tcp = self.model.site("tcp").id
        self._ctcp = self.ctrl_model.site("tcp").id
        self._cbody = self.ctrl_model.site_bodyid[self._ctcp]
        self._gear_geoms = np.array([i for i in range(self.model.ngeom)
                                     if self.model.geom_bodyid[i] in self._gear_bodies
                                     and self.model.geom_contype[i]])
        self._support_geoms = np.array([i for i, s in enumerate(self._support_of_geom)
                                        if s is not None])
        # the most any joint may move in one step: the arm twice its speed limit, the
        # gearbox's shaft and installed gear SCENE_SPEED_LIMIT
        self._max_jump = np.concatenate([2.0 * self._arm.dq_max_rad_s, np.full(
            self.model.nq - N_JOINTS, SCENE_SPEED_LIMIT_RAD_S)]) * self.dt_s
        # the compiled loop (MuJoCo's C API from Numba) or the same loop on the bindings
        self.compiled_loop = True
        self.steps_applied = 0  # physics steps the last run_subtask took (≤ its samples)
        self._check_reach()
        self.reset()
        self._compile()

    def _compile(self) -> None:
        """Compile the loop now (once per process) rather than inside the first trial."""
        p, q = self.tcp_pose()
        self.run_subtask(SubtaskPlan(subtask="approach", goal="reach",
                                     stiffness=self.cfg.control.stiffness(),
                                     setpoint=hold(pos=p, quat=q, duration_s=0.002,
                                                   dt_s=self.dt_s)))
        for law in ("shaped", "franka"):
            if law != self.cfg.control.law:
                self.reset()
                self.run_subtask(SubtaskPlan(subtask="approach", goal="reach", law=law,
                                             stiffness=self.cfg.control.stiffness(),
                                             setpoint=hold(pos=p, quat=q, duration_s=0.002,
                                                           dt_s=self.dt_s)))
        self.reset()

    # ----------------------------------------------------------------- set-up
    def touching(self, gap_m: float = TOUCH_GAP_M) -> frozenset[str]:
        """What the gear touches now (monitors.SUPPORTS): every support geom within
        ``gap_m`` [m] of a geom of the gear (MuJoCo's geom distance, after a bounding-sphere
        cull). A gear resting on an edge is in contact on some steps and not on others; its
        distance stays within micrometres, so it counts as resting."""
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        gear, sup = self._gear_geoms, self._support_geoms
        centres = np.linalg.norm(d.geom_xpos[gear][:, None, :] - d.geom_xpos[sup][None, :, :],
                                 axis=2)  # (n_gear, n_support)
        near = centres <= m.geom_rbound[gear][:, None] + m.geom_rbound[sup][None, :] + gap_m
        fromto = np.zeros(6)
        out: set[str] = set()
        for a, b in zip(*np.nonzero(near), strict=True):
            label = self._support_of_geom[sup[b]]
            if label in out:
                continue
            if mujoco.mj_geomDistance(m, d, int(gear[a]), int(sup[b]), gap_m, fromto) < gap_m:
                out.add(label)
        return frozenset(out)

    def _check_reach(self) -> None:
        """The seated pose must be reachable within joint limits, or the layout is refused."""
        geo = self.geometry
        for z, what in ((geo.seat_z_m, "seated"), (geo.shaft_top_z_m + 0.03, "approach")):
            target = np.array([geo.shaft_xy_m[0], geo.shaft_xy_m[1], z])
            quat = rotations.quat_multiply(
                rotations.euler_to_quat_wxyz(0.0, 0.0, self.layout.psi_rad), TOOL_DOWN_QUAT)
            res = solve_tcp_ik(self.model, target, quat)
            if not (res.converged and res.within_limits):
                raise LayoutError(
                    f"layout x_m={self.layout.x_m:.3f}, y_m={self.layout.y_m:.3f}, "
                    f"psi={math.degrees(self.layout.psi_rad):.1f}° is out of the arm's reach: "
                    f"the {what} pose is missed by {1000 * res.position_error_m:.1f} mm"
                    + ("" if res.within_limits else " or violates joint limits"))

    def reset(self, q_rad: FloatArray | None = None) -> None:
        """Arm at ``q_rad`` (default: ready pose) at rest; shaft and installed gear at 0."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:N_JOINTS] = Q_READY_RAD if q_rad is None else q_rad
        mujoco.mj_forward(self.model, self.data)

    def place_tcp(self, pos: FloatArray, quat: FloatArray) -> None:
        """Put the arm at rest with its TCP at (pos, quat) (IK), the gearbox joints at 0."""
        res = solve_tcp_ik(self.model, pos, quat)  # from the ready pose: deterministic
        if not (res.converged and res.within_limits):
            raise LayoutError(f"cannot place the TCP at {np.round(pos, 4).tolist()}: missed by "
                              f"{1000 * res.position_error_m:.1f} mm")
        self.reset(res.q_rad)

    def set_tooth_phase(self, tooth_phase_rad: float) -> None:
        """Turn the installed gear so that an aligned new gear meets it at this phase error.

        After a trial the robot lifts the gear back to the subtask's start; the installed
        gear stays wherever the last push left it. Restoring a snapshot would put it back
        exactly, which a real cell never does, so trials set it anew.
        """
        if self._installed_qadr is None:
            return  # a task without a partner to mesh with
        # the phase error grows one to one with the hinge angle, zero hinge being the
        # layout's own phase
        self.data.qpos[self._installed_qadr] = tooth_phase_rad - self.layout.tooth_phase_rad
        self.data.qvel[self.model.joint("installed_hinge").dofadr[0]] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def snapshot(self) -> FloatArray:
        """The full physics state, for ``restore`` (e.g. return to a subtask's start)."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, state, spec)
        return state

    def restore(self, state: FloatArray) -> None:
        mujoco.mj_setState(self.model, self.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)

    # ----------------------------------------------------------------- the Backend lifecycle
    def connect(self) -> None:
        """Ready from construction."""

    def close(self) -> None:
        """Nothing to release (the models are freed with the object)."""

    def recover(self) -> None:
        """No reflex latches in the simulator: the next motion starts as it is."""

    def read_state(self) -> RobotState:
        pos, quat = self.tcp_pose()
        return RobotState(q=self.data.qpos[:N_JOINTS].copy(), dq=self.data.qvel[:N_JOINTS].copy(),
                          tcp_pos=pos, tcp_quat=quat)

    def joint_positions(self) -> FloatArray:
        return self.data.qpos[:N_JOINTS].copy()

    def move_to_pose(self, pos: FloatArray, quat: FloatArray, *, duration_s: float = 5.0) -> None:
        """A slow minimum-jerk Cartesian move of the TCP to (pos, quat) under the default
        impedance, as the arm's; MotionError if a reflex stops it."""
        p0, q0 = self.tcp_pose()
        sp = min_jerk(pos0=p0, quat0=q0, pos1=np.asarray(pos, dtype=float),
                      quat1=np.asarray(quat, dtype=float), duration_s=duration_s,
                      dt_s=self.dt_s, hold_s=0.3)
        rec = self.run_subtask(SubtaskPlan(subtask="approach", setpoint=sp, goal="reach",
                                           stiffness=self.cfg.control.stiffness()))
        if not rec.succeeded:
            raise MotionError(f"the move to {np.round(pos, 4).tolist()} stopped: {rec.reason}")

    def move_to_joints(self, q_goal: FloatArray, duration_s: float = 4.0) -> None:
        """A minimum-jerk joint motion under joint impedance, as the arm's
        (``fastloop.joint_move``); MotionError if the physics diverged on the way."""
        warned = [w.number for w in self.data.warning]
        fastloop.joint_move(self.model, self.data, self.ctrl_model, self.ctrl_data,
                            np.asarray(q_goal, dtype=float), duration_s=duration_s,
                            tau_max=np.asarray(self._arm.tau_max_nm))
        trouble = self._warnings_since(warned, 0)
        if trouble is not None or not (np.all(np.isfinite(self.data.qpos))
                                       and np.all(np.isfinite(self.data.qvel))):
            raise MotionError("the joint move diverged"
                              + ("" if trouble is None else f": {trouble[1]}"))

    # ----------------------------------------------------------------- queries
    def tcp_pose(self) -> tuple[FloatArray, FloatArray]:
        """Measured TCP position [m] and orientation ``wxyz``: the controller's own
        kinematics at the joint encoders' reading, as the arm computes it (never the
        simulated world's pose of the gear)."""
        mc, dc = self.ctrl_model, self.ctrl_data
        dc.qpos[:N_JOINTS] = self.data.qpos[:N_JOINTS]
        mujoco.mj_kinematics(mc, dc)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, dc.site_xmat[self._ctcp])
        return dc.site_xpos[self._ctcp].copy(), quat

    @property
    def has_partner(self) -> bool:
        """Whether the held part meshes with another (the installed gear), which the push's
        turn brings about; without one a turn only twists the part in its hole."""
        return math.isfinite(self.geometry.teeth_top_z_m)

    @property
    def seat_below_top_m(self) -> float:
        """How far the seat lies below the shaft's top (a task's: its insertion depth)."""
        return self.cfg.scene.shaft.length_m if self.cfg.task is None else self.cfg.task.insertion.depth_m

    @property
    def dt_s(self) -> float:
        return float(self.model.opt.timestep)

    def shaft_top_pose(self, *, height_m: float = 0.0, dx_m: float = 0.0, dy_m: float = 0.0,
                       dpsi_rad: float = 0.0) -> tuple[FloatArray, FloatArray]:
        """A TCP pose ``height_m`` above the shaft top, aligned with the shaft (plus offsets)."""
        geo = self.geometry
        pos = np.array([geo.shaft_xy_m[0] + dx_m, geo.shaft_xy_m[1] + dy_m,
                        geo.shaft_top_z_m + height_m])
        quat = rotations.quat_multiply(
            rotations.euler_to_quat_wxyz(0.0, 0.0, self.layout.psi_rad + dpsi_rad),
            TOOL_DOWN_QUAT)
        return pos, quat

    def model_jacobians(self) -> tuple[FloatArray, FloatArray]:
        """The controller model's TCP Jacobian J and J B⁻¹ at the measured joint state."""
        mc, dc = self.ctrl_model, self.ctrl_data
        dc.qpos[:] = self.data.qpos[:N_JOINTS]
        dc.qvel[:] = self.data.qvel[:N_JOINTS]
        mujoco.mj_forward(mc, dc)
        jac = np.zeros((6, N_JOINTS))
        jbinv = np.zeros((6, N_JOINTS))
        mujoco.mj_jacSite(mc, dc, jac[:3], jac[3:], self._ctcp)
        mujoco.mj_solveM(mc, dc, jbinv, jac)
        return jac, jbinv

    # ----------------------------------------------------------------- the loop
    def run_subtask(self, plan: SubtaskPlan) -> TrialRecord:
        """Execute ``plan`` from the current state; a failure is a record, never an exception."""
        wall0 = time.perf_counter()
        if not (np.all(np.isfinite(self.data.qpos)) and np.all(np.isfinite(self.data.qvel))):
            return self._make_record(plan, 1, (0, "instability: non-finite state (NaN) at "
                                               "the subtask's start", FailureKind.SIMULATION),
                                     np.nan_to_num(self.data.qpos[None].copy()),
                                     np.zeros((1, N_JOINTS)), np.zeros((1, N_JOINTS)),
                                     np.full((1, 3), np.nan), np.tile([1.0, 0, 0, 0], (1, 1)),
                                     plan.stiffness, time.perf_counter() - wall0)
        cfg, mon = self.cfg, self.cfg.monitors
        m, d, mc, dc = self.model, self.data, self.ctrl_model, self.ctrl_data
        sp = plan.setpoint
        n = sp.n_samples
        law = plan.law or cfg.control.law
        stiff = plan.stiffness
        jac, jbinv = self.model_jacobians()
        _, _, gains = impedance_setup(cfg.control, stiffness=stiff, damping=plan.damping,
                                      law=law, jac=jac, jac_binv=jbinv)
        kn = cfg.control.posture_stiffness_nm_per_rad
        dn = cfg.control.posture_damping_nms_per_rad
        q_post = Q_READY_RAD.copy()

        # logs, preallocated
        log_qpos = np.zeros((n, m.nq))
        log_dq = np.zeros((n, N_JOINTS))
        log_tau = np.zeros((n, N_JOINTS))
        log_x = np.zeros((n, 7))  # measured TCP position and quaternion (wxyz)

        # per-step buffers; [J; J̇] stacked so one product gives ẋ and J̇q̇
        jj = np.zeros((12, N_JOINTS))
        jbinv = np.zeros((6, N_JOINTS))
        bias = np.zeros(N_JOINTS)
        sp_qinv = np.ascontiguousarray(rotations.quat_conjugate(sp.quat))
        shaped = law == "shaped"
        views = (d.qpos[:N_JOINTS], d.qvel[:N_JOINTS], dc.qpos, dc.qvel, jj, jbinv, bias,
                 dc.site_xpos[self._ctcp], dc.site_xmat[self._ctcp], sp.pos, sp_qinv, sp.vel,
                 sp.acc, gains, q_post, kn, dn, d.ctrl, log_x, d.qpos, log_tau, log_qpos,
                 log_dq)
        steps: Any  # the compiled loop or its reference on the bindings: same signature
        if self.compiled_loop:
            handles: tuple[Any, ...] = (m._address, d._address, mc._address, dc._address)
            steps = fastloop.run_steps
        else:
            handles = (m, d, mc, dc)
            steps = fastloop.run_steps_reference
        site, body = self._ctcp, int(self._cbody)

        sat_run = np.zeros(N_JOINTS, dtype=np.int64)
        sat_limit = max(1, round(mon.saturation_time_s / self.dt_s))
        reflex_args = (np.ascontiguousarray(stiff, dtype=np.float64), mon.safety_force_n,
                       self._arm.tau_max_nm, self._arm.dq_max_rad_s, sat_run, sat_limit, self._max_jump)
        warn0 = self._warn_at_start = [w.number for w in d.warning]
        check = mon.check_interval_steps
        stop = plan.stop_array()
        failure: Failure | None = None
        stopped: int | None = None
        k = 0
        while k < n and failure is None and stopped is None:
            k_end = min(n, k + check)
            code, at, joint = steps(k, k_end, *handles, site, body, shaped, *views, *reflex_args,
                                    stop)
            # a stop or a reflex at step i logs its torque but never applies it
            self.steps_applied = at if code != fastloop.OK else k_end
            if code == fastloop.STOP:
                stopped, k_end = at, at + 1
                failure = self._warnings_since(warn0, at)
            elif code != fastloop.OK:
                failure = (at, *self._reflex_reason(code, at, joint, log_tau, log_dq, log_x,
                                                    sp, stiff, sat_limit))
            else:
                failure = self._warnings_since(warn0, k_end - 1)
            k = k_end
        n_done = k if failure is None else failure[0] + 1
        rec = self._make_record(plan, n_done, failure, log_qpos, log_dq, log_tau,
                                log_x[:, :3], log_x[:, 3:], stiff, time.perf_counter() - wall0)
        if stopped is not None and failure is None:
            rec.summary[STOPPED_KEY] = stopped * self.dt_s
        return rec

    def run_guided(self, plan: HandPlan) -> TrialRecord:
        """Kinesthetic teaching: the arm in guidance mode, moved by the simulated hand.

        The record's x is the robot's measured TCP pose (what a demonstration records),
        its x_d the hand's intent. A failure is a record, never an exception.
        """
        wall0 = time.perf_counter()
        m, d, mc, dc = self.model, self.data, self.ctrl_model, self.ctrl_data
        sp = plan.setpoint
        n = sp.n_samples
        log_qpos = np.zeros((n, m.nq))
        log_dq = np.zeros((n, N_JOINTS))
        log_tau = np.zeros((n, N_JOINTS))
        log_x = np.zeros((n, 7))
        jj = np.zeros((12, N_JOINTS))
        bias = np.zeros(N_JOINTS)
        in_qinv = np.ascontiguousarray(rotations.quat_conjugate(sp.quat))
        state = np.zeros(3)
        gear = self.model.body("gear").id
        hp = plan.hand_parameters()
        tremor = plan.tremor_array()
        max_jump = self._max_jump
        warn0 = self._warn_at_start = [w.number for w in d.warning]
        failure: Failure | None = None
        k = 0
        try:
            while k < n and failure is None:
                k_end = min(n, k + self.cfg.monitors.check_interval_steps)
                code, at, joint = fastloop.run_guided_steps(
                    k, k_end, m._address, d._address, mc._address, dc._address, self._ctcp,
                    d.qpos[:N_JOINTS], d.qvel[:N_JOINTS], dc.qpos, dc.qvel, jj, bias,
                    dc.site_xpos[self._ctcp], dc.site_xmat[self._ctcp], sp.pos, in_qinv, sp.vel,
                    hp, tremor, state, plan.joint_damping_nms, self.dt_s, d.ctrl,
                    d.xfrc_applied[gear], d.xipos[gear], log_x, d.qpos, log_tau, log_qpos,
                    log_dq, self._arm.dq_max_rad_s, max_jump)
                if code != fastloop.OK:
                    failure = (at, *self._reflex_reason(code, at, joint, log_tau, log_dq,
                                                        log_x, sp, np.zeros(6), 1))
                else:
                    failure = self._warnings_since(warn0, k_end - 1)
                k = k_end
        finally:
            d.xfrc_applied[gear] = 0.0
        n_done = n if failure is None else failure[0] + 1
        return self._make_record(plan, n_done, failure, log_qpos, log_dq, log_tau,
                                 log_x[:, :3], log_x[:, 3:], np.zeros(6),
                                 time.perf_counter() - wall0)

    def _reflex_reason(self, code: int, i: int, joint: int, log_tau: FloatArray,
                       log_dq: FloatArray, log_x: FloatArray, sp: SetpointTrajectory,
                       stiff: FloatArray, sat_limit: int) -> tuple[str, FailureKind]:
        """The failure reason of a reflex that fired after step ``i``'s command, and its kind
        (``reflex_kind`` of the loop's code)."""
        t = i * self.dt_s
        if code == fastloop.FORCE:
            f = float(np.linalg.norm(stiff[:3] * (sp.pos[i] - log_x[i, :3])))
            return (f"safety stop: estimated force {f:.1f} N above "
                    f"{self.cfg.monitors.safety_force_n:.0f} N at t={t:.3f} s"), fastloop.reflex_kind(code)
        if code == fastloop.SATURATION:
            return (f"safety stop: joint {joint + 1} torque saturated at "
                    f"{self._arm.tau_max_nm[joint]:.0f} N·m for {sat_limit * self.dt_s * 1000:.0f} ms "
                    f"at t={t:.3f} s"), fastloop.reflex_kind(code)
        if code == fastloop.JUMP:
            warn = self._warnings_since(self._warn_at_start, i)
            scene = joint >= N_JOINTS
            which = f"joint {joint + 1}" if not scene else (
                "the shaft" if joint == self._bearing_qadr else "the installed gear")
            return (f"instability: the physics state jumped ({which}) at t={t:.3f} s"
                    + ("" if warn is None else f"; {warn[1].split(': ', 1)[1]}"),
                    fastloop.reflex_kind(code, scene_joint=scene, warned=warn is not None))
        if code == fastloop.SPEED:
            return (f"instability: joint {joint + 1} speed {abs(log_dq[i, joint]):.2f} rad/s "
                    f"beyond the {self._arm.name.upper() if self._arm.name == 'fr3' else 'Panda'}'s "
                    f"{self._arm.dq_max_rad_s[joint]:.2f} rad/s at t={t:.3f} s"), fastloop.reflex_kind(code)
        return f"instability: non-finite joint state or torque at t={t:.3f} s", fastloop.reflex_kind(code)

    def _warnings_since(self, warn0: list[int], i: int) -> Failure | None:
        """MuJoCo's warnings (bad accelerations reset the state): the simulation's trouble."""
        new = [k for k, w in enumerate(self.data.warning) if w.number > warn0[k]]
        if not new:
            return None
        names = ", ".join(_WARNING_NAMES.get(k, str(k)) for k in new)
        return (i, f"instability: physics diverged (MuJoCo warning {names}) by "
                   f"t={i * self.dt_s:.3f} s", FailureKind.SIMULATION)

    def _make_record(self, plan: SubtaskPlan | HandPlan, n_done: int, failure: Failure | None,
                     log_qpos: FloatArray, log_dq: FloatArray, log_tau: FloatArray,
                     log_xpos: FloatArray, log_xquat: FloatArray,
                     stiff: FloatArray, wall_s: float) -> TrialRecord:
        geo, mon = self.geometry, self.cfg.monitors
        sl = slice(0, n_done)
        xpos, xquat = log_xpos[sl], log_xquat[sl]
        if self._installed_qadr is None or not geo.phase_from_teeth:  # in phase (see
            phase = np.zeros(n_done)  # GearboxGeometry.phase_from_teeth)
        else:
            installed = log_qpos[sl, self._installed_qadr]
            phase = monitors.phase_error(geo, xquat, installed)
        final = monitors.assess_final(geo, mon, tcp_pos=xpos[-1], phase_rad=float(phase[-1]),
                                      touching=self.touching())
        status, reason, t_fail = "success", "", None
        kind: FailureKind | None = None
        if failure is not None:
            status, reason, t_fail = "failed", failure[1], failure[0] * self.dt_s
            kind = failure[2]
        else:
            goal_met, why = monitors.goal_met(self.geometry, self.cfg.monitors, plan.goal,
                                             plan.engagement_m, final)
            if not goal_met:
                status, reason, t_fail = "failed", why, (n_done - 1) * self.dt_s
                kind = FailureKind.GOAL
        final["shaft_angle_rad"] = (0.0 if self._bearing_qadr is None
                                    else float(log_qpos[n_done - 1, self._bearing_qadr]))
        return TrialRecord(
            subtask=plan.subtask,
            t=np.arange(n_done, dtype=np.float64) * self.dt_s,
            x_pos=xpos.copy(), x_quat=xquat.copy(),
            xd_pos=plan.setpoint.pos[sl].copy(), xd_quat=plan.setpoint.quat[sl].copy(),
            f_hat=force_estimate(stiff, rotations.pose_error(xpos, xquat, plan.setpoint.pos[sl],
                                                   plan.setpoint.quat[sl])),
            tau=log_tau[sl].copy(), q=log_qpos[sl, :N_JOINTS].copy(), dq=log_dq[sl].copy(),
            status=status, reason=reason, failure_time_s=t_fail, failure_kind=kind,
            summary={"backend": "sim"}, wall_time_s=wall_s,
            truth=SimTruth(q_scene=log_qpos[sl, N_JOINTS:].copy(),
                           engagement_m=monitors.engagement(geo, xpos),
                           axis_error_m=monitors.axis_error(geo, xpos),
                           phase_error_rad=phase, final=final),
        )



