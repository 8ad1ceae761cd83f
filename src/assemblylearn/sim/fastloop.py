"""The 1 kHz loop compiled end to end: MuJoCo's C API called from Numba through ctypes.

Per step the loop refreshes the controller's model (kinematics, composite inertia and
its factorisation, velocities, Coriolis + gravity, TCP Jacobian and its derivative,
J B⁻¹), runs the compiled law (``control.kernel.control_step``) and steps the physics.
Calling those eleven MuJoCo functions through the Python bindings costs ~10 µs per
step in call overhead alone, more than the physics of free motion; here they are
plain C calls from compiled code, into the very library the bindings loaded.

The functions are looked up in ``libmujoco`` next to the ``mujoco`` package; their
signatures are MuJoCo's public C API (``mujoco.h``): every pointer is passed as an
address (``size_t``), which the x86-64 and AArch64 C calling conventions treat like
a pointer. The compiled loop is not cached on disk: it embeds this process's function
addresses. A test holds it to bit-identical agreement with the same loop written
against the Python bindings.
"""

from __future__ import annotations

import ctypes
import glob
import math
import os
from typing import Any

import mujoco
import numpy as np
from numba import njit

from assemblylearn.control.kernel import (
    FORCE,
    JUMP,
    NONFINITE,
    OK,
    SATURATION,
    SPEED,
    STOP,
    _mat2quat,
    control_step,
    force_exceeds,
    rotvec_of_product,
    stop_condition,
)
from assemblylearn.seam.backend import JOINT_MOVE_SETTLE_S, joint_move_gains
from assemblylearn.seam.record import FailureKind
from assemblylearn.seam.trajectory import min_jerk_profile


def _libmujoco() -> ctypes.CDLL:
    here = os.path.dirname(mujoco.__file__)
    candidates = sorted(glob.glob(os.path.join(here, "libmujoco.so*"))
                        + glob.glob(os.path.join(here, "libmujoco*.dylib")))
    if not candidates:
        raise ImportError(f"libmujoco not found next to the mujoco package in {here}")
    return ctypes.CDLL(candidates[0])


_LIB = _libmujoco()
_P = ctypes.c_size_t  # an address
_I = ctypes.c_int


def _fn(name: str, *argtypes: Any) -> Any:
    f = getattr(_LIB, name)
    f.argtypes = list(argtypes)
    f.restype = None
    return f


_mj_step = _fn("mj_step", _P, _P)
_mj_kinematics = _fn("mj_kinematics", _P, _P)
_mj_com_pos = _fn("mj_comPos", _P, _P)
_mj_crb = _fn("mj_crb", _P, _P)
_mj_factor_m = _fn("mj_factorM", _P, _P)
_mj_com_vel = _fn("mj_comVel", _P, _P)
_mj_rne = _fn("mj_rne", _P, _P, _I, _P)
_mj_jac_site = _fn("mj_jacSite", _P, _P, _P, _P, _I)
_mj_solve_m = _fn("mj_solveM", _P, _P, _P, _P, _I)
_mj_jac_dot = _fn("mj_jacDot", _P, _P, _P, _P, _P, _I)


@njit(cache=True, nogil=True)
def reflexes(i: int, stiff: np.ndarray, sp_pos: np.ndarray, log_x: np.ndarray,
             tau: np.ndarray, dq: np.ndarray, force_limit: float, tau_max: np.ndarray,
             dq_max: np.ndarray, sat_run: np.ndarray, sat_limit: int, log_qpos: np.ndarray,
             max_jump: np.ndarray) -> tuple[int, int]:  # pragma: no cover - compiled
    """The robot's reflexes after step i's command: (code, joint) with code OK if none.

    Estimated force ‖K (x_d − x)‖ above ``force_limit``; a joint's commanded torque at
    its limit for ``sat_limit`` consecutive steps; a joint faster than its limit; a
    non-finite joint state; any joint of the world that moved further in one step than
    ``max_jump`` allows (MuJoCo resets the state when its integration diverges, and a
    part spinning up from a contact impulse is a diverging simulation too).
    """
    for c in range(dq.shape[0]):
        if not (math.isfinite(dq[c]) and math.isfinite(tau[c])):
            return NONFINITE, c
    if i > 0:
        for c in range(max_jump.shape[0]):
            if abs(log_qpos[i, c] - log_qpos[i - 1, c]) > max_jump[c]:
                return JUMP, c
    if force_exceeds(i, i, stiff, sp_pos, log_x, force_limit):
        return FORCE, -1
    for c in range(dq.shape[0]):
        if abs(dq[c]) > dq_max[c]:
            return SPEED, c
        if abs(tau[c]) >= tau_max[c]:
            sat_run[c] += 1
            if sat_run[c] >= sat_limit:
                return SATURATION, c
        else:
            sat_run[c] = 0
    return OK, -1


