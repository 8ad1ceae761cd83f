"""The ``gearbox`` scene: square shaft on a bearing, gear in the hand, installed gear.

Frames. The robot base is the world origin on the table (z up). The gearbox frame G
sits on the housing's top face at the layout's (x, y) and is turned by the layout's
psi about z. In G the shaft axis is the z axis and the installed gear's axis is at
(0, centre distance, 0). Heights in G: the shoulder's top (where the gear seats) is
at ``seat_z``; the shaft's top at ``seat_z + shaft.length_m``.

The gear to assemble is a child body of the hand whose origin is the TCP: its bottom
face centre, with z pointing up out of the gear when the tool points down.

Solids. Every part is a solid: the gear to assemble is its hub (the square hole's
walls, their entry chamfers and the hub's bottom), a web from the hub to the root circle
and 30 teeth around it; the installed gear is the same teeth around a solid web. The shaft
is a box body under a tip that is one exact square frustum (its 45° chamfers), on a square
shoulder; the housing is a box. The hub, shaft, shoulder and housing are boxes, so most
contacts are MuJoCo's analytic box-box ones.

Teeth (``GearConfig.tooth_model``). ``pin`` (the default): each tooth a round pin along
the axis, as wide as the tooth on the pitch circle and reaching the tip circle (cylinders
on the gear to assemble: flat end lands, which rest on an edge as a tooth's do; capsules
on the installed gear: round tops that lead a pin into the gap, as chamfered tooth ends
would), around round webs out to the root circle. ``prism``: each tooth a tapered,
end-chamfered convex mesh whose flanks run on below the root circle, so that together they
are the rim, around webs of sector boxes. Both mesh, turn together without jamming and
stop a gear on the shaft's top alike (tests), and the pins cost the push ~20 % fewer
instructions per step (``assemblylearn bench sim`` measures both side by side). Between
the root circle and the pins' inner edge (1.8 mm) the pin rim is empty, but no part can
pass there: a shaft face under that band has the pins within 14.6° of its normal over the
shaft's top (a test descends onto it at half a pitch of phases), and the other gear's
pins, 2.7 mm across, do not fit a 1.8 mm band.

Collisions (contype / conaffinity): every geom of the gear in the hand (contype
``GEAR_BIT``) collides with every geom of the gearbox (conaffinity ``GEAR_BIT``): the
shaft's tip, body and shoulder, the installed gear's teeth and web, the housing.
Nothing is filtered but pairs that cannot touch because they are parts of one rigid
body (the gearbox's own geoms, the gear's own pieces; the arm reaches none of them) and
one redundant pair: the hole's entry chamfers (``ENTRY_BIT``) collide with the shaft's
tip only. A chamfer's upper edge is the wall's lower edge and its lower edge the hub
base's, so whatever else touches a chamfer (the shaft's sides, the shoulder) touches the
wall or the base at the same place; colliding both doubled those contacts on a seated
gear (1.7 more per step, 20 % more solver work in a push).
"""

from __future__ import annotations

import math

import mujoco

from assemblylearn.robot.panda import (
    PandaConfig,
    panda_actuators_xml,
    panda_defaults_xml,
    panda_mjcf_body,
)
from assemblylearn.scenario.layout import Layout
from assemblylearn.scenario.scene import WEB_ARC_SEGMENTS, GearboxConfig
from assemblylearn.scenario.sim import SimConfig
from assemblylearn.sim import geometry

# MuJoCo's dry friction is a soft constraint: below the friction torque a joint still
# creeps at a speed set by its inertia and the constraint's stiffness (with MuJoCo's
# defaults a 1.5e-4 kg·m² hinge with 0.5 N·m friction turned 20°/s under 0.1 N·m).
# The arm's joints use DRY_FRICTION (the stiffest settings). On the gearbox's light
# hinges its near-hard impedance (0.99-0.999) held them in a limit cycle (the installed
# gear turned ±0.5 rad/s, flipping every few steps, for ever); with MuJoCo's default
# impedance, the 2 ms time constant and the installed gear's train inertia (0.02 kg·m²)
# they come to rest, and creep 0.15°/s (installed gear) and 0.03°/s (shaft) under half
# their friction torque.
SCENE_DRY_FRICTION = 'solreffriction="0.002 1" solimpfriction="0.9 0.95 0.001"'


