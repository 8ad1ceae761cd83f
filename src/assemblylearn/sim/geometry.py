"""Convex pieces of the gearbox parts, as vertex arrays for MuJoCo ``<mesh>`` assets.

Every piece is convex (MuJoCo collides the convex hull of a mesh), so concave
parts are unions of pieces: the gear's square hole is four wall boxes plus four
chamfered entry slabs, and each tooth is one tapered, end-chamfered prism.

All functions return vertices, shape (n, 3) [m], in the part's own frame with z
along the gear or shaft axis.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def tooth_prism(
    *,
    module_m: float,
    n_teeth: int,
    thickness_m: float,
    backlash_m: float,
    pressure_angle_rad: float,
    end_chamfer_m: float,
    end_width_fraction: float,
    leading_end: str,
) -> FloatArray:
    """One spur-gear tooth centred on the +x axis, as the hull of its corner points.

    The tooth profile is the straight-sided (rack-like) approximation of an involute:
    its thickness at radius r is ``s_p - 2 (r - r_p) tan(pressure angle)``, with
    ``s_p = pi m / 2 - backlash`` at the pitch radius ``r_p = m z / 2``, between the
    root (``r_p - 1.25 m``) and the tip (``r_p + m``). The leading end (``"bottom"``
    at z = 0, or ``"top"`` at z = thickness) is chamfered over ``end_chamfer_m``
    axially to ``end_width_fraction`` of the full width, so two gears pushed together
    axially slide into mesh instead of butting flat on flat.
    """
    r_p = module_m * n_teeth / 2
    r_root = r_p - 1.25 * module_m
    r_tip = r_p + module_m
    s_p = math.pi * module_m / 2 - backlash_m
    tan_a = math.tan(pressure_angle_rad)

    def half_width(r: float, fraction: float) -> float:
        return fraction * 0.5 * (s_p - 2.0 * (r - r_p) * tan_a)

    if leading_end == "bottom":
        z_end, z_full, z_far = 0.0, end_chamfer_m, thickness_m
    elif leading_end == "top":
        z_end, z_full, z_far = thickness_m, thickness_m - end_chamfer_m, 0.0
    else:
        raise ValueError(f"leading_end must be 'bottom' or 'top', got {leading_end!r}")
    pts = []
    for r in (r_root, r_tip):
        for sign in (1.0, -1.0):
            for z in (z_full, z_far):
                pts.append((r, sign * half_width(r, 1.0), z))
            pts.append((r, sign * half_width(r, end_width_fraction), z_end))
    return np.asarray(pts, dtype=float)


def rotate_z(vertices: FloatArray, angle_rad: float) -> FloatArray:
    """Vertices, shape (n, 3), turned by ``angle_rad`` about z."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return vertices @ rot.T


def shaft_tip(*, side_m: float, chamfer_m: float, z0_m: float) -> FloatArray:
    """The chamfered top of the square shaft: a frustum from ``side_m`` to ``side_m - 2 chamfer``."""
    h0 = side_m / 2
    h1 = side_m / 2 - chamfer_m
    pts = []
    for sx in (1.0, -1.0):
        for sy in (1.0, -1.0):
            pts.append((sx * h0, sy * h0, z0_m))
            pts.append((sx * h1, sy * h1, z0_m + chamfer_m))
    return np.asarray(pts, dtype=float)


def hole_entry_slab(*, hole_half_m: float, wall_m: float, chamfer_m: float,
                    side: str) -> FloatArray:
    """The bottom ``chamfer_m`` of one wall of the square hole, with its 45° entry chamfer.

    ``side`` is ``"+x"``, ``"-x"``, ``"+y"`` or ``"-y"``. The x walls span the full
    outer width; the y walls fit between them. At z = 0 the inner face is set back by
    ``chamfer_m``; at z = ``chamfer_m`` it is at the hole's half width.
    """
    w, t, c = hole_half_m, wall_m, chamfer_m
    # A +x wall in (across, along) coordinates, then rotated into place.
    along = w + t
    pts = []
    for a in (along, -along):
        pts += [(w + t, a, 0.0), (w + t, a, c), (w + c, a, 0.0), (w, a, c)]
    base = np.asarray(pts, dtype=float)
    if side in ("+y", "-y"):
        base[:, 1] = np.clip(base[:, 1], -w, w)
    angle = {"+x": 0.0, "+y": math.pi / 2, "-x": math.pi, "-y": -math.pi / 2}.get(side)
    if angle is None:
        raise ValueError(f"side must be one of +x, -x, +y, -y; got {side!r}")
    return rotate_z(base, angle)


def mesh_vertex_attr(vertices: FloatArray) -> str:
    """Vertices as the text of an MJCF ``<mesh vertex="...">`` attribute."""
    return " ".join(f"{v:.9g}" for v in vertices.reshape(-1))
