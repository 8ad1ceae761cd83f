"""Which finished trial an optimization returns: the recommendation rule.

Whatever the rule, a stage never returns a trial the robot saw fail (its cost penalised it:
a safety stop, e_z over the threshold, a push that did not end home). When every trial
failed it returns its first one, the parameters the robot had (each stage starts at its
nominal point), never the best of the failures: an optimization that found nothing better
must not leave the robot worse than it was. The rule ranks the trials the robot saw
succeed:

``observed``: by J. The insertion's trials restart from one saved state and are
deterministic, so for them the best J is the best measurement.

``model``: by the posterior mean of a GP fitted to all the trials (the same
``SingleTaskGP`` the ``bo`` engine uses, noise learned), so that a trial's neighbours vote:
a success among failing neighbours ranks below one in a region that works throughout. Only
evaluated parameters are returned: the robot has run each of them at least once.

The model's lengthscales are kept above ``MIN_LENGTHSCALE`` of each range: fitted freely
to a few dozen trials with rare failures, the GP may explain a lucky trial as a narrow peak;
with the floor it averages over neighbourhoods a third of a range wide (chosen on seed 0's
pushes, before the rule was restricted to successes).

The push is noisy (each trial meets the installed gear at a tooth phase of its own), so
its best J may be a lucky draw. Its optimization ends by running its best candidates again
(``optimize_skill``: the confirmation), and ``confirmed`` picks the one that succeeded most
often over all its runs; where no push trial ran the nominal push (it lies outside the
push's ranges), the confirmation runs it too, and a candidate whose share of successful runs
is smaller than the nominal push's is not returned.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np

from assemblylearn.optimization.bo_engine import _import_botorch, fit_gp, seeded_torch
from assemblylearn.optimization.engine import derived_seed
from assemblylearn.optimization.space import SearchSpace
from assemblylearn.optimization.trial import TrialEntry

RECOMMENDATIONS = ("observed", "model")
# below this many trials a GP's noise and lengthscales are guesses: rank by J
MIN_TRIALS_FOR_MODEL = 5
MIN_LENGTHSCALE = 0.35  # of the unit cube; see the module docstring


def recommend(entries: list[TrialEntry], space: SearchSpace, rule: str, *, seed: int = 0,
              nominal: int = 0) -> TrialEntry | None:
    """The trial to return under ``rule`` (``observed`` or ``model``); None if no trial."""
    ranked = rank(entries, space, rule, seed=seed, nominal=nominal)
    return ranked[0] if ranked else None


def rank(entries: Sequence[TrialEntry], space: SearchSpace, rule: str, *, seed: int = 0,
         nominal: int = 0) -> list[TrialEntry]:
    """The trials the robot saw succeed, best first under ``rule``, each parameter set once
    (its best-ranked trial); if none did, the stage's nominal point alone (trial
    ``nominal``, by default the first: what the robot had before it; the first trial until
    the nominal one ran)."""
    if rule not in RECOMMENDATIONS:
        raise ValueError(f"recommendation must be one of {RECOMMENDATIONS}, got {rule!r}")
    entries = list(entries)
    if not entries:
        return []
    score = np.array([e.value for e in entries], dtype=float)
    if rule == "model" and len(entries) >= MIN_TRIALS_FOR_MODEL \
            and np.ptp(score) > 1e-12 * max(1.0, float(np.max(np.abs(score)))):
        mean = posterior_mean(space, [e.params for e in entries], score, seed=seed)
        if mean is not None:
            score = mean
    ok = [i for i, e in enumerate(entries) if not e.penalized]
    if not ok:
        return [entries[nominal if nominal < len(entries) else 0]]
    order = sorted(ok, key=lambda i: (-score[i], i))
    out: list[TrialEntry] = []
    seen: set[tuple[tuple[str, float], ...]] = set()
    for i in order:
        key = tuple(sorted(entries[i].params.items()))
        if key not in seen:
            seen.add(key)
            out.append(entries[i])
    return out


def confirmed(candidates: Sequence[TrialEntry], reruns: Sequence[TrialEntry],
              label: str = "repeat", reference: dict[str, float] | None = None
              ) -> TrialEntry | None:
    """The candidate that succeeded most often over its own trial and its re-runs (ties:
    the higher mean J, then the earlier candidate); None without candidates.

    reruns: trials whose parameters are a candidate's plus ``label`` (the re-run's number).
    reference: the parameters the robot had (the nominal push), run among ``reruns`` as
        well: if the share of its runs that succeeded is larger than the pick's, its first
        run is returned instead (its parameters without ``label``), so that a candidate
        that did worse than the robot's own skill, as the robot measured both, is not
        returned. A tie keeps the candidate.
    """
    def runs_of(params: dict[str, float]) -> list[TrialEntry]:
        return [r for r in reruns if {n: v for n, v in r.params.items() if n != label} == params]

    best: tuple[int, float, int] | None = None
    pick: TrialEntry | None = None
    share = 0.0
    for k, cand in enumerate(candidates):
        runs = [cand] + runs_of(cand.params)
        n_ok = sum(not r.penalized for r in runs)
        key = (n_ok, float(np.mean([r.value for r in runs])), -k)
        if best is None or key > best:
            best, pick, share = key, cand, n_ok / len(runs)
    own = runs_of(reference) if reference is not None and pick is not None else []
    if own and sum(not r.penalized for r in own) / len(own) > share:
        params = {n: v for n, v in own[0].params.items() if n != label}
        return dataclasses.replace(own[0], params=params)
    return pick


@contextmanager
def _fitted(space: SearchSpace, params: list[dict[str, float]], values: np.ndarray, *,
            seed: int, salt: int) -> Iterator[tuple[dict[str, Any], Any, Any]]:
    """BoTorch, the trials in the unit cube and the GP fitted to them (None if the fit
    failed), under a torch seed from (``seed``, the number of trials, ``salt``)."""
    bt = _import_botorch()
    torch = bt["torch"]
    x = np.array([space.to_unit(p) for p in params], dtype=float)  # (n, d)
    with seeded_torch(torch, derived_seed(seed, len(params), salt)):
        train_x = torch.tensor(x, dtype=torch.float64)
        train_y = torch.tensor(values.reshape(-1, 1), dtype=torch.float64)
        yield bt, train_x, fit_gp(bt, train_x, train_y, min_lengthscale=MIN_LENGTHSCALE)


def posterior_mean(space: SearchSpace, params: list[dict[str, float]], values: np.ndarray, *,
                   seed: int = 0) -> np.ndarray | None:
    """The GP's posterior mean of J at each of ``params`` (n,), or None if no fit."""
    with _fitted(space, params, values, seed=seed, salt=0x5EC) as (bt, train_x, gp):
        if gp is None:
            return None
        with bt["torch"].no_grad(), warnings.catch_warnings():
            # near-duplicate trials may need jitter on the Cholesky factor
            warnings.simplefilter("ignore", bt["NumericalWarning"])
            mean = gp.posterior(train_x).mean.reshape(-1).numpy()
    return mean if np.all(np.isfinite(mean)) else None