@njit(cache=False, nogil=True)
def _refresh_model(mc_addr: int, dc_addr: int, q: np.ndarray, dq: np.ndarray, cq: np.ndarray,
                   cdq: np.ndarray, bias_addr: int, jj_addr: int, jr_addr: int, site: int,
                   factor: bool) -> None:  # pragma: no cover - compiled
    """The controller's model at the measured joint state: kinematics, composite inertia
    (and its factorisation when ``factor``), velocities, C q̇ + g into ``bias``, the TCP
    Jacobian into the first six rows of ``jj``."""
    for c in range(7):
        cq[c] = q[c]
        cdq[c] = dq[c]
    _mj_kinematics(mc_addr, dc_addr)
    _mj_com_pos(mc_addr, dc_addr)
    _mj_crb(mc_addr, dc_addr)
    if factor:
        _mj_factor_m(mc_addr, dc_addr)
    _mj_com_vel(mc_addr, dc_addr)
    _mj_rne(mc_addr, dc_addr, 0, bias_addr)
    _mj_jac_site(mc_addr, dc_addr, jj_addr, jr_addr, site)


@njit(cache=False, nogil=True)
def run_steps(k0: int, k1: int, m_addr: int, d_addr: int, mc_addr: int, dc_addr: int,
              site: int, body: int, shaped: bool, q: np.ndarray, dq: np.ndarray,
              cq: np.ndarray, cdq: np.ndarray, jj: np.ndarray, jbinv: np.ndarray,
              bias: np.ndarray, xpos: np.ndarray, xmat: np.ndarray, sp_pos: np.ndarray,
              sp_qinv: np.ndarray, sp_vel: np.ndarray, sp_acc: np.ndarray,
              gains: np.ndarray, q_post: np.ndarray, kn: float, dn: float,
              ctrl: np.ndarray, log_x: np.ndarray, qpos: np.ndarray, log_tau: np.ndarray,
              log_qpos: np.ndarray, log_dq: np.ndarray, stiff: np.ndarray, force_limit: float,
              tau_max: np.ndarray, dq_max: np.ndarray, sat_run: np.ndarray, sat_limit: int,
              max_jump: np.ndarray, stop: np.ndarray
              ) -> tuple[int, int, int]:  # pragma: no cover
    """Steps [k0, k1) until a reflex fires or the plan's stop condition holds: returns
    (code, step, joint), code OK if neither, STOP for the stop condition."""
    jj_addr = jj.ctypes.data
    jr_addr = jj_addr + 3 * jj.shape[1] * 8
    jd_addr = jj_addr + 6 * jj.shape[1] * 8
    jdr_addr = jj_addr + 9 * jj.shape[1] * 8
    jb_addr = jbinv.ctypes.data
    bias_addr = bias.ctypes.data
    xpos_addr = xpos.ctypes.data
    for i in range(k0, k1):
        _refresh_model(mc_addr, dc_addr, q, dq, cq, cdq, bias_addr, jj_addr, jr_addr, site, True)
        _mj_solve_m(mc_addr, dc_addr, jb_addr, jj_addr, 6)
        if shaped:
            _mj_jac_dot(mc_addr, dc_addr, jd_addr, jdr_addr, xpos_addr, body)
        control_step(i, shaped, jj, jbinv, bias, q, dq, xpos, xmat, sp_pos, sp_qinv, sp_vel,
                     sp_acc, gains, q_post, kn, dn, ctrl, log_x, qpos, log_tau, log_qpos,
                     log_dq)
        code, joint = reflexes(i, stiff, sp_pos, log_x, ctrl, dq, force_limit, tau_max,
                               dq_max, sat_run, sat_limit, log_qpos, max_jump)
        if code != OK:
            return code, i, joint
        if stop_condition(i, i, stiff, sp_pos, log_x, stop):
            return STOP, i, -1
        _mj_step(m_addr, d_addr)
    return OK, k1, -1


