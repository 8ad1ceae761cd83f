"""``LearningConfig``: every hyperparameter of the nominal-trajectory learner.

The defaults are the paper's (§III: 32 sub-intervals, a 16-vector codebook, a 5-state
left-to-right discrete HMM, a cubic smoothing spline) and docs/design.md's (8 STFT bins). A TOML
file either holds the keys at its top level or under a ``[learning]`` table::

    [learning]
    n_subintervals = 32
    codebook_size = 16
    selection = "hmm+consistency"
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from assemblylearn.config import load_toml, require
from assemblylearn.errors import ConfigError

Selection = Literal["hmm", "hmm+consistency"]
SELECTIONS: tuple[Selection, ...] = ("hmm", "hmm+consistency")
Topology = Literal["left-right", "ergodic"]
SplineRule = Literal["gcv", "cutoff", "fixed"]


@dataclass(frozen=True, kw_only=True)
class LearningConfig:
    """Hyperparameters of the per-DoF selection chain and of the smoothing spline.

    n_subintervals: equal-duration sub-intervals per demonstration (paper: 32); one STFT
        spectrum, one codebook symbol and one HMM observation each.
    n_bins: magnitude bins kept per spectrum, from 0 Hz up (docs/design.md: 8).
    min_segment_samples: a sub-interval must hold at least this many samples, so that
        its one-sided spectrum has ``n_bins`` bins (2 (n_bins − 1) + 1 is the least) and the
        Hann window spans more than a few samples.
    codebook_size: LBG code vectors (paper: 16) = the HMM's symbol alphabet; any size ≥ 2,
        powers of two are not required (the codebook grows one split at a time).
    lbg_epsilon: relative size of the LBG split perturbation, ``c ± ε σ N(0, 1)`` with σ the
        per-feature spread of the cell being split.
    lbg_max_lloyd_iter: Lloyd refinement passes after each split (stops earlier once no
        feature vector changes cell).
    n_states: HMM hidden states (paper: 5).
    topology: ``left-right`` (paper; a state moves only to itself or the next one) or
        ``ergodic`` (every transition allowed), both initialised deterministically.
    stay_probability: None for the dwell that spreads the sub-intervals evenly over the
        states (1 − n_states / n_subintervals), or a value in (0, 1).
    n_iter, tol_nats: Baum–Welch iterations and stopping tolerance on the total
        log-likelihood [nats]. hmmlearn's defaults (10, 1e-2) stop long before EM has
        settled while reporting convergence.
    tie_tol_nats: log-likelihoods closer than this to the best count as tied; ties are
        broken by the lower quantisation distortion, then the lower index.
    seed: seeds the LBG split perturbations (the only random draw of the chain).
    selection: ``hmm`` (the paper's rule: the maximum log-likelihood) or
        ``hmm+consistency`` (also penalises a demonstration that strays from the others).
    consistency_weight, consistency_threshold: that penalty is ``w · n_subintervals ·
        max(0, r − r0)²`` [nats], r a demonstration's distance from the others relative to
        the typical one's; see ``assemblylearn.learning.selection``.
    spline_rule: ``gcv`` (generalised cross-validation chooses the smoothing parameter),
        ``cutoff`` (λ that halves the amplitude at ``spline_cutoff_hz``) or ``fixed``
        (``spline_lam_s3`` as given).
    spline_cutoff_hz: the half-amplitude frequency [Hz] of the ``cutoff`` rule.
    spline_lam_s3: the smoothing parameter λ [s³] of ``Σ (y − f)² + λ ∫ f''² dt`` for the
        ``fixed`` rule.
    spline_block_s: the spline is fitted to means over blocks of this duration [s] (knots
        every block); 0 fits every sample. See ``assemblylearn.learning.smoothing``.
    """

    n_subintervals: int = 32
    n_bins: int = 8
    min_segment_samples: int = 16
    codebook_size: int = 16
    lbg_epsilon: float = 0.05
    lbg_max_lloyd_iter: int = 100
    n_states: int = 5
    topology: Topology = "left-right"
    stay_probability: float | None = None
    n_iter: int = 300
    tol_nats: float = 1e-4
    tie_tol_nats: float = 1e-9
    seed: int = 0
    selection: Selection = "hmm"
    consistency_weight: float = 1.0
    consistency_threshold: float = 1.5
    spline_rule: SplineRule = "gcv"
    spline_cutoff_hz: float = 3.0
    spline_lam_s3: float = 1e-6
    spline_block_s: float = 0.01

    def __post_init__(self) -> None:
        require(self.n_subintervals >= 2, f"n_subintervals must be >= 2, got {self.n_subintervals}")
        require(self.n_bins >= 1, f"n_bins must be >= 1, got {self.n_bins}")
        require(self.min_segment_samples >= 2 * (self.n_bins - 1) + 1,
                f"min_segment_samples must be >= 2 (n_bins - 1) + 1 = {2 * (self.n_bins - 1) + 1} "
                f"so that a sub-interval's spectrum has n_bins = {self.n_bins} bins, "
                f"got {self.min_segment_samples}")
        require(self.codebook_size >= 2, f"codebook_size must be >= 2, got {self.codebook_size}")
        require(0 < self.lbg_epsilon < 1, f"lbg_epsilon must be in (0, 1), got {self.lbg_epsilon}")
        require(self.lbg_max_lloyd_iter >= 1,
                f"lbg_max_lloyd_iter must be >= 1, got {self.lbg_max_lloyd_iter}")
        require(2 <= self.n_states <= self.n_subintervals,
                f"n_states must be in [2, n_subintervals = {self.n_subintervals}], "
                f"got {self.n_states}")
        require(self.topology in ("left-right", "ergodic"),
                f"topology must be 'left-right' or 'ergodic', got {self.topology!r}")
        require(self.stay_probability is None or 0 < self.stay_probability < 1,
                f"stay_probability must be in (0, 1) or absent, got {self.stay_probability}")
        require(self.n_iter >= 1, f"n_iter must be >= 1, got {self.n_iter}")
        require(self.tol_nats > 0, f"tol_nats must be > 0, got {self.tol_nats}")
        require(self.tie_tol_nats >= 0, f"tie_tol_nats must be >= 0, got {self.tie_tol_nats}")
        require(self.seed >= 0, f"seed must be >= 0, got {self.seed}")
        require(self.selection in SELECTIONS,
                f"selection must be one of {SELECTIONS}, got {self.selection!r}")
        require(self.consistency_weight >= 0,
                f"consistency_weight must be >= 0, got {self.consistency_weight}")
        require(self.consistency_threshold >= 0,
                f"consistency_threshold must be >= 0, got {self.consistency_threshold}")
        require(self.spline_rule in ("gcv", "cutoff", "fixed"),
                f"spline_rule must be 'gcv', 'cutoff' or 'fixed', got {self.spline_rule!r}")
        require(self.spline_cutoff_hz > 0,
                f"spline_cutoff_hz must be > 0, got {self.spline_cutoff_hz}")
        require(self.spline_lam_s3 > 0, f"spline_lam_s3 must be > 0, got {self.spline_lam_s3}")
        require(self.spline_block_s >= 0, f"spline_block_s must be >= 0, got {self.spline_block_s}")

    @property
    def stay(self) -> float:
        """The HMM's initial self-transition probability."""
        if self.stay_probability is not None:
            return self.stay_probability
        return 1.0 - self.n_states / self.n_subintervals

    @property
    def min_samples(self) -> int:
        """The fewest samples a demonstration may have: n_subintervals full sub-intervals."""
        return self.n_subintervals * self.min_segment_samples


def load_learning_config(path: str | Path) -> LearningConfig:
    """``LearningConfig`` from a TOML file: its ``[learning]`` table if it has one, else its
    top level. Unknown keys and bad values raise ``ConfigError`` naming file and field."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError as exc:
        raise ConfigError(f"{path}: no such config file") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from exc
    table = "learning" if isinstance(data.get("learning"), dict) else None
    return load_toml(LearningConfig, path, table=table)
