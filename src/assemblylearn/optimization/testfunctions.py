"""Synthetic objectives shaped like the real problem, to test and compare the engines.

``Stage1LikeFunction`` stands in for insertion stage 1 (x, y ± 7.5 mm, ψ ± 5°): a small
success basin (the gear finds the hole: a disc of ``capture_radius_m`` around the true
hole, with ψ within ``psi_tolerance_rad``) inside a flat penalty plateau (the gear rests on
the shaft top, e_z crosses its threshold about a second into the trial, and the cost is
dominated by G_L e^{−t/T}). A pilot on the simulator found exactly this: outside a capture
radius of ~2.5 mm the height error is flat and nothing points toward the hole, and the
success region is ≈ 5 % of the box. Inside the basin J rises toward the hole's centre.

Noise is a fixed function of the parameters (seeded from their bits), so a trial run
again with the same parameters gives the same J, as resuming needs, while nearby points
see independent noise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from assemblylearn.optimization.config import Stage1Config
from assemblylearn.optimization.costs import failure_penalty
from assemblylearn.optimization.space import SearchSpace, insertion_stage1_space
from assemblylearn.optimization.trial import TrialOutcome


def _param_rng(seed: int, values: Mapping[str, float]) -> np.random.Generator:
    """A generator determined by ``seed`` and the exact float values of ``values``."""
    bits = np.asarray([float(values[k]) for k in sorted(values)], dtype=np.float64)
    words = np.frombuffer(bits.tobytes(), dtype=np.uint32)
    return np.random.default_rng([seed, *(int(w) for w in words)])


@dataclass(frozen=True, kw_only=True)
class Stage1LikeFunction:
    """Stage-1-like objective over ``space`` (parameters ``x_m``, ``y_m``, ``psi_rad``).

    hole_x_m, hole_y_m, hole_psi_rad: where the insertion succeeds best [m, m, rad].
    capture_radius_m: radius of the success disc in x, y [m].
    psi_tolerance_rad: |ψ − ψ_hole| within which a gear in the disc goes on [rad].
    penalty_gain: G_L; subtask_time_s: T; plateau_failure_time_s: when the e_z test fails
        a gear resting on the shaft top [s]; time_jitter_s: its trial-to-trial spread [s].
    noise: standard deviation of the additive noise on J.
    noise_seed: seeds the noise field.
    """

    space: SearchSpace
    hole_x_m: float
    hole_y_m: float
    hole_psi_rad: float
    capture_radius_m: float = 0.002
    psi_tolerance_rad: float = math.radians(4.0)
    penalty_gain: float = 20.0
    subtask_time_s: float = 4.0
    plateau_failure_time_s: float = 1.0
    time_jitter_s: float = 0.05
    noise: float = 0.05
    noise_seed: int = 0

    @classmethod
    def sample(cls, seed: int, *, x_m: float = 0.0, y_m: float = 0.0, psi_rad: float = 0.0,
               cfg: Stage1Config | None = None) -> Stage1LikeFunction:
        """A function with its hole drawn at random (from ``seed``) in the stage-1 box around
        (x_m, y_m, psi_rad), the whole disc inside the box and ψ_hole within ± 1°."""
        space = insertion_stage1_space(x_m=x_m, y_m=y_m, psi_rad=psi_rad, cfg=cfg)
        rng = np.random.default_rng(seed)
        r = cls.capture_radius_m
        px, py = space["x_m"], space["y_m"]
        return cls(space=space,
                   hole_x_m=float(rng.uniform(px.low + r, px.high - r)),
                   hole_y_m=float(rng.uniform(py.low + r, py.high - r)),
                   hole_psi_rad=psi_rad + float(rng.uniform(-1.0, 1.0)) * math.radians(1.0),
                   noise_seed=seed)

    def distance_m(self, params: Mapping[str, float]) -> float:
        """Lateral distance of the setpoint from the hole [m]."""
        return math.hypot(params["x_m"] - self.hole_x_m, params["y_m"] - self.hole_y_m)

    def in_basin(self, params: Mapping[str, float]) -> bool:
        """Whether ``params`` lie in the success basin."""
        return (self.distance_m(params) <= self.capture_radius_m
                and abs(params["psi_rad"] - self.hole_psi_rad) <= self.psi_tolerance_rad)

    def basin_fraction(self) -> float:
        """The basin's share of the box (disc area × ψ interval, clipped to the box)."""
        px, py, pp = self.space["x_m"], self.space["y_m"], self.space["psi_rad"]
        disc = math.pi * self.capture_radius_m ** 2 / (px.width * py.width)
        lo = max(pp.low, self.hole_psi_rad - self.psi_tolerance_rad)
        hi = min(pp.high, self.hole_psi_rad + self.psi_tolerance_rad)
        return disc * max(0.0, hi - lo) / pp.width

    def __call__(self, params: dict[str, float]) -> TrialOutcome:
        rng = _param_rng(self.noise_seed, params)
        d = self.distance_m(params)
        dpsi = abs(params["psi_rad"] - self.hole_psi_rad)
        if self.in_basin(params):
            value = -(1.0 + (d / self.capture_radius_m) ** 2 + 0.5 * (dpsi / self.psi_tolerance_rad) ** 2)
            return TrialOutcome(value=value + self.noise * float(rng.standard_normal()),
                                terms={"distance_m": d, "L": 0.0}, status="success")
        t_fail = self.plateau_failure_time_s + self.time_jitter_s * float(rng.standard_normal())
        penalty = failure_penalty(t_fail, self.subtask_time_s)
        value = -(1.2 + self.penalty_gain * penalty)
        return TrialOutcome(value=value + self.noise * float(rng.standard_normal()),
                            terms={"distance_m": d, "L": penalty}, status="failed",
                            reason=f"e_z over threshold at t={t_fail:.3f} s", penalized=True)