def run_steps_reference(k0: int, k1: int, m: mujoco.MjModel, d: mujoco.MjData,
                        mc: mujoco.MjModel, dc: mujoco.MjData, site: int, body: int,
                        shaped: bool, q: np.ndarray, dq: np.ndarray, cq: np.ndarray,
                        cdq: np.ndarray, jj: np.ndarray, jbinv: np.ndarray, bias: np.ndarray,
                        xpos: np.ndarray, xmat: np.ndarray, *rest: Any) -> tuple[int, int, int]:
    """``run_steps`` written against the Python bindings: the reference it is tested against."""
    jac = jj[:6]
    law: Any = control_step
    check: Any = reflexes
    law_args, reflex_args, stop = rest[:-8], rest[-8:-1], rest[-1]
    sp_pos, ctrl, log_x, log_qpos = rest[0], rest[8], rest[9], rest[12]
    for i in range(k0, k1):
        cq[:] = q
        cdq[:] = dq
        mujoco.mj_kinematics(mc, dc)
        mujoco.mj_comPos(mc, dc)
        mujoco.mj_crb(mc, dc)
        mujoco.mj_factorM(mc, dc)
        mujoco.mj_comVel(mc, dc)
        mujoco.mj_rne(mc, dc, 0, bias)
        mujoco.mj_jacSite(mc, dc, jj[0:3], jj[3:6], site)
        mujoco.mj_solveM(mc, dc, jbinv, jac)
        if shaped:
            mujoco.mj_jacDot(mc, dc, jj[6:9], jj[9:12], xpos, body)
        law(i, shaped, jj, jbinv, bias, q, dq, xpos, xmat, *law_args)
        code, joint = check(i, reflex_args[0], sp_pos, log_x, ctrl, dq, *reflex_args[1:6],
                               log_qpos, reflex_args[6])
        if code != OK:
            return code, i, joint
        if stop_condition(i, i, reflex_args[0], sp_pos, log_x, stop):
            return STOP, i, -1
        mujoco.mj_step(m, d)
    return OK, k1, -1


@njit(cache=False, nogil=True)
def replay_steps(m_addr: int, d_addr: int, ctrl: np.ndarray, tau_log: np.ndarray
                 ) -> None:  # pragma: no cover - compiled
    """Step the physics with recorded torques, open loop: MuJoCo is deterministic, so from
    the same start state this reproduces the closed-loop run's states exactly."""
    for i in range(tau_log.shape[0]):
        for c in range(ctrl.shape[0]):
            ctrl[c] = tau_log[i, c]
        _mj_step(m_addr, d_addr)


@njit(cache=False, nogil=True)
def gravity_only_steps(m_addr: int, d_addr: int, ctrl: np.ndarray, qfrc_bias: np.ndarray,
                       n: int) -> None:  # pragma: no cover - compiled
    """Step the physics with gravity (and Coriolis) compensation only: no controller."""
    for _ in range(n):
        for c in range(ctrl.shape[0]):
            ctrl[c] = qfrc_bias[c]
        _mj_step(m_addr, d_addr)


