"""Search spaces: named, bounded, unit-carrying parameters, and the paper's three spaces.

Parameter values are absolute and in SI units (m, rad, N/m, N·m/rad): the objective gets
the setpoint it should run, not an offset. Engines work in the unit cube [0, 1]^d, which
``to_unit`` / ``from_unit`` map to and from (one affine map per parameter).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from assemblylearn.errors import OptimizationError
from assemblylearn.optimization.config import PushConfig, Stage1Config, Stage2Config
from assemblylearn.scenario.search import unit_of

FloatArray = NDArray[np.float64]

TRANSLATIONAL_STIFFNESS = ("k_x_n_per_m", "k_y_n_per_m", "k_z_n_per_m")
ROTATIONAL_STIFFNESS = ("k_phi_nm_per_rad", "k_theta_nm_per_rad", "k_psi_nm_per_rad")
SHARED_STIFFNESS = ("k_translational_n_per_m", "k_rotational_nm_per_rad")


@dataclass(frozen=True, kw_only=True)
class Parameter:
    """One search variable: ``low <= value <= high`` [unit]."""

    name: str
    low: float
    high: float
    unit: str

    def __post_init__(self) -> None:
        if not self.name:
            raise OptimizationError("a search parameter needs a name")
        for end in ("low", "high"):  # shown as 0.03, not np.float64(0.03)
            value = getattr(self, end)
            if isinstance(value, np.generic):
                object.__setattr__(self, end, value.item())
        if not (math.isfinite(self.low) and math.isfinite(self.high)):
            raise OptimizationError(f"parameter {self.name!r}: bounds must be finite, "
                                    f"got [{self.low!r}, {self.high!r}]")
        if not self.low < self.high:
            raise OptimizationError(f"parameter {self.name!r}: min {self.low!r} must be below "
                                    f"max {self.high!r}")
        object.__setattr__(self, "low", float(self.low))
        object.__setattr__(self, "high", float(self.high))

    @property
    def width(self) -> float:
        return self.high - self.low


@dataclass(frozen=True)
class SearchSpace:
    """An ordered box of parameters; the order fixes the unit-cube coordinates."""

    parameters: tuple[Parameter, ...]

    def __post_init__(self) -> None:
        if not self.parameters:
            raise OptimizationError("a search space needs at least one parameter")
        names = [p.name for p in self.parameters]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise OptimizationError(f"search space: parameter names repeat: {dup}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def dim(self) -> int:
        return len(self.parameters)

    @property
    def lower(self) -> FloatArray:
        """Lower bounds, shape (d,)."""
        return np.array([p.low for p in self.parameters])

    @property
    def upper(self) -> FloatArray:
        """Upper bounds, shape (d,)."""
        return np.array([p.high for p in self.parameters])

    def __getitem__(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    def _check_keys(self, params: Mapping[str, float]) -> None:
        if set(params) != set(self.names):
            missing = sorted(set(self.names) - set(params))
            extra = sorted(set(params) - set(self.names))
            raise OptimizationError(f"parameters do not match the search space {list(self.names)}: "
                                    f"missing {missing}, unexpected {extra}")

    def to_unit(self, params: Mapping[str, float]) -> FloatArray:
        """Absolute values → unit-cube point, shape (d,) (not clipped)."""
        self._check_keys(params)
        x = np.array([float(params[n]) for n in self.names])
        return (x - self.lower) / (self.upper - self.lower)

    def from_unit(self, u: FloatArray) -> dict[str, float]:
        """Unit-cube point, shape (d,) → absolute values, clipped into the box."""
        u = np.asarray(u, dtype=float).reshape(-1)
        if u.shape != (self.dim,) or not np.all(np.isfinite(u)):
            raise OptimizationError(f"a unit-cube point must be {self.dim} finite values, got {u!r}")
        x = self.lower + np.clip(u, 0.0, 1.0) * (self.upper - self.lower)
        # clip again in absolute units: lower + 1.0 * width can round above upper
        x = np.minimum(np.maximum(x, self.lower), self.upper)
        return {n: float(v) for n, v in zip(self.names, x, strict=True)}

    def contains(self, params: Mapping[str, float]) -> bool:
        self._check_keys(params)
        return all(p.low <= float(params[p.name]) <= p.high for p in self.parameters)

    def same_point(self, a: Mapping[str, float], b: Mapping[str, float]) -> bool:
        """Whether ``a`` and ``b`` name the same values of this space's parameters, to
        ``SAME_POINT_RTOL`` of each range (a trial store's JSON keeps floats exactly, so
        only another engine build differs by more)."""
        return all(abs(float(a[p.name]) - float(b[p.name])) <= SAME_POINT_RTOL * p.width
                   for p in self.parameters)

    def to_json(self) -> list[dict[str, Any]]:
        return [{"name": p.name, "low": p.low, "high": p.high, "unit": p.unit} for p in self.parameters]

    @classmethod
    def from_json(cls, data: Any) -> SearchSpace:
        try:
            return cls(tuple(Parameter(name=str(d["name"]), low=float(d["low"]), high=float(d["high"]),
                                       unit=str(d["unit"])) for d in data))
        except (KeyError, TypeError, ValueError) as exc:
            raise OptimizationError(f"not a search space description: {data!r} ({exc})") from exc


def _around(name: str, centre: float, offsets: tuple[float, float], unit: str,
            scale: float = 1.0) -> Parameter:
    """Parameter ``centre + scale · [offsets]``; ``scale`` converts the config's unit (deg → rad)."""
    centre = float(centre)
    if not math.isfinite(centre):
        raise OptimizationError(f"parameter {name!r}: centre must be finite, got {centre!r}")
    return Parameter(name=name, low=centre + scale * offsets[0], high=centre + scale * offsets[1],
                     unit=unit)


