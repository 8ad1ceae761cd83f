"""A task's parts: their meshes read and checked, and the collision geometry made from them.

MuJoCo collides convex shapes only, and a mesh geom is its vertices' convex hull: a hole's
hull fills the hole. So each part becomes one of

- a MuJoCo primitive (``box``, ``cylinder``) where the mesh is one, within
  ``PRIMITIVE_TOLERANCE_M`` both ways (a chamfered peg is not a cylinder);
- one convex hull where the mesh is convex within that tolerance;
- convex pieces otherwise (``sim.decompose``). CoACD, on a whole block with a 10.2 mm
  hole of 0.1 mm clearance, left pieces 1.5, 0.4 and 0.3 mm into the hole at thresholds
  0.05, 0.02 and 0.01 (13, 22 and 226 pieces, 7 to 68 s): its concavity limit is a
  fraction of the part's size. So the part is cut exactly, about the insertion axis,
  into convex pieces, and only what stays non-convex goes to CoACD, small enough for its
  limit to be fine. ``decomposition = "coacd"`` runs CoACD on the whole part.

Each result is measured against the mesh: how far the pieces stand out of it (what closes
a hole) and how far the mesh lies outside the pieces, near the insertion axis and
anywhere, and cached by the mesh's hash and the settings (``cache_dir``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import trimesh
from numpy.typing import NDArray

from assemblylearn.errors import ConfigError
from assemblylearn.scenario.task import PartConfig
from assemblylearn.seam import rotations
from assemblylearn.sim import decompose

FloatArray = NDArray[np.float64]

PRIMITIVE_TOLERANCE_M = 2e-5  # a mesh is a primitive or convex when it is this close to it
SURFACE_SAMPLES = 4000  # per part, for the errors
PIECE_SAMPLES = 300  # per piece, at least
MAX_PIECE_SAMPLES = 20000
SAMPLE_SPACING_M = 3e-4
CACHE_VERSION = 2  # 2: a part of several solids is decomposed solid by solid
# a solid whose hull exceeds its volume by no more than this fraction is convex (its
# facets' rounding; a concave one differs by far more)
CONVEX_VOLUME_FRACTION = 1e-6


@dataclass(frozen=True)
class PartGeometry:
    """A part's collision geometry in its mesh frame [m], and how well it fits the mesh."""

    kind: str  # "box", "cylinder" or "pieces"
    method: str  # how it was made: primitive, hull, sectors (+ CoACD on n), coacd
    pieces: tuple[tuple[tuple[float, float, float], ...], ...]  # convex pieces' vertices
    primitive: dict[str, list[float]]  # box: size (half), pos, quat; cylinder: size (r, half h)
    volume_m3: float
    # the pieces' farthest point outside the mesh: near the insertion axis, and anywhere
    out_near_m: float
    out_worst_m: float
    # the mesh's farthest point outside every piece (a gap in the collision geometry)
    uncovered_m: float
    seconds: float

    @property
    def n_pieces(self) -> int:
        return 1 if self.kind != "pieces" else len(self.pieces)

    @property
    def worst_error_m(self) -> float:
        """The Hausdorff distance between the collision geometry and the mesh (estimated
        from samples of both surfaces)."""
        return max(self.out_worst_m, self.uncovered_m)


def cache_dir() -> Path:
    """Where decompositions are kept: ``$ASSEMBLYLEARN_CACHE``, else ~/.cache/assemblylearn."""
    root = os.environ.get("ASSEMBLYLEARN_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "assemblylearn"


def _key(mesh: trimesh.Trimesh, part: PartConfig, axis: tuple[FloatArray, FloatArray],
         near_m: float) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    h.update(json.dumps([CACHE_VERSION, part.decomposition, part.coacd_threshold,
                         part.max_pieces, [round(float(v), 9) for v in (*axis[0], *axis[1])],
                         round(near_m, 9), _coacd_version()]).encode())
    return h.hexdigest()


def _coacd_version() -> str:
    try:
        return version("coacd")
    except PackageNotFoundError:
        return "none"


def collision_geometry(part: PartConfig, where: str, mesh: trimesh.Trimesh, *,
                       axis_point: FloatArray, axis_dir: FloatArray, near_m: float,
                       cache: Path | None = None) -> PartGeometry:
    """The part's collision geometry (see the module docstring), from the cache if it was
    made before for this mesh and these settings. ``axis_point``/``axis_dir``: the
    insertion axis in the mesh frame; ``near_m``: the radius about it where errors matter
    most (the held part's reach into the hole)."""
    axis_dir = axis_dir / np.linalg.norm(axis_dir)
    key = _key(mesh, part, (axis_point, axis_dir), near_m)
    path = (cache or cache_dir()) / "parts" / f"{key}.json"

    def make() -> PartGeometry:
        t0 = time.perf_counter()
        made = _make(part, where, mesh, axis_point, axis_dir, near_m)
        return dataclasses.replace(made, seconds=time.perf_counter() - t0)

    def load(data: dict[str, Any]) -> PartGeometry:
        pieces = tuple(tuple(tuple(v) for v in p) for p in data["pieces"])
        return PartGeometry(**{**data, "pieces": pieces})

    return cached_json(path, make=make, load=load, dump=asdict)


T = TypeVar("T")


def cached_json(path: Path, *, make: Callable[[], T], load: Callable[[dict[str, Any]], T],
                dump: Callable[[T], dict[str, Any]]) -> T:
    """What ``path`` holds (``load`` of its JSON), else ``make()``, written there whole or not
    at all (a second process may be making the same); an unreadable entry is made again."""
    if path.is_file():
        try:
            return load(json.loads(path.read_text()))
        except (ValueError, TypeError, KeyError):
            pass
    value = make()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(dump(value)))
    tmp.replace(path)
    return value


