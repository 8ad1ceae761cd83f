"""The synthetic human demonstrator: kinesthetic teaching of the three subtasks in simulation.

A subject guides the gravity-compensated arm (zero Cartesian stiffness) by hand. The
hand is an impedance pulling the TCP toward what the person intends (``sim.hand``);
what is recorded is the robot's measured TCP pose at 1 kHz for the subtask's fixed
recording time, never the intent.

Each subject has a *style* drawn once: speed, how the approach path bows, hand
stiffness and damping, tremor (8–12 Hz, about 0.3 mm), precision. Each demonstration
adds timing variation, a perception error of the shaft location (about 1 mm, 0.5°),
and with probability 0.2 a flaw: a pause, an overshoot and correction, or a re-grasp
wobble. When the gear is blocked the hand searches by feel (circling during insertion,
turning the gear to bring the teeth into phase while pushing). An insertion or push
that does not physically succeed is redone with a new seed, as a person would repeat a
botched demonstration; the redo is noted in the metadata. Which demonstrations were
flawed, and how, is kept under ``metadata["ground_truth"]`` for evaluation only.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from assemblylearn.config import require
from assemblylearn.demos.record import SUBTASKS, Demonstration
from assemblylearn.scenario.scene import GearboxConfig
from assemblylearn.seam import rotations
from assemblylearn.seam.record import TrialRecord
from assemblylearn.seam.trajectory import SetpointTrajectory, min_jerk_profile, slerp
from assemblylearn.sim.hand import HandPlan
from assemblylearn.sim.simulator import Simulator

FloatArray = NDArray[np.float64]
FLAWS = ("pause", "overshoot", "wobble")


@dataclass(frozen=True, kw_only=True)
class TeacherConfig:
    """The synthetic teacher's defaults (docs/design.md: "The synthetic human demonstrator")."""

    approach_recording_s: float = 5.0
    insert_recording_s: float = 4.0
    push_recording_s: float = 8.0
    flaw_probability: float = 0.2
    perception_sigma_m: float = 0.001
    perception_sigma_psi_deg: float = 0.5
    tremor_amplitude_m: tuple[float, float] = (0.0002, 0.0004)
    tremor_hz: tuple[float, float] = (8.0, 12.0)
    motion_fraction: tuple[float, float] = (0.55, 0.8)  # of the recording time, per subject
    timing_jitter: float = 0.08  # per demonstration, relative
    hand_stiffness_n_per_m: tuple[float, float] = (350.0, 600.0)
    hand_damping_ratio: tuple[float, float] = (0.6, 0.9)
    hand_stiffness_nm_per_rad: tuple[float, float] = (8.0, 15.0)
    approach_bow_m: float = 0.03  # sd of the approach path's sideways bow, per subject
    approach_height_m: float = 0.030
    insert_engagement_m: tuple[float, float] = (0.009, 0.012)
    push_force_n: tuple[float, float] = (12.0, 20.0)
    push_wiggle_deg: tuple[float, float] = (8.0, 12.0)
    push_wiggle_hz: tuple[float, float] = (0.7, 1.2)
    start_placement_sigma_m: float = 0.0015  # where the previous subtask left the gear
    max_attempts: int = 8

    def __post_init__(self) -> None:
        require(0 <= self.flaw_probability <= 1, "teacher.flaw_probability must be in [0, 1]")
        require(self.max_attempts >= 1, "teacher.max_attempts must be >= 1")
        for name in ("approach_recording_s", "insert_recording_s", "push_recording_s"):
            require(getattr(self, name) >= 1.0, f"teacher.{name} must be >= 1 s")

    def recording_s(self, subtask: str) -> float:
        return float(getattr(self, f"{subtask}_recording_s"))


@dataclass(frozen=True, kw_only=True)
class SubjectStyle:
    """How one subject teaches (drawn once per subject)."""

    motion_fraction: float
    bow_m: tuple[float, float]  # sideways (perpendicular to the path, horizontal), up
    hand_stiffness_n_per_m: float
    hand_damping_ratio: float
    hand_stiffness_nm_per_rad: float
    tremor_amplitude_m: float
    tremor_hz: tuple[float, float, float]
    precision: float  # scales the perception error: < 1 careful, > 1 sloppy
    hover_m: float  # how high above the shaft this subject ends the approach, offset
    push_force_n: float
    push_wiggle_deg: float
    push_wiggle_hz: float


