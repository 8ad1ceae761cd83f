"""Per-DoF selection of the nominal demonstration: features → codebook → HMM → rule.

For one Cartesian DoF, independently of the others (paper §III): the demonstrations'
sub-interval features (``features``) are quantised by one LBG codebook trained on all of
them (``lbg``), one discrete HMM is trained on the resulting symbol sequences (``hmm``),
and each demonstration is scored by its log-likelihood under it. Then a rule picks one:

``hmm`` (the paper's)
    The demonstration of maximum log-likelihood ℓ_i.

``hmm+consistency``
    The maximum of ``ℓ_i − w · n_subintervals · max(0, r_i − r0)²`` (defaults w = 1,
    r0 = 1.5). ``r_i = d_i / median(d)``, with d_i the distance demonstration i keeps from
    the others (``relative_deviation``: the median over the others of the lower quartile
    over time of the pointwise distance): ≈ 1 for a typical member, large for one that
    stays away from the rest, as an offset a whole demonstration long does. The HMM cannot
    see such an offset: its spectra are of mean-removed segments, and its levels are
    z-scored over all demonstrations, so a shifted demonstration's symbols are those of its
    neighbours in level. Only a distance well above the typical one (r > r0) is penalised,
    so the HMM's order among consistent demonstrations stands; the penalty is per
    sub-interval like ℓ (a sum over ``n_subintervals`` observations). On synthetic sets
    (``synthetic``), good demonstrations have r < 2 in 95 % of cases, offset ones (10 % of
    the range) r ≈ 7–11 (median per DoF) and r > 2.7 in 95 %: r = 3 costs 72 nats, far
    beyond the HMM's usual margins of a few nats, and r = 1.8 costs 3 nats.

Ties: identical symbol sequences have identical log-likelihoods, and ``argmax`` would
silently take the first. Scores within ``tie_tol`` of the best are tied, and the tie goes
to the demonstration the codebook represents best (lowest mean quantisation distortion),
then to the lowest index.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from assemblylearn.learning.config import LearningConfig, Selection
from assemblylearn.learning.features import dof_features
from assemblylearn.learning.hmm import SymbolHMM, fit_hmm
from assemblylearn.learning.lbg import Codebook, train_lbg

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class DofSelection:
    """What the selection of one DoF computed.

    selected : int
        Index (in the given order) of the chosen demonstration.
    rule : str
        The rule that chose it.
    log_likelihood : array, shape (n_demos,)
        Each demonstration's log-likelihood under the DoF's HMM [nats].
    score : array, shape (n_demos,)
        What the rule maximised (= log_likelihood for ``hmm``) [nats].
    deviation : array, shape (n_demos,)
        Relative deviation r_i from the others (see module docstring) [-].
    distortion : array, shape (n_demos,)
        Mean squared quantisation distortion of each demonstration's features [-].
    symbols : array of int, shape (n_demos, n_subintervals)
    tied : tuple of int
        Demonstrations whose score tied with the best (the selected one among them).
    codebook : Codebook
    hmm : SymbolHMM
    """

    selected: int
    rule: str
    log_likelihood: FloatArray
    score: FloatArray
    deviation: FloatArray
    distortion: FloatArray
    symbols: IntArray
    tied: tuple[int, ...]
    codebook: Codebook
    hmm: SymbolHMM


# the lower quartile: demonstrations rest (or move slowly) for well over a quarter of a
# subtask's recording, where timing differences vanish and only a displacement remains
QUANTILE = 0.25


def relative_deviation(signals: FloatArray) -> FloatArray:
    """r_i = d_i / median(d): how far demonstration i keeps from the others, relative to
    the typical demonstration. ``signals``: shape (n_demos, n_samples); returns (n_demos,).

    d_i is the median over the other demonstrations j of ``D_ij``, the lower quartile over
    time of |x_i(t) − x_j(t)|: the distance the two keep for at least a quarter of the time
    (at rest, at the same place). Timing differences, which make demonstrations differ while
    they move, hardly reach it; an offset shifts every sample, so it does. If the median of d
    is 0 (most demonstrations identical), any demonstration that differs at all gets a large
    finite r instead of an infinite one.
    """
    x = np.asarray(signals, dtype=np.float64)
    n = x.shape[0]
    pair = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            pair[i, j] = pair[j, i] = np.quantile(np.abs(x[i] - x[j]), QUANTILE)
    others = ~np.eye(n, dtype=bool)
    dist = np.array([np.median(pair[i, others[i]]) for i in range(n)])      # (n_demos,)
    span = float(np.ptp(x)) if x.size else 0.0
    floor = 1e-12 * max(span, 1.0)
    return dist / max(float(np.median(dist)), floor)


def consistency_penalty(deviation: FloatArray, *, weight: float, threshold: float,
                        n_subintervals: int) -> FloatArray:
    """``w · n_subintervals · max(0, r − r0)²`` [nats], shape of ``deviation``."""
    return weight * n_subintervals * np.maximum(0.0, np.asarray(deviation) - threshold) ** 2


def pick(score: FloatArray, distortion: FloatArray, *, tie_tol: float) -> tuple[int, tuple[int, ...]]:
    """Index of the best score, ties (within ``tie_tol``) to the lowest distortion, then the
    lowest index; and the tied indices."""
    score = np.asarray(score, dtype=np.float64)
    best = float(np.max(score))
    tied = np.flatnonzero(score >= best - tie_tol)
    order = sorted(tied.tolist(), key=lambda i: (float(distortion[i]), i))
    return order[0], tuple(int(i) for i in tied)


def choose(log_likelihood: FloatArray, deviation: FloatArray, distortion: FloatArray, *,
           rule: Selection, weight: float, threshold: float, n_subintervals: int,
           tie_tol: float) -> tuple[int, FloatArray, tuple[int, ...]]:
    """Apply selection ``rule``: (selected index, score, shape (n_demos,), tied indices)."""
    ll = np.asarray(log_likelihood, dtype=np.float64)
    if rule == "hmm":
        score = ll.copy()
    elif rule == "hmm+consistency":
        score = ll - consistency_penalty(deviation, weight=weight, threshold=threshold,
                                         n_subintervals=n_subintervals)
    else:
        raise ValueError(f"unknown selection rule {rule!r}")
    selected, tied = pick(score, distortion, tie_tol=tie_tol)
    return selected, score, tied


def select_dof(signals: FloatArray, *, rate_hz: float, config: LearningConfig,
               rng: np.random.Generator, rule: Selection | None = None) -> DofSelection:
    """Select one DoF's nominal demonstration.

    Parameters
    ----------
    signals : array, shape (n_demos, n_samples)
        The DoF in every demonstration, on a common time grid [m or rad].
    rate_hz : float
        Sample rate [Hz].
    config : LearningConfig
    rng : numpy.random.Generator
        Draws the LBG split directions (the chain's only randomness).
    rule : the selection rule, or None for ``config.selection``.
    """
    x = np.asarray(signals, dtype=np.float64)
    n_demos = x.shape[0]
    feats = dof_features(x, n_subintervals=config.n_subintervals, n_bins=config.n_bins,
                         rate_hz=rate_hz)                                  # (n_demos, 32, d)
    flat = feats.reshape(-1, feats.shape[-1])                              # (n_demos 32, d)
    codebook = train_lbg(flat, config.codebook_size, epsilon=config.lbg_epsilon, rng=rng,
                         max_lloyd_iter=config.lbg_max_lloyd_iter)
    sym, d2 = codebook.quantise(flat)
    symbols = sym.reshape(n_demos, config.n_subintervals)                 # (n_demos, 32)
    distortion = d2.reshape(n_demos, config.n_subintervals).mean(axis=1)   # (n_demos,)
    model = fit_hmm(symbols, codebook.size, n_states=config.n_states, topology=config.topology,
                    stay=config.stay, n_iter=config.n_iter, tol=config.tol_nats)
    ll = np.array([model.score(s) for s in symbols])                       # (n_demos,)
    deviation = relative_deviation(x)
    use = config.selection if rule is None else rule
    selected, score, tied = choose(ll, deviation, distortion, rule=use,
                                   weight=config.consistency_weight,
                                   threshold=config.consistency_threshold,
                                   n_subintervals=config.n_subintervals,
                                   tie_tol=config.tie_tol_nats)
    return DofSelection(selected=selected, rule=use, log_likelihood=ll, score=score,
                        deviation=deviation, distortion=distortion, symbols=symbols,
                        tied=tied, codebook=codebook, hmm=model)