def _make(part: PartConfig, where: str, mesh: trimesh.Trimesh, axis_point: FloatArray,
          axis_dir: FloatArray, near_m: float) -> PartGeometry:
    mode = part.decomposition
    errors = _Errors(mesh, axis_point, axis_dir, near_m)
    if mode in ("auto", "primitive"):
        for fit in (_box_fit, _cylinder_fit):
            kind, prim, prim_mesh = fit(mesh)
            if errors.fills(prim_mesh):
                continue
            out, uncovered = errors.of_meshes([prim_mesh])
            if max(out[1], uncovered) <= PRIMITIVE_TOLERANCE_M:
                return PartGeometry(kind=kind, method="primitive", pieces=(), primitive=prim,
                                    volume_m3=float(mesh.volume), out_near_m=out[0],
                                    out_worst_m=out[1], uncovered_m=uncovered, seconds=0.0)
        if mode == "primitive":
            raise ConfigError(f"{where} ({part.path}): is neither a box nor a cylinder within "
                              f"{PRIMITIVE_TOLERANCE_M * 1e3:g} mm; use decomposition = 'auto'")
    if mode in ("auto", "hull"):
        hull = mesh.convex_hull
        out, uncovered = errors.of_meshes([hull])
        if mode == "hull" or (not errors.fills(hull) and out[1] <= PRIMITIVE_TOLERANCE_M):
            return _pieces("hull", [hull], mesh, out, uncovered)
    if mode == "coacd":
        hulls = decompose.coacd_pieces(mesh, part.coacd_threshold, part.max_pieces)
        out, uncovered = errors.of_meshes(hulls)
        return _pieces(f"coacd (threshold {part.coacd_threshold:g})", hulls, mesh, out,
                       uncovered)
    hulls, approximate, n_coacd, solids = _by_solids(part, mesh, axis_point, axis_dir, near_m)
    # the exact cuts' hulls are the cuts (within CONVEX_DENT_M); only CoACD's are measured
    out, _ = errors.of_meshes(approximate) if approximate else ((0.0, 0.0), 0.0)
    uncovered = errors.uncovered(hulls)
    method = solids + f"sectors ({len(hulls)})" + (f", CoACD on {n_coacd}" if n_coacd else "")
    return _pieces(method, hulls, mesh, out, uncovered)


def _by_solids(part: PartConfig, mesh: trimesh.Trimesh, axis_point: FloatArray,
               axis_dir: FloatArray, near_m: float
               ) -> tuple[list[trimesh.Trimesh], list[trimesh.Trimesh], int, str]:
    """The sectors' pieces (``decompose.sectors``): for a part of several solids (a gear's
    pin teeth apart from its web) each convex solid is its own hull, exactly, and only the
    others are cut. Also what the method's name says of the solids ("" for one)."""
    hulls: list[trimesh.Trimesh] = []
    approximate: list[trimesh.Trimesh] = []
    rest: list[trimesh.Trimesh] = []
    n_coacd = 0
    bodies = mesh.split(only_watertight=False)
    for body in bodies if len(bodies) > 1 else [mesh]:
        body_hull = body.convex_hull
        if len(bodies) > 1 and (body_hull.volume - body.volume
                                <= CONVEX_VOLUME_FRACTION * body.volume):
            hulls.append(body_hull)
        else:
            rest.append(body)
    for body in rest:
        made, approx, n = decompose.sectors(body, axis_point, axis_dir, near_m, part)
        hulls, approximate, n_coacd = hulls + made, approximate + approx, n_coacd + n
    solids = f"{len(bodies)} solids, {len(bodies) - len(rest)} convex; " if len(bodies) > 1 else ""
    return hulls, approximate, n_coacd, solids


def _pieces(method: str, hulls: list[trimesh.Trimesh], mesh: trimesh.Trimesh,
            out: tuple[float, float], uncovered: float) -> PartGeometry:
    pieces = tuple(tuple((float(x), float(y), float(z)) for x, y, z in h.vertices) for h in hulls)
    return PartGeometry(kind="pieces", method=method, pieces=pieces, primitive={},
                        volume_m3=float(mesh.volume), out_near_m=out[0], out_worst_m=out[1],
                        uncovered_m=uncovered, seconds=0.0)


