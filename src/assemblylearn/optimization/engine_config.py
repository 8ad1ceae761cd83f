"""The optimization engines' options: BoTorch's, CMA-ES's and Optuna TPE's
(``[optimization.bo]``, ``[optimization.cma]``, ``[optimization.tpe]``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from assemblylearn.config import require


@dataclass(frozen=True, kw_only=True)
class BoConfig:
    """BoTorch engine options.

    n_initial: Sobol points before the first GP suggestion; None for 2 d + 1 (d variables).
    num_restarts, raw_samples: ``optimize_acqf``'s multi-start L-BFGS-B: starting points
        kept, and quasi-random points scored to choose them.
    mc_samples: quasi-Monte-Carlo samples of qLogNEI's posterior.
    penalty_level: J at or below which a trial is a failure (its penalty G_L L ≥ G_L e^{−1}
        dominates J); while every trial is, the engine goes on with the Sobol sequence
        instead of fitting a GP to penalties and noise. None: no such level (the GP is
        used right after the initial design). ``OptimizationConfig.engine_options`` fills
        it from the stage's cost: −G_L e^{−1}.
    """

    n_initial: int | None = None
    num_restarts: int = 8
    raw_samples: int = 256
    mc_samples: int = 128
    penalty_level: float | None = None

    def __post_init__(self) -> None:
        require(self.n_initial is None or self.n_initial >= 2,
                f"n_initial: at least 2 points are needed to fit a GP, got {self.n_initial!r}")
        require(self.num_restarts >= 1, f"num_restarts: must be ≥ 1, got {self.num_restarts!r}")
        require(self.raw_samples >= self.num_restarts,
                f"raw_samples: must be ≥ num_restarts, got {self.raw_samples!r}")
        require(self.mc_samples >= 1, f"mc_samples: must be ≥ 1, got {self.mc_samples!r}")
        require(self.penalty_level is None or math.isfinite(self.penalty_level),
                f"penalty_level: must be finite or absent, got {self.penalty_level!r}")


@dataclass(frozen=True, kw_only=True)
class CmaConfig:
    """CMA-ES options (in the unit cube of the search space).

    sigma0: initial step size as a fraction of each range; 0.3 puts the mean ± 1.7 σ at
        the bounds, so the first generation covers the box.
    popsize: λ, or None for CMA's default 4 + ⌊3 ln d⌋.
    """

    sigma0: float = 0.3
    popsize: int | None = None

    def __post_init__(self) -> None:
        require(math.isfinite(self.sigma0) and 0 < self.sigma0 <= 1,
                f"sigma0: must be in (0, 1], got {self.sigma0!r}")
        require(self.popsize is None or self.popsize >= 2,
                f"popsize: must be ≥ 2, got {self.popsize!r}")


@dataclass(frozen=True, kw_only=True)
class TpeConfig:
    """Optuna TPE options: random start trials, and whether the Parzen estimators are joint."""

    n_startup_trials: int = 10
    multivariate: bool = True

    def __post_init__(self) -> None:
        require(self.n_startup_trials >= 1,
                f"n_startup_trials: must be ≥ 1, got {self.n_startup_trials!r}")
