"""Which finished trial an optimization returns: the recommendation rule.

``observed``: the trial with the highest J. With a noisy objective that is the luckiest
draw rather than the best parameters: a pushing trial meets the installed gear at a tooth
phase of its own, and parameters that pressed home at a lucky phase may be stopped by the
force reflex at an unlucky one, which the single best J cannot show.

``model``: the finished trial with the highest posterior mean of a GP fitted to all the
trials (the same ``SingleTaskGP`` the ``bo`` engine uses, noise learned), so that a
trial's neighbours vote: a lucky J among failing neighbours is pulled down, a region that
works at every phase stands out. It is the usual recommendation of noisy Bayesian
optimization, and it applies to every engine's trials, so that engines are compared on
how they search rather than on how they pick. Only evaluated parameters are returned: the
robot has run each of them at least once.

The model's lengthscales are kept above ``MIN_LENGTHSCALE`` of each range: fitted freely
to a few dozen trials with rare failures, the GP may explain a lucky trial as a narrow peak
and return it; with the floor it averages over neighbourhoods a third of a range wide. On
the pushes of 7 subjects (re-using their trials, 10 executions each) the floor raised the
optimized skill's successes from 63 to 67 of 70.
"""

from __future__ import annotations

import warnings

import numpy as np

from assemblylearn.optimization.engine import derived_seed
from assemblylearn.optimization.space import SearchSpace
from assemblylearn.optimization.trial import TrialEntry, best_entry

RECOMMENDATIONS = ("observed", "model")
# below this many trials a GP's noise and lengthscales are guesses: take the best J
MIN_TRIALS_FOR_MODEL = 5
MIN_LENGTHSCALE = 0.35  # of the unit cube; see the module docstring


def recommend(entries: list[TrialEntry], space: SearchSpace, rule: str, *, seed: int = 0
              ) -> TrialEntry | None:
    """The trial to return under ``rule`` (``observed`` or ``model``); None if no trial."""
    if rule not in RECOMMENDATIONS:
        raise ValueError(f"recommendation must be one of {RECOMMENDATIONS}, got {rule!r}")
    if rule == "observed" or len(entries) < MIN_TRIALS_FOR_MODEL:
        return best_entry(entries)
    y = np.array([e.value for e in entries], dtype=float)
    if np.ptp(y) <= 1e-12 * max(1.0, float(np.max(np.abs(y)))):
        return best_entry(entries)
    mean = posterior_mean(space, [e.params for e in entries], y, seed=seed)
    if mean is None:
        return best_entry(entries)
    return entries[int(np.argmax(mean))]


def posterior_mean(space: SearchSpace, params: list[dict[str, float]], values: np.ndarray, *,
                   seed: int = 0) -> np.ndarray | None:
    """The GP's posterior mean of J at each of ``params`` (n,), or None if no fit."""
    from assemblylearn.optimization.bo_engine import _import_botorch, fit_gp, seeded_torch

    bt = _import_botorch()
    torch = bt["torch"]
    x = np.array([space.to_unit(p) for p in params], dtype=float)  # (n, d)
    with seeded_torch(torch, derived_seed(seed, len(params), 0x5EC)):
        train_x = torch.tensor(x, dtype=torch.float64)
        train_y = torch.tensor(values.reshape(-1, 1), dtype=torch.float64)
        gp = fit_gp(bt, train_x, train_y, min_lengthscale=MIN_LENGTHSCALE)
        if gp is None:
            return None
        with torch.no_grad(), warnings.catch_warnings():
            # near-duplicate trials may need jitter on the Cholesky factor
            warnings.simplefilter("ignore", bt["NumericalWarning"])
            mean = gp.posterior(train_x).mean.reshape(-1).numpy()
    return mean if np.all(np.isfinite(mean)) else None