SAME_POINT_RTOL = 1e-9  # ``SearchSpace.same_point``: the same suggestion
SEARCH_PREFIX = "search_"  # stage 1's parameters of the search by touch


def search_values(params: dict[str, float]) -> dict[str, float]:
    """The search's parameters among a stage's parameters (stage 1's ``search_*``)."""
    return {k: v for k, v in params.items() if k.startswith(SEARCH_PREFIX)}



def search_parameter_name(config_name: str) -> str:
    """The space's name of a search parameter (``psi_sweep_deg`` → ``search_psi_sweep_rad``)."""
    return SEARCH_PREFIX + (config_name[:-4] + "_rad" if config_name.endswith("_deg")
                            else config_name)


def insertion_stage1_space(*, x_m: float, y_m: float, psi_rad: float | None,
                           cfg: Stage1Config | None = None, search: bool = False) -> SearchSpace:
    """Insertion stage 1: setpoint x, y [m] and ψ [rad] around the learned final pose x_f
    (``psi_rad`` None: no ψ, for a round part whose turn changes nothing); with ``search``,
    the search's parameters that ``cfg`` gives ranges for (absolute; ψ sweep in rad)."""
    cfg = cfg or Stage1Config()
    deg = math.pi / 180.0
    extra = []
    if search:
        for name, (lo, hi) in cfg.search_ranges().items():
            scale = deg if name.endswith("_deg") else 1.0
            extra.append(Parameter(name=search_parameter_name(name), low=lo * scale,
                                   high=hi * scale, unit=unit_of(search_parameter_name(name))))
    return SearchSpace((
        _around("x_m", x_m, cfg.x_offset_m, "m"),
        _around("y_m", y_m, cfg.y_offset_m, "m"),
        *_psi(psi_rad, cfg.psi_offset_deg),
        *extra,
    ))


def _psi(psi_rad: float | None, offset_deg: tuple[float, float]) -> tuple[Parameter, ...]:
    return () if psi_rad is None else (
        _around("psi_rad", psi_rad, offset_deg, "rad", math.pi / 180.0),)