GEAR_BIT = 2
ENTRY_BIT = 4  # the hole's entry chamfers: they meet the shaft's tip and nothing else


def _f(values: object) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)  # type: ignore[attr-defined]


def _teeth_ring(cfg: GearboxConfig, prefix: str, leading_end: str) -> tuple[list[str], str]:
    """The teeth (mesh assets for prisms, none for pins) and the geoms of the ring (XML).

    The ring goes into a welded body of its own (the installed gear's web too): MuJoCo's
    midphase walks each pair of bodies' trees of geom boxes, and with the ring apart from
    the hub and web the walks are a quarter shorter (callgrind, the scripted insertion and
    push: 63 instead of 88 thousand instructions per step in the walk, 3 % in all).
    """
    g = cfg.gear
    assets: list[str] = []
    geoms: list[str] = []
    if g.tooth_model == "pin":
        rho, h, r_c = g.pin_radius_m, g.thickness_m, g.pin_centre_radius_m
        # the gear to assemble: cylinders, whose flat ends (the teeth's end lands) rest on
        # an edge as a real tooth's do; the installed gear: capsules, whose round tops
        # lead the new gear's pins into the gaps as its teeth's chamfered ends would
        kind, half = ("capsule", h / 2 - rho) if leading_end == "top" else ("cylinder", h / 2)
        for k in range(g.n_teeth):
            x, y = _about_z(k * g.pitch_angle_rad, r_c, 0.0)
            geoms.append(f'<geom name="{prefix}tooth{k}" class="{prefix}teeth" type="{kind}" '
                         f'size="{rho:.9g} {half:.9g}" pos="{x:.9g} {y:.9g} {h / 2:.9g}"/>')
        return assets, "".join(geoms)
    base = geometry.tooth_prism(
        module_m=g.module_m, n_teeth=g.n_teeth, thickness_m=g.thickness_m,
        backlash_m=g.backlash_m, pressure_angle_rad=math.radians(g.pressure_angle_deg),
        end_chamfer_m=g.tooth_end_chamfer_m, end_width_fraction=g.tooth_end_width_fraction,
        leading_end=leading_end, inner_radius_m=g.rim_inner_radius_m,
    )
    for k in range(g.n_teeth):
        verts = geometry.rotate_z(base, k * g.pitch_angle_rad)
        name = f"{prefix}tooth{k}"
        assets.append(f'<mesh name="{name}" vertex="{geometry.mesh_vertex_attr(verts)}"/>')
        geoms.append(f'<geom name="{name}" class="{prefix}teeth" type="mesh" mesh="{name}"/>')
    return assets, "".join(geoms)


def _quat_str(q: tuple[float, float, float, float]) -> str:
    return " ".join(f"{v:.9g}" for v in q)


def _about_z(angle: float, x: float, y: float) -> tuple[float, float]:
    c, s = math.cos(angle), math.sin(angle)
    return c * x - s * y, s * x + c * y


def _quat_zy(angle_z: float, angle_y: float) -> tuple[float, float, float, float]:
    """Rotation about z by angle_z after one about y by angle_y, as wxyz."""
    cz, sz = math.cos(angle_z / 2), math.sin(angle_z / 2)
    cy, sy = math.cos(angle_y / 2), math.sin(angle_y / 2)
    return (cz * cy, -sz * sy, cz * sy, sz * cy)


_SIDES = (("+x", 0.0), ("+y", math.pi / 2), ("-x", math.pi), ("-y", -math.pi / 2))


