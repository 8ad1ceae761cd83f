"""The Franka Emika Panda: published kinematic, limit and inertial facts, and its MJCF.

Sources of the numbers (all public; nothing is downloaded):

* Kinematics: Franka's modified (Craig) Denavit–Hartenberg table from the
  "Robot and interface specifications" page of the FCI documentation; flange 0.107 m
  beyond joint 7.
* Limits: joint position and velocity limits and torque limits (87 N·m joints 1–4,
  12 N·m joints 5–7) from the same page.
* Inertial parameters: ``franka_description/robots/common/inertial.yaml`` as
  published in franka_ros (also used by MuJoCo Menagerie's Panda). Franka Hand:
  0.73 kg from its datasheet, centre of mass and inertia as in Menagerie.
* Armature 0.1 kg·m² per joint: Franka does not publish reflected rotor inertia;
  0.1 is MuJoCo Menagerie's value for this arm, and it is part of the controller's
  model too (the real arm's identified model includes the rotors).

The MJCF is generated from these tables: body ``i`` sits at
``(a, 0, 0) + RotX(alpha) (0, 0, d)`` in its parent with orientation ``RotX(alpha)``
and turns about its own z axis, which reproduces the modified-DH transform
``RotX(alpha) TransX(a) RotZ(q) TransZ(d)`` exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from assemblylearn.config import require

N_JOINTS = 7

# (a_{i-1} [m], d_i [m], alpha_{i-1} [rad]) for joints 1..7, then the flange.
DH_MODIFIED: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.0, 0.316, math.pi / 2),
    (0.0825, 0.0, math.pi / 2),
    (-0.0825, 0.384, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.088, 0.0, math.pi / 2),
)
FLANGE_D_M = 0.107

Q_MIN_RAD = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_MAX_RAD = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
DQ_MAX_RAD_S = np.array([2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100])
TAU_MAX_NM = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])

# The "ready" pose of Franka's examples: flange above the table, tool pointing down.
Q_READY_RAD = np.array([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])

# inertial.yaml of franka_description: mass [kg], centre of mass in the link frame [m],
# inertia about the centre of mass (ixx, iyy, izz, ixy, ixz, iyz) [kg·m²].
LINK_INERTIALS: tuple[tuple[float, tuple[float, float, float],
                            tuple[float, float, float, float, float, float]], ...] = (
    (4.970684, (3.875e-03, 2.081e-03, -4.762e-02),
     (7.0337e-01, 7.0661e-01, 9.1170e-03, -1.3900e-04, 6.7720e-03, 1.9169e-02)),
    (0.646926, (-3.141e-03, -2.872e-02, 3.495e-03),
     (7.9620e-03, 2.8110e-02, 2.5995e-02, -3.9250e-03, 1.0254e-02, 7.0400e-04)),
    (3.228604, (2.7518e-02, 3.9252e-02, -6.6502e-02),
     (3.7242e-02, 3.6155e-02, 1.0830e-02, -4.7610e-03, -1.1396e-02, -1.2805e-02)),
    (3.587895, (-5.317e-02, 1.04419e-01, 2.7454e-02),
     (2.5853e-02, 1.9552e-02, 2.8323e-02, 7.7960e-03, -1.3320e-03, 8.6410e-03)),
    (1.225946, (-1.1953e-02, 4.1065e-02, -3.8437e-02),
     (3.5549e-02, 2.9474e-02, 8.6270e-03, -2.1170e-03, -4.0370e-03, 2.2900e-04)),
    (1.666555, (6.0149e-02, -1.4117e-02, -1.0517e-02),
     (1.9640e-03, 4.3540e-03, 5.4330e-03, 1.0900e-04, -1.1580e-03, 3.4100e-04)),
    (0.735522, (1.0517e-02, -4.252e-03, 6.1597e-02),
     (1.2516e-02, 1.0027e-02, 4.8150e-03, -4.2800e-04, -1.1960e-03, -7.4100e-04)),
)
LINK0_INERTIAL = (0.629769, (-4.1018e-02, -1.4e-04, 4.9974e-02),
                  (3.15e-03, 3.88e-03, 4.285e-03, 8.2904e-07, 1.5e-04, 8.2299e-06))
HAND_MASS_KG = 0.73
HAND_COM_M = (-0.01, 0.0, 0.03)
HAND_DIAGINERTIA = (0.001, 0.0025, 0.0017)
HAND_YAW_RAD = -math.pi / 4  # the Franka Hand is mounted turned -45° about the flange z axis
ARMATURE_KG_M2 = 0.1
# The Franka Research 3 (FR3), which libfranka >= 0.10 serves. Its kinematics are the
# Panda's (the same modified-DH table and flange); its joint position limits and speed limits
# are those of the FCI documentation's FR3 page, torque limits as the Panda's. Its link
# inertials are franka_description's (its fr3 model; centre of mass, principal axes as a
# quaternion wxyz, principal moments), in the same DH link frames.
FR3_Q_MIN_RAD = np.array([-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159])
FR3_Q_MAX_RAD = np.array([2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159])
FR3_DQ_MAX_RAD_S = np.array([2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26])
FR3_LINK_INERTIALS: tuple[tuple[float, tuple[float, float, float], tuple[float, float, float, float],
                                tuple[float, float, float]], ...] = (
    (2.92747, (4.128e-07, -0.0181251, -0.0386036), (0.998098, -0.0605364, 0.00380499, 0.0110109),
     (0.0239286, 0.0227246, 0.00610634)),
    (2.93554, (0.00318289, -0.0743222, 0.00881461), (0.502599, 0.584437, -0.465998, 0.434366),
     (0.0629567, 0.0411924, 0.0246371)),
    (2.2449, (0.0407016, -0.00482006, -0.0289731), (0.921025, -0.244161, 0.155272, 0.260745),
     (0.0267409, 0.0189869, 0.0171587)),
    (2.6156, (-0.0459101, 0.0630493, -0.00851879), (0.438018, 0.803311, 0.00937812, 0.403414),
     (0.05139, 0.0372717, 0.0160047)),
    (2.32712, (-0.00160396, 0.0292536, -0.0972966), (0.919031, 0.125604, 0.0751531, -0.366003),
     (0.0579335, 0.0449144, 0.0130634)),
    (1.81704, (0.0597131, -0.0410295, -0.0101693), (0.621301, 0.552665, 0.510011, 0.220081),
     (0.0175039, 0.0161123, 0.00193529)),
    (0.627143, (0.00452258, 0.00862619, -0.0161633), (0.727579, 0.0978688, -0.24906, 0.63168),
     (0.000223836, 0.000223642, 5.64132e-07)),
)


@dataclass(frozen=True)
class ArmSpec:
    """One arm's facts: joint limits [rad, rad/s, N·m] and each link's inertial as MJCF
    attributes (``mass``, ``pos`` and either ``fullinertia`` or ``quat`` + ``diaginertia``)."""

    name: str
    q_min_rad: np.ndarray
    q_max_rad: np.ndarray
    dq_max_rad_s: np.ndarray
    tau_max_nm: np.ndarray
    link_inertials: tuple[str, ...]


def _full(mass: float, com: tuple[float, ...], inertia: tuple[float, ...]) -> str:
    return f'mass="{mass}" pos="{_fmt(com)}" fullinertia="{_fmt(inertia)}"'


def _principal(mass: float, com: tuple[float, ...], quat: tuple[float, ...],
               diag: tuple[float, ...]) -> str:
    return f'mass="{mass}" pos="{_fmt(com)}" quat="{_fmt(quat)}" diaginertia="{_fmt(diag)}"'


ARMS: dict[str, ArmSpec] = {}


def arm_spec(name: str) -> ArmSpec:
    """The arm called ``name`` (``panda`` or ``fr3``)."""
    if not ARMS:
        ARMS["panda"] = ArmSpec("panda", Q_MIN_RAD, Q_MAX_RAD, DQ_MAX_RAD_S, TAU_MAX_NM,
                                tuple(_full(*li) for li in LINK_INERTIALS))
        ARMS["fr3"] = ArmSpec("fr3", FR3_Q_MIN_RAD, FR3_Q_MAX_RAD, FR3_DQ_MAX_RAD_S, TAU_MAX_NM,
                              tuple(_principal(*li) for li in FR3_LINK_INERTIALS))
    if name not in ARMS:
        raise ValueError(f"robot must be one of {sorted(ARMS)}, got {name!r}")
    return ARMS[name]


# MuJoCo models dry friction as a soft constraint that lets a joint creep under torques
# below the friction; the stiffest stable reference keeps the creep negligible.
DRY_FRICTION = 'solreffriction="0.002 1" solimpfriction="0.99 0.999 0.001"'


@dataclass(frozen=True, kw_only=True)
class PandaConfig:
    """What differs between the simulated truth and the controller's model of the arm.

    frictionloss_nm: dry joint friction per joint [N·m] (truth only, unknown to control).
    damping_nms: viscous joint friction per joint [N·m·s/rad] (truth only).
    tcp_offset_m: TCP distance beyond the flange along its z axis [m]; at the gear's
        bottom face for the gearbox scene.
    robot: ``panda`` or ``fr3`` (``arm_spec``): the same kinematics, their own limits and
        link inertials.
    """

    frictionloss_nm: float = 0.0
    damping_nms: float = 0.0
    tcp_offset_m: float = 0.11
    armature_kg_m2: float = ARMATURE_KG_M2
    robot: str = "panda"

    @property
    def arm(self) -> ArmSpec:
        return arm_spec(self.robot)

    def __post_init__(self) -> None:
        require(self.frictionloss_nm >= 0, f"frictionloss_nm must be >= 0, got {self.frictionloss_nm}")
        require(self.damping_nms >= 0, f"damping_nms must be >= 0, got {self.damping_nms}")
        require(0 < self.tcp_offset_m < 0.5, f"tcp_offset_m must be in (0, 0.5), got {self.tcp_offset_m}")
        require(self.armature_kg_m2 >= 0, f"armature_kg_m2 must be >= 0, got {self.armature_kg_m2}")
        require(self.robot in ("panda", "fr3"), f"robot must be 'panda' or 'fr3', got {self.robot!r}")


def _fmt(values: object) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)  # type: ignore[attr-defined]


def _rotx_quat(alpha: float) -> tuple[float, float, float, float]:
    return (math.cos(alpha / 2), math.sin(alpha / 2), 0.0, 0.0)


def _link_visual(child_pos: tuple[float, float, float]) -> str:
    """A capsule from the link origin to the next joint's origin, for rendering only."""
    length = math.sqrt(sum(c * c for c in child_pos))
    if length < 1e-6:
        return '<geom class="panda_visual" type="sphere" size="0.06"/>'
    return (f'<geom class="panda_visual" type="capsule" size="0.055" '
            f'fromto="0 0 0 {_fmt(child_pos)}"/>')