def sample_style(cfg: TeacherConfig, rng: np.random.Generator) -> SubjectStyle:
    u = rng.uniform
    return SubjectStyle(
        motion_fraction=float(u(*cfg.motion_fraction)),
        bow_m=(float(rng.normal(0, cfg.approach_bow_m)), float(abs(rng.normal(0, 0.02)))),
        hand_stiffness_n_per_m=float(u(*cfg.hand_stiffness_n_per_m)),
        hand_damping_ratio=float(u(*cfg.hand_damping_ratio)),
        hand_stiffness_nm_per_rad=float(u(*cfg.hand_stiffness_nm_per_rad)),
        tremor_amplitude_m=float(u(*cfg.tremor_amplitude_m)),
        tremor_hz=(float(u(*cfg.tremor_hz)), float(u(*cfg.tremor_hz)), float(u(*cfg.tremor_hz))),
        precision=float(u(0.6, 1.4)),
        hover_m=float(rng.normal(0, 0.004)),
        push_force_n=float(u(*cfg.push_force_n)),
        push_wiggle_deg=float(u(*cfg.push_wiggle_deg)),
        push_wiggle_hz=float(u(*cfg.push_wiggle_hz)),
    )


def _time_profile(t: FloatArray, t0: float, duration: float, warp: float,
                  pause: tuple[float, float] | None) -> FloatArray:
    """Progress s(t) in [0, 1]: minimum jerk over [t0, t0 + duration], gently time-warped,
    optionally stalled for pause = (fraction of the motion, seconds)."""
    te = t - t0
    if pause is not None:
        tp, dur = pause[0] * duration, pause[1]
        te = np.where(te < tp, te, np.where(te < tp + dur, tp, te - dur))
    tau = np.clip(te / duration, 0.0, 1.0)
    tau = tau + warp * np.sin(np.pi * tau) / np.pi  # monotone for |warp| < 1
    n = 2001
    s_tab, _, _ = min_jerk_profile(n)
    return np.interp(tau, np.linspace(0, 1, n), s_tab)


def _intent(sim: Simulator, subtask: str, style: SubjectStyle, cfg: TeacherConfig,
            rng: np.random.Generator, flaw: str | None, p0: FloatArray, q0: FloatArray
            ) -> tuple[SetpointTrajectory, dict[str, Any], dict[str, float]]:
    """The person's intended pose over the recording time, and what went into it."""
    dt = sim.dt_s
    rec_s = cfg.recording_s(subtask)
    t: FloatArray = np.arange(round(rec_s / dt) + 1, dtype=np.float64) * dt
    sig = cfg.perception_sigma_m * style.precision
    perc = rng.normal(0, sig, size=2)
    perc_psi = math.radians(rng.normal(0, cfg.perception_sigma_psi_deg * style.precision))
    truth: dict[str, Any] = {"flaw": flaw, "perception_error_m": perc.tolist(),
                             "perception_error_psi_rad": perc_psi}
    extra: dict[str, float] = {}
    if subtask == "approach":
        p1, q1 = sim.shaft_top_pose(height_m=cfg.approach_height_m + style.hover_m,
                                    dx_m=perc[0], dy_m=perc[1], dpsi_rad=perc_psi)
    elif subtask == "insert":
        depth = rng.uniform(*cfg.insert_engagement_m)
        p1, q1 = sim.shaft_top_pose(height_m=-depth, dx_m=perc[0], dy_m=perc[1],
                                    dpsi_rad=perc_psi)
        extra["goal_z_m"] = float(p1[2])
    else:
        press = style.push_force_n / style.hand_stiffness_n_per_m
        p1, q1 = sim.shaft_top_pose(height_m=-sim.seat_below_top_m - press,
                                    dx_m=perc[0] * 0.3, dy_m=perc[1] * 0.3)
        q1 = q0  # pushing keeps the orientation the gear has on the shaft
        extra["goal_z_m"] = sim.geometry.seat_z_m
    speed = style.motion_fraction * rng.uniform(1 - cfg.timing_jitter, 1 + cfg.timing_jitter)
    t0 = rng.uniform(0.1, 0.3)  # reaction time before the hand starts moving
    duration = min(speed * rec_s, rec_s - t0 - 0.3)
    pause = None
    if flaw == "pause":
        pause = (float(rng.uniform(0.35, 0.6)), float(rng.uniform(0.5, 0.9)))
        duration = min(duration, rec_s - t0 - pause[1] - 0.2)
        truth["pause"] = {"at_fraction": pause[0], "seconds": pause[1]}
    s = _time_profile(t, t0, duration, float(rng.uniform(-0.1, 0.1)), pause)
    delta = p1 - p0
    if flaw == "overshoot":
        # go past the goal along the motion's main direction, then come back
        direction = delta / max(float(np.linalg.norm(delta)), 1e-9)
        over = float(rng.uniform(0.006, 0.010))
        s_over = _time_profile(t, t0, 0.7 * duration, 0.0, None)
        s_back = _time_profile(t, t0 + 0.7 * duration, 0.3 * duration, 0.0, None)
        pos = p0 + np.outer(s_over, delta + over * direction) - np.outer(s_back, over * direction)
        truth["overshoot_m"] = over
    else:
        pos = p0 + np.outer(s, delta)
    if subtask == "approach":
        horiz = np.array([-delta[1], delta[0], 0.0])
        horiz /= max(np.linalg.norm(horiz), 1e-9)
        bump = 4 * s * (1 - s)
        pos = pos + np.outer(bump, style.bow_m[0] * horiz + np.array([0, 0, style.bow_m[1]]))
    quat = slerp(q0, q1, s)
    if flaw == "wobble":
        # a re-grasp: the hand lets go a little and catches the arm again
        tw = t0 + float(rng.uniform(0.2, 0.7)) * duration
        width = float(rng.uniform(0.8, 1.2))
        f = float(rng.uniform(1.5, 2.5))
        amp = float(rng.uniform(0.003, 0.005))
        env = np.where((t > tw) & (t < tw + width), np.sin(np.pi * (t - tw) / width) ** 2, 0.0)
        pos = pos + np.stack([amp * env * np.sin(2 * np.pi * f * t),
                              amp * env * np.cos(2 * np.pi * f * t), 0.3 * amp * env], axis=1)
        rz = np.zeros((t.size, 3))
        rz[:, 2] = math.radians(2.0) * env * np.sin(2 * np.pi * f * t)
        quat = rotations.quat_multiply(rotations.quat_from_rotvec(rz), quat)
        truth["wobble"] = {"at_s": tw, "seconds": width, "hz": f, "amplitude_m": amp}
    return SetpointTrajectory.from_samples(pos, quat, dt), truth, extra


