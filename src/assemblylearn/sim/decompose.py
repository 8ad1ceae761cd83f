"""Convex pieces of a part that is not convex, its holes kept open (see ``sim.parts``).

The part is cut into sectors by half-planes through the insertion axis at the azimuths of
its vertices near the axis, and across the axis at their heights; a piece that is still
not convex is cut along the planes of the faces at its reflex edges; what that leaves
goes to CoACD; neighbouring pieces whose union is convex are merged again. Written here:
no maintained package decomposes about an axis or keeps a tight hole open.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import trimesh
from numpy.typing import NDArray

from assemblylearn.scenario.task import PartConfig

FloatArray = NDArray[np.float64]

MAX_SECTORS = 128
LAYER_MIN_M = 1e-5  # no layer thinner than this at the part's ends
# a piece is convex where no vertex stands higher than this over a neighbouring face's
# plane (float32 booleans leave ~1e-8 m)
CONVEX_DENT_M = 1e-7
MAX_REFLEX_CUTS = 64  # per sector, before what is left goes to CoACD


def coacd_pieces(mesh: trimesh.Trimesh, threshold: float, max_pieces: int) -> list[trimesh.Trimesh]:
    import coacd  # the decomposition's library, needed only where a part is not convex

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)),
                            threshold=threshold, max_convex_hull=max_pieces or -1,
                            preprocess_mode="off", seed=0)
    return [trimesh.Trimesh(v, f).convex_hull for v, f in parts]


def _frame(axis_dir: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors that make a right-handed frame with ``axis_dir``."""
    a = np.array([1.0, 0.0, 0.0]) if abs(axis_dir[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis_dir, a)
    u /= np.linalg.norm(u)
    return u, np.cross(axis_dir, u)


def azimuths(points: FloatArray, axis_point: FloatArray, axis_dir: FloatArray
              ) -> tuple[FloatArray, FloatArray]:
    u, v = _frame(axis_dir)
    rel = points - axis_point
    radial = rel - np.outer(rel @ axis_dir, axis_dir)
    return np.arctan2(rel @ v, rel @ u), np.linalg.norm(radial, axis=1)


def sectors(mesh: trimesh.Trimesh, axis_point: FloatArray, axis_dir: FloatArray,
             near_m: float, part: PartConfig
             ) -> tuple[list[trimesh.Trimesh], list[trimesh.Trimesh], int]:
    """The mesh cut by half-planes through the axis at its near vertices' azimuths; each
    sector its hull where convex, else CoACD's pieces of it."""
    import manifold3d  # exact booleans on closed meshes

    vertices = np.asarray(mesh.vertices)
    angles, radius = azimuths(vertices, axis_point, axis_dir)
    cuts = np.unique(np.round(angles[radius <= near_m], 7))
    # and across the axis at the near vertices' heights along it (a blind hole's floor, a
    # chamfer's edge, a step), so that a sector of a blind or stepped hole is convex too
    along = (vertices - axis_point) @ axis_dir
    levels = np.unique(np.round(along[radius <= near_m], 7))
    levels = levels[(levels > along.min() + LAYER_MIN_M) & (levels < along.max() - LAYER_MIN_M)]
    if len(cuts) > MAX_SECTORS:
        cuts = cuts[np.linspace(0, len(cuts) - 1, MAX_SECTORS).astype(int)]
    # no sector wider than 90°: a wedge must be convex, and narrow ones cut concave outlines
    bounds = list(cuts) if len(cuts) else [0.0]
    full = [*bounds, bounds[0] + 2 * math.pi]
    edges: list[float] = []
    for a, b in itertools.pairwise(full):
        n = max(1, math.ceil((b - a) / (math.pi / 2)))
        edges += [a + (b - a) * k / n for k in range(n)]
    edges.append(edges[0] + 2 * math.pi)
    solid = manifold3d.Manifold(manifold3d.Mesh(
        vert_properties=np.asarray(mesh.vertices, np.float32),
        tri_verts=np.asarray(mesh.faces, np.uint32)))
    u, v = _frame(axis_dir)
    hulls: list[trimesh.Trimesh] = []
    approximate: list[trimesh.Trimesh] = []
    n_coacd = 0
    for a, b in itertools.pairwise(edges):
        # keep the side of a's half-plane towards b, and of b's towards a
        na = -math.sin(a) * u + math.cos(a) * v
        nb = math.sin(b) * u - math.cos(b) * v
        sector = solid.trim_by_plane(na.tolist(), float(na @ axis_point)) \
                      .trim_by_plane(nb.tolist(), float(nb @ axis_point))
        layers = []
        for lo, hi in zip([-np.inf, *levels], [*levels, np.inf], strict=True):
            layer = sector
            if np.isfinite(lo):
                layer = layer.trim_by_plane(axis_dir.tolist(), float(axis_dir @ axis_point + lo))
            if np.isfinite(hi):
                layer = layer.trim_by_plane((-axis_dir).tolist(),
                                            -float(axis_dir @ axis_point + hi))
            layers.append(layer)
        for component in (c for layer in layers for c in layer.decompose()):
            exact, rest = _split_at_reflex_edges(component)
            hulls += exact
            for tm in rest:
                made = coacd_pieces(tm, part.coacd_threshold, 0)
                hulls += made
                approximate += made
                n_coacd += 1
    return _merge_convex(hulls, approximate), approximate, n_coacd


def _merge_convex(hulls: list[trimesh.Trimesh], keep: list[trimesh.Trimesh]
                  ) -> list[trimesh.Trimesh]:
    """Neighbouring exact pieces whose union is convex, merged into one (a cut that was not
    needed there: the layers of a sector whose chamfer and wall form a convex edge, the
    sectors of a block's bottom under a blind hole); pieces in ``keep`` stay as they are.
    Fewer pieces are fewer collision pairs for MuJoCo."""
    from scipy.spatial import ConvexHull

    fixed = [h for h in hulls if any(h is k for k in keep)]
    pieces = [np.asarray(h.vertices) for h in hulls if not any(h is k for k in keep)]
    volumes = [float(ConvexHull(p).volume) for p in pieces]
    i = 0
    while i < len(pieces):
        j = i + 1
        while j < len(pieces):
            lo_i, hi_i = pieces[i].min(axis=0), pieces[i].max(axis=0)
            lo_j, hi_j = pieces[j].min(axis=0), pieces[j].max(axis=0)
            if np.any(lo_i > hi_j + 1e-9) or np.any(lo_j > hi_i + 1e-9):
                j += 1
                continue  # apart: no common face
            both = np.vstack([pieces[i], pieces[j]])
            hull = ConvexHull(both)
            if hull.volume - volumes[i] - volumes[j] <= CONVEX_DENT_M * hull.area:
                pieces[i], volumes[i] = both[hull.vertices], float(hull.volume)
                del pieces[j], volumes[j]
                j = i + 1  # the grown piece may now take one it could not before
            else:
                j += 1
        i += 1
    return [trimesh.Trimesh(p).convex_hull for p in pieces] + fixed


def _trimesh(solid: Any) -> trimesh.Trimesh:
    out = solid.to_mesh()
    return trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts))