@njit(cache=True, nogil=True)
def hand_wrench(i: int, dt: float, xpos: np.ndarray, quat: np.ndarray, vel: np.ndarray,
                in_pos: np.ndarray, in_qinv: np.ndarray, in_vel: np.ndarray, hp: np.ndarray,
                tremor: np.ndarray, state: np.ndarray, out: np.ndarray
                ) -> None:  # pragma: no cover - compiled
    """The simulated hand: a human arm impedance pulling the TCP toward the intended pose.

    hp: [K_t, D_t, K_r, D_r, blocked_m, search_rate_m_s, search_max_m, search_omega,
    psi_amp_rad, goal_z_m, decay_s]; tremor: (3, 3) rows amplitude [N], frequency [Hz],
    phase [rad] per axis; state: [search radius, search phase, turn] carried across steps.
    A person feels a blocked part: while the TCP stays ``blocked_m`` above where the hand
    pushes it, and above ``goal_z``, the hand circles (radius growing at
    ``search_rate``, up to ``search_max``) and turns the part by ``psi_amp`` sin(phase);
    once it moves again the search fades with time constant ``decay_s``.
    out: the wrench on the TCP [N, N·m], shape (6,).
    """
    kt, dtr, kr, drr = hp[0], hp[1], hp[2], hp[3]
    # blocked: pushed past the part by blocked_m and (nearly) not moving along z
    blocked = ((xpos[2] - in_pos[i, 2]) > hp[4] and abs(vel[2]) < 0.005
               and xpos[2] > hp[9] + 1e-3)
    fade = math.exp(-dt / hp[10])
    if blocked:
        state[0] = min(hp[6], state[0] + hp[5] * dt)
        state[1] += hp[7] * dt
        state[2] = hp[8] * math.sin(state[1])
    else:
        state[0] *= fade
        state[2] *= fade
    off_x = state[0] * math.cos(state[1])
    off_y = state[0] * math.sin(state[1])
    psi_off = state[2]
    rot_err = np.empty(3)
    rotvec_of_product(quat, in_qinv[i], rot_err)
    rot_err[2] -= psi_off  # the intent turned about world z by psi_off
    t = i * dt
    target = (in_pos[i, 0] + off_x, in_pos[i, 1] + off_y, in_pos[i, 2])
    for r in range(3):
        trem = tremor[0, r] * math.sin(2.0 * math.pi * tremor[1, r] * t + tremor[2, r])
        out[r] = kt * (target[r] - xpos[r]) + dtr * (in_vel[i, r] - vel[r]) + trem
        out[3 + r] = -kr * rot_err[r] + drr * (in_vel[i, 3 + r] - vel[3 + r])


@njit(cache=False, nogil=True)
def run_guided_steps(k0: int, k1: int, m_addr: int, d_addr: int, mc_addr: int, dc_addr: int,
                     site: int, q: np.ndarray, dq: np.ndarray, cq: np.ndarray, cdq: np.ndarray,
                     jj: np.ndarray, bias: np.ndarray, xpos: np.ndarray, xmat: np.ndarray,
                     in_pos: np.ndarray, in_qinv: np.ndarray, in_vel: np.ndarray,
                     hp: np.ndarray, tremor: np.ndarray, state: np.ndarray,
                     joint_damping: float, dt: float, ctrl: np.ndarray, xfrc: np.ndarray,
                     com: np.ndarray, log_x: np.ndarray, qpos: np.ndarray,
                     log_tau: np.ndarray, log_qpos: np.ndarray, log_dq: np.ndarray,
                     dq_max: np.ndarray, max_jump: np.ndarray
                     ) -> tuple[int, int, int]:  # pragma: no cover - compiled
    """Kinesthetic teaching: the arm in guidance mode (gravity and Coriolis compensation
    from the controller's model, light joint damping, zero Cartesian stiffness), moved by
    ``hand_wrench`` applied at the TCP. Returns (code, step, joint) like ``run_steps``."""
    jj_addr = jj.ctypes.data
    jr_addr = jj_addr + 3 * jj.shape[1] * 8
    bias_addr = bias.ctypes.data
    quat = np.empty(4)
    vel = np.empty(6)
    wrench = np.empty(6)
    for i in range(k0, k1):
        _refresh_model(mc_addr, dc_addr, q, dq, cq, cdq, bias_addr, jj_addr, jr_addr, site, False)
        _mat2quat(xmat, quat)
        for r in range(6):
            s = 0.0
            for c in range(7):
                s += jj[r, c] * dq[c]
            vel[r] = s
        hand_wrench(i, dt, xpos, quat, vel, in_pos, in_qinv, in_vel, hp, tremor, state, wrench)
        # the hand pushes at the TCP; MuJoCo applies xfrc at the body's centre of mass
        lx, ly, lz = xpos[0] - com[0], xpos[1] - com[1], xpos[2] - com[2]
        xfrc[0], xfrc[1], xfrc[2] = wrench[0], wrench[1], wrench[2]
        xfrc[3] = wrench[3] + ly * wrench[2] - lz * wrench[1]
        xfrc[4] = wrench[4] + lz * wrench[0] - lx * wrench[2]
        xfrc[5] = wrench[5] + lx * wrench[1] - ly * wrench[0]
        for c in range(7):
            ctrl[c] = bias[c] - joint_damping * dq[c]
            log_tau[i, c] = ctrl[c]
            log_dq[i, c] = dq[c]
            if not (math.isfinite(dq[c]) and math.isfinite(ctrl[c])):
                return NONFINITE, i, c
        for c in range(qpos.shape[0]):
            log_qpos[i, c] = qpos[c]
        for r in range(3):
            log_x[i, r] = xpos[r]
        for r in range(4):
            log_x[i, 3 + r] = quat[r]
        for c in range(7):
            if abs(dq[c]) > dq_max[c]:
                return SPEED, i, c
        for c in range(max_jump.shape[0]):
            if i > 0 and abs(log_qpos[i, c] - log_qpos[i - 1, c]) > max_jump[c]:
                return JUMP, i, c
        _mj_step(m_addr, d_addr)
    for r in range(6):
        xfrc[r] = 0.0
    return OK, k1, -1