def _start_pose(sim: Simulator, subtask: str, cfg: TeacherConfig, rng: np.random.Generator
                ) -> tuple[FloatArray, FloatArray]:
    """Where the gear is when this subtask's demonstration starts."""
    if subtask == "approach":
        sim.reset()
        return sim.tcp_pose()
    sd = cfg.start_placement_sigma_m
    if subtask == "insert":
        p, q = sim.shaft_top_pose(height_m=cfg.approach_height_m + rng.normal(0, sd),
                                  dx_m=rng.normal(0, sd), dy_m=rng.normal(0, sd),
                                  dpsi_rad=math.radians(rng.normal(0, 1.0)))
    else:
        p, q = sim.shaft_top_pose(height_m=-0.010 + rng.normal(0, 0.001))
    sim.place_tcp(p, q)
    return sim.tcp_pose()


def _hand_plan(sim: Simulator, subtask: str, style: SubjectStyle, intent: SetpointTrajectory,
               extra: dict[str, float], rng: np.random.Generator) -> HandPlan:
    k = style.hand_stiffness_n_per_m * (_precision_stiffening(sim) if subtask == "insert" else 1.0)
    mass = 5.0  # the guided arm's apparent mass at the gearbox, about [kg]
    omega = 2 * np.pi * np.array(style.tremor_hz)
    # a tremor force that moves the arm by about the style's amplitude at its frequency
    tremor = np.stack([style.tremor_amplitude_m * (mass * omega**2 + k)
                       * rng.uniform(0.7, 1.3, size=3), np.array(style.tremor_hz),
                       rng.uniform(0, 2 * np.pi, size=3)])
    common: dict[str, Any] = {
        "subtask": subtask, "setpoint": intent, "stiffness_n_per_m": k,
        "damping_ns_per_m": 2 * style.hand_damping_ratio * math.sqrt(k * mass),
        "stiffness_nm_per_rad": style.hand_stiffness_nm_per_rad,
        "damping_nms_per_rad": 2 * 0.8 * math.sqrt(style.hand_stiffness_nm_per_rad * 0.15),
        "tremor": tremor,
    }
    if subtask == "approach":
        return HandPlan(goal="reach", search_max_m=0.0, search_psi_rad=0.0, **common)
    if subtask == "insert":
        return HandPlan(goal="engage", engagement_m=0.005, blocked_m=0.004,
                        search_rate_m_s=_search_rate(sim), search_max_m=0.0035,
                        search_omega_rad_s=2 * np.pi * 1.2, search_psi_rad=math.radians(2.0),
                        goal_z_m=extra["goal_z_m"], **common)
    # the push turns the part to bring its teeth into mesh; a task without a partner has
    # none, and a keyed part turned in its slot jams
    turn = math.radians(style.push_wiggle_deg) if sim.has_partner else 0.0
    return HandPlan(goal="seat", blocked_m=0.004, search_rate_m_s=0.0, search_max_m=0.0,
                    search_omega_rad_s=2 * np.pi * style.push_wiggle_hz, search_psi_rad=turn,
                    goal_z_m=extra["goal_z_m"], **common)


