"""Convex pieces of the gearbox parts, as vertex arrays for MuJoCo ``<mesh>`` assets.

Every piece is convex (MuJoCo collides the convex hull of a mesh), so the shaft's
chamfered tip is one square frustum, a round web around the hub's square is four quarters
(pin teeth, the default), and a prism tooth is one tapered, end-chamfered prism. (The
square hole and the shaft's body are boxes and the pin teeth primitives in ``scene.py``:
their contacts are analytic or cheaper than mesh ones.)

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
    inner_radius_m: float | None = None,
) -> FloatArray:
    """One spur-gear tooth centred on the +x axis, as the hull of its corner points.

    The tooth profile is the straight-sided (rack-like) approximation of an involute:
    its thickness at radius r is ``s_p - 2 (r - r_p) tan(pressure angle)``, with
    ``s_p = pi m / 2 - backlash`` at the pitch radius ``r_p = m z / 2``, up to the tip
    (``r_p + m``). Inward the flanks run on to ``inner_radius_m`` (default: the root,
    ``r_p - 1.25 m``); below the root neighbouring teeth overlap, so the teeth together
    are also the gear's rim, solid from ``inner_radius_m`` out. The leading end (``"bottom"``
    at z = 0, or ``"top"`` at z = thickness) is chamfered over ``end_chamfer_m``
    axially to ``end_width_fraction`` of the full width, so two gears pushed together
    axially slide into mesh instead of butting flat on flat.
    """
    r_p = module_m * n_teeth / 2
    r_root = r_p - 1.25 * module_m if inner_radius_m is None else inner_radius_m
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


def square_frustum(*, half_bottom_m: float, half_top_m: float, z_bottom_m: float,
                   z_top_m: float) -> FloatArray:
    """A square frustum centred on the z axis: the hull of its 8 corners, shape (8, 3) [m].

    The shaft's chamfered tip is exactly this solid (45° chamfers when the two half
    sides differ by the height), which no union of boxes is.
    """
    pts = [(sx * h, sy * h, z) for h, z in ((half_bottom_m, z_bottom_m), (half_top_m, z_top_m))
           for sx in (1.0, -1.0) for sy in (1.0, -1.0)]
    return np.asarray(pts, dtype=float)


def web_quarter(*, inner_half_m: float, radius_m: float, n_arc: int, z_bottom_m: float,
                z_top_m: float) -> FloatArray:
    """A quarter of a round web around a square hub, on the +x side, as its hull's corners.

    The solid {x >= inner_half, |y| <= x, x² + y² <= radius²}, z_bottom to z_top: the web
    between the hub's outer square side (half width ``inner_half_m``) and a circle of
    ``radius_m``, cut along the square's diagonals. It is convex (half-spaces and a
    disc), so four of them, turned by 90°, make the web exactly, but for the arc drawn as
    ``n_arc`` chords through points on the circle. Shape (2 (n_arc + 3), 3) [m].
    """
    outline = [(inner_half_m, -inner_half_m)]
    for k in range(n_arc + 1):
        a = -math.pi / 4 + k * (math.pi / 2) / n_arc
        outline.append((radius_m * math.cos(a), radius_m * math.sin(a)))
    outline.append((inner_half_m, inner_half_m))
    pts = [(x, y, z) for z in (z_bottom_m, z_top_m) for x, y in outline]
    return np.asarray(pts, dtype=float)


def rotate_z(vertices: FloatArray, angle_rad: float) -> FloatArray:
    """Vertices, shape (n, 3), turned by ``angle_rad`` about z."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return vertices @ rot.T


def mesh_vertex_attr(vertices: FloatArray) -> str:
    """Vertices as the text of an MJCF ``<mesh vertex="...">`` attribute."""
    return " ".join(f"{v:.9g}" for v in vertices.reshape(-1))