def _split_at_reflex_edges(solid: Any) -> tuple[list[trimesh.Trimesh], list[trimesh.Trimesh]]:
    """``solid`` cut into convex pieces along the planes of the faces at its reflex edges
    (the deepest first), exactly; what is still not convex after ``MAX_REFLEX_CUTS`` cuts,
    or cannot be cut so, is returned apart."""
    convex: list[trimesh.Trimesh] = []
    rest: list[trimesh.Trimesh] = []
    todo = [solid]
    cuts = 0
    while todo:
        tm = _trimesh(todo.pop())
        if len(tm.faces) < 4 or tm.volume <= 1e-15:
            continue
        dent, planes = _dent_planes(tm)
        if dent <= CONVEX_DENT_M:
            convex.append(tm.convex_hull)
            continue
        if cuts >= MAX_REFLEX_CUTS:
            rest.append(tm)
            continue
        for normal, offset in planes:
            above, below = _split(tm, normal, offset)
            if above and below:
                cuts += 1
                todo += above + below
                break
        else:
            rest.append(tm)
    return convex, rest


def _split(tm: trimesh.Trimesh, normal: FloatArray, offset: float) -> tuple[list[Any], list[Any]]:
    import manifold3d

    solid = manifold3d.Manifold(manifold3d.Mesh(
        vert_properties=np.asarray(tm.vertices, np.float32),
        tri_verts=np.asarray(tm.faces, np.uint32)))
    a, b = solid.split_by_plane(normal.tolist(), float(offset))
    keep = [lambda m: not m.is_empty() and m.volume() > 1e-15]
    return ([c for c in a.decompose() if keep[0](c)], [c for c in b.decompose() if keep[0](c)])


def _dent_planes(mesh: trimesh.Trimesh) -> tuple[float, list[tuple[FloatArray, float]]]:
    """How far a closed mesh is from convex (the largest height of a vertex over the plane
    of a face beside it: 0 when convex, a reflex edge's depth otherwise), and the planes of
    the faces at its reflex edges, the deepest first."""
    area = mesh.area_faces > 1e-14
    ok = np.flatnonzero(area[mesh.face_adjacency].all(axis=1))
    if not len(ok):
        return 0.0, []
    proj = mesh.face_adjacency_projections[ok]
    order = ok[np.argsort(-proj)]
    planes = []
    for i in order[: 8]:
        if mesh.face_adjacency_projections[i] <= CONVEX_DENT_M:
            break
        for f in mesh.face_adjacency[i]:
            n = mesh.face_normals[f]
            planes.append((n, float(n @ mesh.triangles[f, 0])))
    return float(max(0.0, proj.max())), planes