def panda_mjcf_body(cfg: PandaConfig, *, tool_xml: str = "", prefix: str = "") -> str:
    """The arm as an MJCF ``<body>`` tree (link0 … hand), with ``tool_xml`` inside the hand.

    Joints are named ``{prefix}joint1..7``; the hand body ``{prefix}hand`` carries the
    ``{prefix}tcp`` site (z axis pointing out of the hand, along the flange z axis).
    """
    parts: list[str] = []
    m0, c0, i0 = LINK0_INERTIAL
    parts.append(f'<body name="{prefix}link0">')
    parts.append(f'<inertial mass="{m0}" pos="{_fmt(c0)}" fullinertia="{_fmt(i0)}"/>')
    parts.append('<geom class="panda_visual" type="cylinder" size="0.07 0.07" pos="0 0 0.07"/>')
    poses = []
    for a, d, alpha in DH_MODIFIED:
        pos = (a, -math.sin(alpha) * d, math.cos(alpha) * d)
        poses.append((pos, _rotx_quat(alpha)))
    arm = cfg.arm
    for i in range(N_JOINTS):
        pos, quat = poses[i]
        child_pos = poses[i + 1][0] if i + 1 < N_JOINTS else (0.0, 0.0, FLANGE_D_M)
        parts.append(f'<body name="{prefix}link{i + 1}" pos="{_fmt(pos)}" quat="{_fmt(quat)}">')
        parts.append(f"<inertial {arm.link_inertials[i]}/>")
        parts.append(
            f'<joint name="{prefix}joint{i + 1}" axis="0 0 1" '
            f'range="{arm.q_min_rad[i]:.6g} {arm.q_max_rad[i]:.6g}" armature="{cfg.armature_kg_m2:.6g}" '
            f'frictionloss="{cfg.frictionloss_nm:.6g}" damping="{cfg.damping_nms:.6g}" '
            f'{DRY_FRICTION}/>'
        )
        parts.append(_link_visual(child_pos))
    hq = (math.cos(HAND_YAW_RAD / 2), 0.0, 0.0, math.sin(HAND_YAW_RAD / 2))
    parts.append(f'<body name="{prefix}hand" pos="0 0 {FLANGE_D_M}" quat="{_fmt(hq)}">')
    parts.append(f'<inertial mass="{HAND_MASS_KG}" pos="{_fmt(HAND_COM_M)}" '
                 f'diaginertia="{_fmt(HAND_DIAGINERTIA)}"/>')
    parts.append('<geom class="panda_visual" type="box" size="0.03 0.1 0.025" pos="0 0 0.033"/>')
    parts.append('<geom class="panda_visual" type="box" size="0.01 0.01 0.025" pos="0 0.04 0.08"/>')
    parts.append('<geom class="panda_visual" type="box" size="0.01 0.01 0.025" pos="0 -0.04 0.08"/>')
    parts.append(f'<site name="{prefix}tcp" pos="0 0 {cfg.tcp_offset_m}" size="0.004"/>')
    parts.append(tool_xml)
    parts.append("</body>" * (N_JOINTS + 2))
    return "\n".join(parts)