def insertion_stage2_space(*, x_m: float, y_m: float, psi_rad: float | None, z_f_m: float,
                           cfg: Stage2Config | None = None) -> SearchSpace:
    """Insertion stage 2: x, y, ψ around stage 1's best, z below the learned z_f, and K.

    x_m, y_m, psi_rad: stage 1's best setpoint [m, m, rad] (``psi_rad`` None: no ψ, as in
    stage 1); z_f_m: the learned final height [m]. With ``cfg.stiffness == "per_axis"``
    (default) the space has 10 variables (x, y, z, ψ, K_x, K_y, K_z, K_φ, K_θ, K_ψ), with
    ``shared`` 6 (one translational and one rotational K), one fewer without ψ. D follows
    from K by the damping rule and is not searched.
    """
    cfg = cfg or Stage2Config()
    pose = (
        _around("x_m", x_m, cfg.x_offset_m, "m"),
        _around("y_m", y_m, cfg.y_offset_m, "m"),
        _around("z_m", z_f_m, cfg.z_offset_m, "m"),
        *_psi(psi_rad, cfg.psi_offset_deg),
    )
    kt, kr = cfg.k_translational_n_per_m, cfg.k_rotational_nm_per_rad
    if cfg.stiffness == "per_axis":
        stiff = tuple(Parameter(name=n, low=kt[0], high=kt[1], unit="N/m")
                      for n in TRANSLATIONAL_STIFFNESS) + tuple(
            Parameter(name=n, low=kr[0], high=kr[1], unit="N·m/rad") for n in ROTATIONAL_STIFFNESS)
    else:
        stiff = (Parameter(name=SHARED_STIFFNESS[0], low=kt[0], high=kt[1], unit="N/m"),
                 Parameter(name=SHARED_STIFFNESS[1], low=kr[0], high=kr[1], unit="N·m/rad"))
    return SearchSpace(pose + stiff)


def pushing_space(*, z_opt_m: float, cfg: PushConfig | None = None) -> SearchSpace:
    """Pushing: final setpoint height z [m] below z_opt, K_z [N/m], wiggle amplitude α [rad].

    ψ(t) = ψ_opt + α sin(ω t) with ω = ``cfg.omega_rad_per_s`` (not searched).
    """
    cfg = cfg or PushConfig()
    deg = math.pi / 180.0
    return SearchSpace((
        _around("z_m", z_opt_m, cfg.z_offset_m, "m"),
        Parameter(name="k_z_n_per_m", low=cfg.k_z_n_per_m[0], high=cfg.k_z_n_per_m[1], unit="N/m"),
        Parameter(name="alpha_rad", low=cfg.alpha_deg[0] * deg, high=cfg.alpha_deg[1] * deg,
                  unit="rad"),
    ))


def stiffness_from_params(params: Mapping[str, float], base: FloatArray) -> FloatArray:
    """The 6 stiffnesses K [N/m ×3, N·m/rad ×3] a trial runs with, shape (6,).

    Starts from ``base`` (shape (6,), e.g. the controller's default or stage 2's optimum)
    and overrides what ``params`` holds: per-axis names (``k_x_n_per_m``, ...,
    ``k_psi_nm_per_rad``) set one axis, the shared names set three.
    """
    k = np.array(base, dtype=float).reshape(-1)
    if k.shape != (6,):
        raise OptimizationError(f"base stiffness must have 6 values, got {base!r}")
    if SHARED_STIFFNESS[0] in params:
        k[:3] = float(params[SHARED_STIFFNESS[0]])
    if SHARED_STIFFNESS[1] in params:
        k[3:] = float(params[SHARED_STIFFNESS[1]])
    for i, n in enumerate(TRANSLATIONAL_STIFFNESS + ROTATIONAL_STIFFNESS):
        if n in params:
            k[i] = float(params[n])
    return k