def _box_fit(mesh: trimesh.Trimesh) -> tuple[str, dict[str, list[float]], trimesh.Trimesh]:
    obb = mesh.bounding_box_oriented
    tf = np.asarray(obb.primitive.transform)
    half = np.asarray(obb.primitive.extents) / 2
    quat = rotations.matrix_to_quat_wxyz(tf[:3, :3])
    prim = {"size": half.tolist(), "pos": tf[:3, 3].tolist(), "quat": list(map(float, quat))}
    return "box", prim, obb.to_mesh()


def _cylinder_fit(mesh: trimesh.Trimesh) -> tuple[str, dict[str, list[float]], trimesh.Trimesh]:
    """The cylinder about the oriented box's odd axis (the one whose extent differs most
    from the other two), as wide as the other two's mean."""
    obb = mesh.bounding_box_oriented
    tf = np.asarray(obb.primitive.transform).copy()
    ext = np.asarray(obb.primitive.extents, float)
    k = int(np.argmax([abs(ext[i] - (ext[(i + 1) % 3] + ext[(i + 2) % 3]) / 2) for i in range(3)]))
    axes = [(k + 1) % 3, (k + 2) % 3, k]  # the cylinder's z along the odd axis
    rot = tf[:3, :3][:, axes]
    if np.linalg.det(rot) < 0:
        rot[:, 0] *= -1
    tf[:3, :3] = rot
    r, h = float(ext[axes[0]] + ext[axes[1]]) / 4, float(ext[k])
    quat = rotations.matrix_to_quat_wxyz(rot)
    prim = {"size": [r, h / 2], "pos": tf[:3, 3].tolist(), "quat": list(map(float, quat))}
    fit = trimesh.creation.cylinder(radius=r, height=h, sections=256, transform=tf)
    return "cylinder", prim, fit


class _Errors:
    """Distances between a candidate collision geometry and the mesh, from samples: each
    piece's surface at about ``SAMPLE_SPACING_M`` near the axis (where a hole's clearance
    is), and the mesh's own surface."""

    def __init__(self, mesh: trimesh.Trimesh, axis_point: FloatArray, axis_dir: FloatArray,
                 near_m: float) -> None:
        self.mesh = mesh
        self.query = trimesh.proximity.ProximityQuery(mesh)
        self.axis = (axis_point, axis_dir)
        self.near_m = near_m
        samples, _ = trimesh.sample.sample_surface(mesh, SURFACE_SAMPLES, seed=0)
        self.surface = np.vstack([samples, mesh.vertices])
        self.volume = float(mesh.volume)
        self.area = float(mesh.area)

    def of_meshes(self, hulls: list[trimesh.Trimesh]) -> tuple[tuple[float, float], float]:
        """((farthest out near the axis, anywhere), the mesh's farthest point uncovered)."""
        near_pts, far_pts = [], []
        for h in hulls:
            n = int(np.clip(h.area / SAMPLE_SPACING_M ** 2, PIECE_SAMPLES, MAX_PIECE_SAMPLES))
            s, _ = trimesh.sample.sample_surface(h, n, seed=0)
            p = np.vstack([s, h.vertices])
            _, radius = decompose.azimuths(p, *self.axis)
            near_pts.append(p[radius <= self.near_m])
            far = p[radius > self.near_m]
            far_pts.append(far[:: max(1, len(far) // PIECE_SAMPLES)])
        near = np.vstack(near_pts)
        far = np.vstack(far_pts)
        out_near = np.maximum(0.0, -self.query.signed_distance(near)) if len(near) else np.zeros(1)
        out_far = np.maximum(0.0, -self.query.signed_distance(far)) if len(far) else np.zeros(1)
        worst_near = float(out_near.max())
        return (worst_near, max(worst_near, float(out_far.max()))), self.uncovered(hulls)

    def uncovered(self, hulls: list[trimesh.Trimesh]) -> float:
        """The mesh's farthest sampled point outside every piece."""
        gap = np.full(len(self.surface), np.inf)
        for h in hulls:  # outside a convex piece: the largest of its planes' distances
            eq = np.hstack([h.face_normals, -np.sum(h.face_normals * h.triangles[:, 0], axis=1,
                                                    keepdims=True)])
            d = np.max(self.surface @ eq[:, :3].T + eq[:, 3], axis=1)
            gap = np.minimum(gap, np.maximum(d, 0.0))
        return float(gap.max())

    def fills(self, hull: trimesh.Trimesh) -> bool:
        """Whether one convex shape holds more than the mesh (a hole, a dent, a step)."""
        return float(hull.volume) - self.volume > decompose.CONVEX_DENT_M * self.area