def panda_defaults_xml() -> str:
    """The ``<default>`` classes the arm's bodies use."""
    return (
        '<default class="panda_visual">'
        '<geom contype="0" conaffinity="0" group="1" rgba="0.92 0.92 0.92 1" density="0"/>'
        "</default>"
    )


def panda_actuators_xml(prefix: str = "") -> str:
    """Torque ``motor`` actuators, one per joint, limited to the published torque limits."""
    rows = [
        f'<motor name="{prefix}tau{i + 1}" joint="{prefix}joint{i + 1}" '
        f'ctrlrange="{-TAU_MAX_NM[i]:.6g} {TAU_MAX_NM[i]:.6g}" ctrllimited="true"/>'
        for i in range(N_JOINTS)
    ]
    return "<actuator>" + "".join(rows) + "</actuator>"


def panda_model_xml(cfg: PandaConfig, *, tool_xml: str = "", timestep_s: float = 0.001) -> str:
    """A complete MJCF document of the arm alone (no scene), e.g. for kinematics tests."""
    return (
        '<mujoco model="panda"><compiler angle="radian" autolimits="true"/>'
        f'<option timestep="{timestep_s}" integrator="implicitfast"/>'
        f"<default>{panda_defaults_xml()}</default>"
        f"<worldbody>{panda_mjcf_body(cfg, tool_xml=tool_xml)}</worldbody>"
        f"{panda_actuators_xml()}</mujoco>"
    )