def expected_improvement_left(space: SearchSpace, params: list[dict[str, float]],
                              values: np.ndarray, incumbent: float, *, seed: int = 0,
                              n_candidates: int = 1024) -> float | None:
    """The largest expected improvement over J = ``incumbent`` that the GP fitted to the
    trials (as ``posterior_mean`` fits it) sees anywhere in the space: the maximum of the
    analytic EI over a scrambled Sobol set of ``n_candidates`` points and the trials
    themselves, in J's units; None if the GP could not be fitted."""
    with _fitted(space, params, values, seed=seed, salt=0xE1) as (bt, train_x, gp):
        if gp is None:
            return None
        torch = bt["torch"]
        sobol = torch.quasirandom.SobolEngine(space.dim, scramble=True,
                                              seed=derived_seed(seed, len(params), 0xE2))
        cand = torch.cat([sobol.draw(n_candidates, dtype=torch.float64), train_x])
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore", bt["NumericalWarning"])
            post = gp.posterior(cand)
            mean = post.mean.reshape(-1)
            sd = post.variance.clamp_min(1e-18).sqrt().reshape(-1)
            normal = torch.distributions.Normal(torch.zeros(()), torch.ones(()))
            z = (mean - incumbent) / sd
            ei = (sd * normal.log_prob(z).exp() + (mean - incumbent) * normal.cdf(z)).numpy()
    return float(np.max(ei)) if np.all(np.isfinite(ei)) else None
