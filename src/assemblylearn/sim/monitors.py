"""State monitors: what really happened to the gear (ground truth, never fed to costs).

Vectorized over a trial's samples; the simulator calls them on each chunk of steps.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from assemblylearn.scenario.layout import Layout
from assemblylearn.scenario.monitors import MonitorConfig
from assemblylearn.scenario.scene import GearboxConfig
from assemblylearn.sim.scene import installed_gear_phase_offset_rad

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class GearboxGeometry:
    """World-frame facts the monitors need about one layout (from the scene config)."""

    shaft_xy_m: tuple[float, float]
    shaft_top_z_m: float
    seat_z_m: float
    teeth_top_z_m: float  # installed gear's tooth tops: the new gear meets them here
    hole_half_m: float
    capture_radius_m: float  # clearance + both chamfers: beyond it the gear lands on the top
    shaft_half_diag_m: float
    gear_tip_radius_m: float  # beyond tip radius + half diagonal nothing of the gear is over the shaft
    pitch_rad: float
    line_of_centres_rad: float
    installed_offset_rad: float
    # what the reasons call the parts (a task of meshes: "part", "fixed part")
    held_name: str = "gear"
    fixed_name: str = "shaft"
    partner_name: str = "installed gear"
    # False: the phase between the parts is not modelled (a task's partner): meshed is
    # seated, as the partner's teeth let the held part down only in mesh
    phase_from_teeth: bool = True


def wrap(angle: FloatArray | float, period: float) -> FloatArray:
    """Angle(s) wrapped into [-period/2, period/2)."""
    return np.asarray((np.asarray(angle) + period / 2) % period - period / 2)


def gear_yaw(quat_wxyz: FloatArray) -> FloatArray:
    """Yaw [rad] of the TCP x axis (= the gear's x axis) in the world xy plane, shape (n,)."""
    w, x, y, z = quat_wxyz[..., 0], quat_wxyz[..., 1], quat_wxyz[..., 2], quat_wxyz[..., 3]
    r00 = 1 - 2 * (y * y + z * z)
    r10 = 2 * (x * y + w * z)
    return np.arctan2(r10, r00)


def axis_error(geo: GearboxGeometry, tcp_pos: FloatArray) -> FloatArray:
    """Horizontal distance [m] of the gear's axis (TCP) from the shaft axis, shape (n,)."""
    return np.hypot(tcp_pos[..., 0] - geo.shaft_xy_m[0], tcp_pos[..., 1] - geo.shaft_xy_m[1])


def engagement(geo: GearboxGeometry, tcp_pos: FloatArray) -> FloatArray:
    """How far the gear's bottom is below the shaft top [m] (negative above it), shape (n,)."""
    return geo.shaft_top_z_m - tcp_pos[..., 2]


def phase_error(geo: GearboxGeometry, tcp_quat: FloatArray, installed_angle_rad: FloatArray
                ) -> FloatArray:
    """Tooth phase error [rad] between the gears, 0 in mesh, ±pitch/2 tip on tip, shape (n,).

    With gear 1's tooth nearest the line of centres β at β + δ1 and gear 2's nearest
    β + π at β + π + δ2, teeth interleave when δ1 + δ2 = pitch/2 (mod pitch).
    """
    p, beta = geo.pitch_rad, geo.line_of_centres_rad
    d1 = wrap(gear_yaw(tcp_quat) - beta, p)
    gamma2 = geo.installed_offset_rad + installed_angle_rad
    d2 = wrap(gamma2 - beta - math.pi, p)
    return wrap(d1 + d2 + p / 2, p)


# What the gear can rest on or lean against, as the simulator reads it from the contacts:
# the shaft's tip (its top face and chamfers), its sides, its shoulder, the installed gear
# and the housing.
SUPPORTS = ("shaft_top", "shaft_side", "shoulder", "installed_gear", "housing")


def assess_final(geo: GearboxGeometry, cfg: MonitorConfig, *, tcp_pos: FloatArray,
                 phase_rad: float, touching: Collection[str] | None = None
                 ) -> dict[str, float | bool]:
    """The gear's final state: seated, on axis, meshed, and the numbers behind them.

    ``touching``: the SUPPORTS the gear is in contact with (the simulator's contacts);
    each becomes a ``touches_NAME`` entry. None: not known (a pose alone).
    """
    ax = float(axis_error(geo, tcp_pos))
    eng = float(engagement(geo, tcp_pos))
    height = float(tcp_pos[2] - geo.seat_z_m)
    on_axis = ax <= cfg.axis_tolerance_m
    seated = bool(on_axis and height <= cfg.seated_tolerance_m)
    meshed = bool(seated and abs(phase_rad) <= math.radians(cfg.meshed_tolerance_deg))
    out: dict[str, float | bool] = {
        "axis_error_m": ax, "engagement_m": eng, "height_above_seat_m": height,
        "on_axis": bool(on_axis), "on_shaft": bool(ax <= geo.capture_radius_m and eng > 0),
        "seated": seated, "meshed": meshed, "phase_error_rad": float(phase_rad)}
    if touching is not None:
        unknown = set(touching) - set(SUPPORTS)
        if unknown:
            raise ValueError(f"unknown supports {sorted(unknown)}, expected some of {SUPPORTS}")
        out.update({f"touches_{name}": name in touching for name in SUPPORTS})
    return out


ENGAGED_M = 0.0005  # below the shaft top by more than this, a gear near the axis is on it


def why_not_assembled(geo: GearboxGeometry, state: dict[str, float | bool]) -> str:
    """A reason naming where the gear is, for a gear that did not reach its goal.

    Where the gear stopped follows what it touches (``touches_*``, from the contacts):
    the shaft's top, the installed gear, the housing, the shoulder, the shaft's side, or
    nothing. Without contact information (a pose alone) a gear at or above the top and
    over the shaft is taken to rest on it.
    """
    ax_mm = 1000 * float(state["axis_error_m"])
    eng_mm = 1000 * float(state["engagement_m"])
    height_mm = 1000 * float(state["height_above_seat_m"])
    g, f = geo.held_name, geo.fixed_name
    shoulder = "shoulder" if f == "shaft" else "seat"
    where = f"{ax_mm:.1f} mm from the {f} axis and {height_mm:.1f} mm above the seat"
    if ax_mm / 1000 <= geo.capture_radius_m and eng_mm / 1000 > ENGAGED_M:
        teeth_mm = 1000 * (geo.teeth_top_z_m - geo.seat_z_m)
        if abs(height_mm - teeth_mm) <= 2.0:
            phase = (f", tooth phase error {math.degrees(float(state['phase_error_rad'])):.1f}°"
                     if geo.phase_from_teeth else "")
            return f"blocked by the {geo.partner_name}'s teeth: {height_mm:.1f} mm above the seat{phase}"
        return (f"stuck on the {f}: {height_mm:.1f} mm above the {shoulder}, "
                f"{ax_mm:.2f} mm off the axis (engagement {eng_mm:.1f} mm)")
    known = "touches_shaft_top" in state

    def touches(name: str) -> bool:
        return bool(state.get(f"touches_{name}", False))

    over_shaft = ax_mm / 1000 <= geo.gear_tip_radius_m + geo.shaft_half_diag_m
    if touches("shaft_top") or (not known and over_shaft and eng_mm < 1000 * ENGAGED_M):
        return (f"blocked: {g} rests on the {f} top, {ax_mm:.1f} mm off its axis "
                f"(engagement {eng_mm:.1f} mm)")
    if touches("installed_gear"):
        return f"blocked: {g} rests on the {geo.partner_name}, {where}"
    if touches("housing"):
        return f"blocked: {g} rests on the housing, {where}"
    if touches("shoulder"):
        return f"blocked: {g} rests on the {f}'s {shoulder}, {where}"
    if touches("shaft_side"):
        return (f"off the {f}: {g} against the {f}'s side, {ax_mm:.1f} mm from its axis "
                f"and {abs(eng_mm):.1f} mm below its top")
    if eng_mm < 0 and over_shaft:
        return (f"not down: {g} held {-eng_mm:.1f} mm above the {f} top, touching nothing, "
                f"{ax_mm:.1f} mm off its axis")
    side = "below" if eng_mm > 0 else "above"
    return (f"off the {f}: {g} beside the {f}, {ax_mm:.1f} mm from its axis "
            f"and {abs(eng_mm):.1f} mm {side} its top")


def gearbox_geometry(sc: GearboxConfig, lay: Layout) -> GearboxGeometry:
    """What the monitors need to know of the gearbox at layout ``lay``, in the world frame."""
    base_z = sc.housing.height_m
    g, s = sc.gear, sc.shaft
    return GearboxGeometry(
        shaft_xy_m=(lay.x_m, lay.y_m),
        shaft_top_z_m=base_z + sc.shaft_top_z_m,
        seat_z_m=base_z + sc.seat_z_m,
        teeth_top_z_m=base_z + sc.seat_z_m + g.thickness_m,
        hole_half_m=sc.hole_half_m,
        capture_radius_m=sc.capture_radius_m,
        shaft_half_diag_m=s.side_m / math.sqrt(2),
        gear_tip_radius_m=g.tip_radius_m,
        pitch_rad=g.pitch_angle_rad,
        line_of_centres_rad=lay.psi_rad + math.pi / 2,
        installed_offset_rad=lay.psi_rad
        + installed_gear_phase_offset_rad(sc, lay.tooth_phase_rad),
    )


def goal_met(geo: GearboxGeometry, mon: MonitorConfig, goal: str, engagement_m: float,
             final: dict[str, float | bool]) -> tuple[bool, str]:
    """Whether a subtask met its ``goal`` by the true state ``final`` (``assess_final``),
    and why not: the simulator's verdict, recorded and never acted on."""
    if goal == "reach":
        return True, ""
    if goal == "engage":
        ok = (float(final["axis_error_m"]) <= mon.axis_tolerance_m
              and float(final["engagement_m"]) >= engagement_m - mon.engage_tolerance_m)
        return ok, "" if ok else why_not_assembled(geo, final)
    if final["seated"] and final["meshed"]:
        return True, ""
    if final["seated"]:
        return False, (f"not meshed: seated but tooth phase error "
                       f"{math.degrees(float(final['phase_error_rad'])):.1f}°")
    return False, why_not_assembled(geo, final)