# the circling search's radial speed at the gearbox, whose hole captures 3.3 mm: 1.7 mm per
# turn at 1.2 Hz, half the capture radius
SEARCH_RATE_M_S = 0.002
GEARBOX_CAPTURE_M = GearboxConfig().capture_radius_m  # the scene's one definition


def _search_rate(sim: Simulator) -> float:
    """How fast the hand's circle widens: the gearbox's, or for a task of meshes as much
    slower as its measured capture radius is smaller (so the turns stay as close)."""
    if sim.cfg.task is None:
        return SEARCH_RATE_M_S
    return SEARCH_RATE_M_S * min(1.0, sim.geometry.capture_radius_m / GEARBOX_CAPTURE_M)


def _precision_stiffening(sim: Simulator) -> float:
    """How much stiffer a person holds the arm for an insertion tighter than the gearbox's:
    people co-contract for a fine fit (their hand's stiffness rises two- to threefold), and
    against the arm's joint friction a soft hand cannot place a part to within a narrow
    capture. The square root of the capture radii's ratio, up to 3; 1 for the gearbox."""
    if sim.cfg.task is None:
        return 1.0
    ratio = GEARBOX_CAPTURE_M / max(sim.geometry.capture_radius_m, 1e-4)
    return min(3.0, max(1.0, math.sqrt(ratio)))


def draw_flaw(cfg: TeacherConfig, seq: np.random.SeedSequence) -> str | None:
    """Whether (probability ``flaw_probability``) and how this demonstration is flawed."""
    rng = np.random.default_rng(seq)
    return str(rng.choice(FLAWS)) if rng.random() < cfg.flaw_probability else None


def demonstrate(sim: Simulator, subject: str, subtask: str, style: SubjectStyle,
                cfg: TeacherConfig, seed: int) -> tuple[Demonstration, TrialRecord]:
    """One demonstration of ``subtask`` (redone until it physically succeeds)."""
    if subtask not in SUBTASKS:
        raise ValueError(f"subtask must be one of {SUBTASKS}, got {subtask!r}")
    ss = np.random.SeedSequence(seed)
    flaw = draw_flaw(cfg, ss.spawn(1)[0])
    redo_reasons: list[str] = []
    for child in ss.spawn(cfg.max_attempts):
        rng = np.random.default_rng(child)
        p0, q0 = _start_pose(sim, subtask, cfg, rng)
        intent, truth, extra = _intent(sim, subtask, style, cfg, rng, flaw, p0, q0)
        rec = sim.run_guided(_hand_plan(sim, subtask, style, intent, extra, rng))
        if rec.succeeded and rec.t.size == intent.n_samples:
            break
        redo_reasons.append(rec.reason)
    else:
        raise RuntimeError(f"subject {subject}: {subtask} failed {cfg.max_attempts} times; "
                           f"last: {redo_reasons[-1]}")
    lay = sim.layout
    demo = Demonstration(
        subject=subject, subtask=subtask, t=rec.t, pos=rec.x_pos, quat=_unit(rec.x_quat),
        rate_hz=1.0 / sim.dt_s, provenance="simulated-teacher",  # evaluation.synth.SYNTH_PROVENANCE
        layout={"x_m": lay.x_m, "y_m": lay.y_m, "psi_rad": lay.psi_rad,
                "tooth_phase_rad": lay.tooth_phase_rad},
        metadata={"redos": len(redo_reasons), "redo_reasons": redo_reasons, "seed": int(seed),
                  "ground_truth": {**truth, "style": asdict(style), "attempt": len(redo_reasons),
                                   "final_state": rec.truth.final if rec.truth else {}}})
    return demo, rec


def _unit(quat: FloatArray) -> FloatArray:
    out: FloatArray = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    return out