def _hole_geoms(cfg: GearboxConfig) -> list[str]:
    """The hub around the square hole, as boxes only (analytic box-box contacts).

    Per side: a wall box above the chamfer (its face is the hole's face), a base box
    below it set back by the chamfer (the hub's bottom, which rests on the shoulder), and
    a box turned 45° whose face is the entry chamfer from the bottom face up to the wall,
    with no step between them. The x walls span the corners. The union is the true
    solid: the hole is convex, so the material around it is an intersection of
    half-spaces, and each chamfer box runs the full width of its chamfer (its ends lie
    in the neighbouring side's material, never in the hole).
    """
    g = cfg.gear
    w, t, c, h = cfg.hole_half_m, g.hub_wall_m, g.hole_chamfer_m, g.thickness_m
    tau = c  # the chamfer box's thickness, into the wall's material
    off = tau / 2 / math.sqrt(2)
    out = []
    for name, ang in _SIDES:
        along = w + t if name.endswith("x") else w
        q = _quat_str(_quat_zy(ang, 0.0))
        x, y = _about_z(ang, w + t / 2, 0.0)
        out.append(f'<geom name="hole_wall{name}" class="hub" type="box" '
                   f'size="{t / 2:.9g} {along:.9g} {(h - c) / 2:.9g}" '
                   f'pos="{x:.9g} {y:.9g} {c + (h - c) / 2:.9g}" quat="{q}"/>')
        # the bases of the y sides reach the x sides' bases (set back by c), so the hub's
        # bottom has no notch at the corners
        x, y = _about_z(ang, w + c + (t - c) / 2, 0.0)
        out.append(f'<geom name="hole_base{name}" class="hub" type="box" '
                   f'size="{(t - c) / 2:.9g} {along if name.endswith("x") else w + c:.9g} '
                   f'{c / 2:.9g}" '
                   f'pos="{x:.9g} {y:.9g} {c / 2:.9g}" quat="{q}"/>')
        # the chamfer face runs from (w + c, 0) on the bottom face to (w, c) on the wall
        x, y = _about_z(ang, w + c / 2 + off, 0.0)
        out.append(f'<geom name="hole_chamfer{name}" class="hub_entry" type="box" '
                   f'size="{c / math.sqrt(2):.9g} {w + c:.9g} {tau / 2:.9g}" '
                   f'pos="{x:.9g} {y:.9g} {c / 2 + off:.9g}" '
                   f'quat="{_quat_str(_quat_zy(ang, math.pi / 4))}"/>')
    return out


def _web(cfg: GearboxConfig, *, name: str, cls: str, inner_m: float, z0_m: float,
         z1_m: float) -> tuple[list[str], list[str]]:
    """The web between ``inner_m`` (0: a solid disc) and the rim: (mesh assets, geoms).

    Pin teeth: the web is round. A solid disc is one cylinder; around the hub's square
    (half width ``inner_m``) it is four convex quarters (``geometry.web_quarter``), whose
    round edge is ``WEB_ARC_SEGMENTS`` chords. Both reach ``web_radius_m``. Four or one
    pieces instead of a ring of sector boxes: MuJoCo's midphase walks every pair of
    bodies' trees of geoms each step, and the web's pieces are in them whether anything
    touches the web or not. Prism teeth: the boxes of ``_web_geoms``.
    """
    g = cfg.gear
    if g.tooth_model != "pin":
        return [], _web_geoms(cfg, name=name, cls=cls, inner_m=inner_m, z0_m=z0_m, z1_m=z1_m)
    r, hz, zc = g.web_radius_m, (z1_m - z0_m) / 2, (z0_m + z1_m) / 2
    if inner_m <= 0:
        return [], [f'<geom name="{name}" class="{cls}" type="cylinder" '
                    f'size="{r:.9g} {hz:.9g}" pos="0 0 {zc:.9g}"/>']
    base = geometry.web_quarter(inner_half_m=inner_m, radius_m=r, n_arc=WEB_ARC_SEGMENTS,
                                z_bottom_m=z0_m, z_top_m=z1_m)
    assets: list[str] = []
    geoms: list[str] = []
    for k, (_, ang) in enumerate(_SIDES):
        verts = geometry.rotate_z(base, ang)
        assets.append(f'<mesh name="{name}{k}" vertex="{geometry.mesh_vertex_attr(verts)}"/>')
        geoms.append(f'<geom name="{name}{k}" class="{cls}" type="mesh" mesh="{name}{k}"/>')
    return assets, geoms