def reflex_kind(code: int, *, scene_joint: bool = False, warned: bool = False) -> FailureKind:
    """The kind of a failure the 1 kHz loop reported by its code (``control.kernel``).

    A force or torque reflex is the robot's safety stop, a joint beyond its speed limit or
    jumping the robot's instability; a non-finite state, a jump of a scene joint (the shaft,
    the installed gear) or one that came with MuJoCo's warnings is the simulation's own
    trouble, which a real arm would not have had.
    """
    if code in (FORCE, SATURATION):
        return FailureKind.SAFETY_STOP
    if code == SPEED or (code == JUMP and not (scene_joint or warned)):
        return FailureKind.INSTABILITY
    return FailureKind.SIMULATION


def joint_move(m: mujoco.MjModel, d: mujoco.MjData, mc: mujoco.MjModel, dc: mujoco.MjData,
               q_goal: np.ndarray, *, duration_s: float, tau_max: np.ndarray) -> None:
    """A minimum-jerk joint path from the arm's joints to ``q_goal`` under joint impedance
    (``seam.backend.joint_move_gains``), then ``JOINT_MOVE_SETTLE_S`` to settle, as the arm's
    joint moves run: the torque is K_q (q_d − q) + D_q (q̇_d − q̇) plus the controller model's
    Coriolis and gravity, saturated at the arm's limits. A plain Python loop on the
    bindings: the moves between trials are short and rare."""
    n_arm = len(q_goal)
    kq, dq_gain = joint_move_gains()
    q0 = d.qpos[:n_arm].copy()
    n = max(2, int(round(duration_s / m.opt.timestep)))
    s, ds, _ = min_jerk_profile(n)
    for k in range(n + int(round(JOINT_MOVE_SETTLE_S / m.opt.timestep))):
        i = min(k, n - 1)
        qd = q0 + s[i] * (q_goal - q0)
        dqd = ds[i] * (q_goal - q0) / duration_s
        q, dq = d.qpos[:n_arm], d.qvel[:n_arm]
        dc.qpos[:n_arm], dc.qvel[:n_arm] = q, dq
        mujoco.mj_forward(mc, dc)
        tau = kq * (qd - q) + dq_gain * (dqd - dq) + dc.qfrc_bias[:n_arm]
        d.ctrl[:n_arm] = np.clip(tau, -tau_max, tau_max)
        mujoco.mj_step(m, d)