def _web_geoms(cfg: GearboxConfig, *, name: str, cls: str, inner_m: float, z0_m: float,
               z1_m: float) -> list[str]:
    """Prism teeth: the web between ``inner_m`` (0: a solid disc) and the rim, as boxes
    around the axis.

    ``web_sectors`` boxes, sector k along 2πk/n, reach from ``inner_m`` to the polygon of
    apothem ``web_apothem_m`` (inside the rim, see GearConfig), ``z0_m`` to ``z1_m`` high.
    With ``inner_m`` at the hub's outer half width the boxes cover all between the hub's
    square and the rim: at a sector boundary (angle π/n off a box's axis) a box reaches
    in to ``inner / cos(π/n)``, which is where the hub's square ends at that angle or
    beyond. A solid disc takes n/2 boxes through the axis.
    """
    g = cfg.gear
    n = g.web_sectors
    ra = g.web_apothem_m
    a = ra * math.tan(math.pi / n)
    hz, zc = (z1_m - z0_m) / 2, (z0_m + z1_m) / 2
    out = []
    if inner_m <= 0:
        for k in range(n // 2):
            q = _quat_str(_quat_zy(2 * math.pi * k / n, 0.0))
            out.append(f'<geom name="{name}{k}" class="{cls}" type="box" '
                       f'size="{ra:.9g} {a:.9g} {hz:.9g}" pos="0 0 {zc:.9g}" quat="{q}"/>')
        return out
    for k in range(n):
        ang = 2 * math.pi * k / n
        x, y = _about_z(ang, (inner_m + ra) / 2, 0.0)
        out.append(f'<geom name="{name}{k}" class="{cls}" type="box" '
                   f'size="{(ra - inner_m) / 2:.9g} {a:.9g} {hz:.9g}" '
                   f'pos="{x:.9g} {y:.9g} {zc:.9g}" quat="{_quat_str(_quat_zy(ang, 0.0))}"/>')
    return out


def _shaft_tip(cfg: GearboxConfig) -> tuple[str, str]:
    """The chamfered tip: one convex mesh, the exact frustum (asset, geom)."""
    s = cfg.shaft
    half, c, top = s.side_m / 2, s.tip_chamfer_m, cfg.shaft_top_z_m
    verts = geometry.square_frustum(half_bottom_m=half, half_top_m=half - c,
                                    z_bottom_m=top - c, z_top_m=top)
    return (f'<mesh name="shaft_tip" vertex="{geometry.mesh_vertex_attr(verts)}"/>',
            '<geom name="shaft_tip" class="shaft_tip" type="mesh" mesh="shaft_tip"/>')


def gear_tool_xml(cfg: GearboxConfig, *, mass_kg: float, tcp_offset_m: float,
                  collide: bool = True) -> tuple[str, str]:
    """The gear held at the TCP: (mesh assets, body XML to put inside the hand body).

    The gear body turns the TCP frame (z out of the hand) by pi about x, so in the
    gear's frame z points up the gear when the tool points down, and the gear occupies
    0 <= z <= thickness. Its inertia is that of a solid disc of ``mass_kg``.
    """
    g = cfg.gear
    r, h = g.tip_radius_m, g.thickness_m
    ixx = mass_kg * (3 * r * r + h * h) / 12
    izz = mass_kg * r * r / 2
    assets: list[str] = []
    geoms: list[str] = []
    if collide:
        geoms += _hole_geoms(cfg)
        web_assets, web = _web(cfg, name="gear_web", cls="web",
                               inner_m=cfg.hole_half_m + g.hub_wall_m,
                               z0_m=g.hub_projection_m, z1_m=h)
        assets += web_assets
        geoms += web
        tooth_assets, teeth = _teeth_ring(cfg, "gear_", "bottom")
        assets += tooth_assets
        geoms.append(f'<body name="gear_teeth">{teeth}</body>')
    body = (
        f'<body name="gear" pos="0 0 {tcp_offset_m:.9g}" quat="0 1 0 0">'
        f'<inertial mass="{mass_kg:.9g}" pos="0 0 {h / 2}" diaginertia="{ixx:.9g} {ixx:.9g} {izz:.9g}"/>'
        + "".join(geoms)
        + "</body>"
    )
    return "".join(assets), body


def _defaults_xml(cfg: GearboxConfig) -> str:
    p = cfg.physics
    contact = f'solref="{p.contact_solref_s} 1" friction="{p.contact_friction} 0.005 0.0001"'
    gear = f'contype="{GEAR_BIT}" conaffinity="0" {contact} group="3" density="0"'
    box = f'contype="0" conaffinity="{GEAR_BIT}" {contact} group="3" density="0"'
    return (
        "<default>"
        + panda_defaults_xml()
        + '<default class="visual"><geom contype="0" conaffinity="0" group="1" density="0"/></default>'
        + f'<default class="hub"><geom {gear} rgba="0.75 0.55 0.2 1"/></default>'
        + f'<default class="hub_entry"><geom contype="{ENTRY_BIT}" conaffinity="0" {contact} '
        'group="3" density="0" rgba="0.75 0.55 0.2 1"/></default>'
        + f'<default class="web"><geom {gear} rgba="0.72 0.52 0.18 1"/></default>'
        + f'<default class="gear_teeth"><geom {gear} rgba="0.8 0.6 0.2 1"/></default>'
        + f'<default class="fixed_teeth"><geom {box} rgba="0.4 0.45 0.55 1"/></default>'
        + f'<default class="fixed_web"><geom {box} rgba="0.37 0.42 0.52 1"/></default>'
        + f'<default class="shaft"><geom {box} rgba="0.6 0.62 0.66 1"/></default>'
        + f'<default class="shaft_tip"><geom contype="0" conaffinity="{GEAR_BIT | ENTRY_BIT}" '
        f'{contact} group="3" density="0" rgba="0.6 0.62 0.66 1"/></default>'
        + f'<default class="shoulder"><geom {box} rgba="0.6 0.62 0.66 1"/></default>'
        + f'<default class="housing"><geom contype="0" conaffinity="{GEAR_BIT}" {contact} '
        'rgba="0.3 0.33 0.38 1"/></default>'
        + "</default>"
    )


def _option_xml(cfg: GearboxConfig) -> str:
    p = cfg.physics
    return (
        f'<option timestep="{p.timestep_s}" integrator="implicitfast" solver="Newton" '
        f'cone="elliptic" iterations="{p.solver_iterations}" '
        f'ls_iterations="{p.ls_iterations}"><flag energy="disable"/></option>'
    )


def installed_gear_phase_offset_rad(cfg: GearboxConfig, tooth_phase_rad: float) -> float:
    """Angle of the installed gear's tooth 0 in G that gives ``tooth_phase_rad`` phase error
    when the new gear is aligned with the shaft (its tooth 0 along G's x axis)."""
    p = cfg.gear.pitch_angle_rad
    beta = math.pi / 2  # line of centres, from the shaft to the installed gear, in G
    delta1 = wrap_pitch(0.0 - beta, p)
    # phase error e = wrap(delta1 + delta2 + p/2) with delta2 = wrap(gamma2 - beta - pi)
    return beta + math.pi + (tooth_phase_rad - p / 2 - delta1)


def wrap_pitch(angle_rad: float, pitch_rad: float) -> float:
    """Angle wrapped into [-pitch/2, pitch/2)."""
    return (angle_rad + pitch_rad / 2) % pitch_rad - pitch_rad / 2


def scene_xml(cfg: GearboxConfig, layout: Layout, panda: PandaConfig, *,
              gear_mass_kg: float | None = None) -> str:
    """The full scene (arm + gear in hand + gearbox at ``layout``) as an MJCF document."""
    g, s = cfg.gear, cfg.shaft
    mass = g.mass_kg if gear_mass_kg is None else gear_mass_kg
    gear_assets, gear_body = gear_tool_xml(cfg, mass_kg=mass, tcp_offset_m=panda.tcp_offset_m)
    arm = panda_mjcf_body(panda, tool_xml=gear_body)
    fixed_assets, fixed_teeth = _teeth_ring(cfg, "fixed_", "top")
    fixed_web_assets, fixed_web = _web(cfg, name="fixed_web", cls="fixed_web", inner_m=0.0,
                                       z0_m=0.0, z1_m=g.thickness_m)
    tip_asset, tip_geom = _shaft_tip(cfg)
    seat = cfg.seat_z_m
    body_len = s.length_m - s.tip_chamfer_m
    hz = cfg.housing.height_m
    hs = cfg.housing.half_size_m
    cd = cfg.centre_distance_m
    q2 = installed_gear_phase_offset_rad(cfg, layout.tooth_phase_rad)
    gq = (math.cos(layout.psi_rad / 2), 0.0, 0.0, math.sin(layout.psi_rad / 2))
    iq = (math.cos(q2 / 2), 0.0, 0.0, math.sin(q2 / 2))
    ig = cfg.installed_gear
    return f"""<mujoco model="gearbox">
<compiler angle="radian" autolimits="true"/>
{_option_xml(cfg)}
<visual><global offwidth="960" offheight="720"/><quality shadowsize="2048"/></visual>
{_defaults_xml(cfg)}
<asset>
<texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.8" rgb2="0.72 0.72 0.7"
 width="256" height="256"/>
<material name="grid" texture="grid" texrepeat="8 8"/>
{gear_assets}
{"".join(fixed_assets)}
{"".join(fixed_web_assets)}
{tip_asset}
</asset>
<worldbody>
<light pos="0.5 -0.5 1.5" dir="0 0.3 -1" directional="true"/>
<geom name="table" class="visual" type="plane" size="1.5 1.5 0.01" material="grid"/>
{arm}
<body name="gearbox" pos="{layout.x_m:.9g} {layout.y_m:.9g} {hz:.9g}" quat="{_f(gq)}">
<geom name="housing" class="housing" type="box" size="{hs} {hs} {hz / 2}" pos="0 {cd / 2} {-hz / 2}"/>
<body name="shaft">
<joint name="bearing" type="hinge" axis="0 0 1" frictionloss="{s.bearing_frictionloss_nm}"
 damping="{s.bearing_damping_nms}" armature="{s.bearing_armature_kg_m2}" {SCENE_DRY_FRICTION}/>
<inertial mass="0.2" pos="0 0 {seat}" diaginertia="1e-4 1e-4 5e-5"/>
<geom name="shoulder" class="shoulder" type="box"
 size="{s.shoulder_half_width_m} {s.shoulder_half_width_m} {s.shoulder_height_m / 2}"
 pos="0 0 {0.001 + s.shoulder_height_m / 2}"/>
<geom name="shaft_body" class="shaft" type="box" size="{s.side_m / 2} {s.side_m / 2} {body_len / 2}"
 pos="0 0 {seat + body_len / 2}"/>
{tip_geom}
</body>
<body name="installed_gear" pos="0 {cd} 0">
<joint name="installed_hinge" type="hinge" axis="0 0 1" frictionloss="{ig.frictionloss_nm}"
 damping="{ig.damping_nms}" armature="{ig.armature_kg_m2}" {SCENE_DRY_FRICTION}/>
<inertial mass="{g.mass_kg}" pos="0 0 {seat + g.thickness_m / 2}" diaginertia="1e-4 1e-4 1.5e-4"/>
<geom class="visual" type="cylinder" size="0.008 {seat / 2 + g.thickness_m / 2}"
 pos="0 0 {(seat + g.thickness_m) / 2}" rgba="0.6 0.62 0.66 1"/>
<body name="installed_web" pos="0 0 {seat}">{"".join(fixed_web)}</body>
<body name="installed_teeth" pos="0 0 {seat}" quat="{_f(iq)}">{fixed_teeth}</body>
</body>
</body>
</worldbody>
{panda_actuators_xml()}
</mujoco>"""


def controller_model_xml(cfg: GearboxConfig, panda: PandaConfig, *, gear_mass_kg: float) -> str:
    """The controller's model: the arm and the gear it believes it holds, nothing else.

    No joint friction (the controller does not know it) and the payload mass it was
    told, which the scenario sets below the truth.
    """
    model_panda = PandaConfig(frictionloss_nm=0.0, damping_nms=0.0,
                              tcp_offset_m=panda.tcp_offset_m,
                              armature_kg_m2=panda.armature_kg_m2, robot=panda.robot)
    _, gear_body = gear_tool_xml(cfg, mass_kg=gear_mass_kg,
                                 tcp_offset_m=panda.tcp_offset_m, collide=False)
    return (
        '<mujoco model="panda_controller_model"><compiler angle="radian" autolimits="true"/>'
        f'<option timestep="{cfg.physics.timestep_s}"/>'
        f'<default>{panda_defaults_xml()}<default class="visual"><geom contype="0" '
        'conaffinity="0" density="0"/></default></default>'
        f"<worldbody>{panda_mjcf_body(model_panda, tool_xml=gear_body)}</worldbody>"
        "</mujoco>"
    )


def truth_panda(cfg: SimConfig) -> PandaConfig:
    """The simulated arm (Panda or FR3) with the joint friction the controller does not know."""
    mm = cfg.mismatch
    return PandaConfig(frictionloss_nm=mm.joint_frictionloss_nm if mm.enabled else 0.0,
                       damping_nms=mm.joint_damping_nms if mm.enabled else 0.0,
                       tcp_offset_m=cfg.tcp_offset_m, robot=cfg.robot)


def truth_scene_xml(cfg: SimConfig, layout: Layout) -> str:
    """The simulated cell at ``layout`` (the truth the Simulator steps) as one MJCF document."""
    return scene_xml(cfg.scene, layout, truth_panda(cfg))


def support_labels(m: mujoco.MjModel) -> tuple[frozenset[int], list[str | None]]:
    """The compiled scene's gear bodies, and per geom which of ``monitors.SUPPORTS`` it
    belongs to (by the names the scene gives them)."""
    gear = m.body("gear").id
    gear_bodies = frozenset(b for b in range(m.nbody)
                            if b == gear or m.body_parentid[b] == gear)
    installed = m.body("installed_gear").id
    by_geom: list[str | None] = []
    for i in range(m.ngeom):
        name, body = m.geom(i).name, int(m.geom_bodyid[i])
        if name == "shaft_tip":
            by_geom.append("shaft_top")
        elif name == "shaft_body":
            by_geom.append("shaft_side")
        elif name == "shoulder":
            by_geom.append("shoulder")
        elif name == "housing":
            by_geom.append("housing")
        elif body == installed or m.body_parentid[body] == installed:
            by_geom.append("installed_gear")
        else:
            by_geom.append(None)
    return gear_bodies, by_geom
