"""When a stage stops: at its cap (``fixed``), or earlier, once what it would return is
settled (``settled``).

Every trial on a real cell costs robot time and an operator's attention, so a budget is a
cap and a stage may stop before it. ``settled`` stops a stage after trial n when

* at least ``StopConfig.min_trials`` trials ran, and (``wait_for_design``) the engine's
  design (its given points and space-filling ones, ``Engine.n_design``) and ``patience``
  more,
* the trial the stage would return after n trials (``optimization.recommend``: a trial the
  robot saw succeed, ranked by the stage's rule) is a success, and
* it has been the one the stage would return after each of the last ``patience`` trials:
  that many trials since it became the recommendation did not displace it, and
* the improvement over its J still to expect anywhere in the space is small: the largest
  expected improvement under a GP fitted to all the stage's trials (the one the ``model``
  recommendation fits, ``recommend.expected_improvement_left``) is below
  ``StopConfig.ei_tolerance``, in J's units (each cost term is 1 at its reference scale,
  so 0.05 is a twentieth of one). Patience alone stops a model-guided search that has not
  yet found the optimum's basin; the EI alone trusts a model fitted to few trials.
  ``ei_test = false`` leaves this test out.

Under a small cap the design is most of a stage (2 d + 1 Sobol points after the nominal
one), and a GP fitted to a handful of trials, penalties among them, sees a large
improvement left everywhere, so the waiting and the EI test keep every stage to its cap.
``wait_for_design = false, ei_test = false`` is the rule for small caps: a recommendation
that the next ``patience`` trials, space-filling or suggested, did not displace is kept.

A stage that starts from a simulated twin's point (``--prior-from``) runs it
``StopConfig.prior_runs`` times first (its first ``n_prior`` trials) and stops there when
every one of them succeeded on this cell: the twin's own trials, in its simulator, stand
for the search, and the repeats for the arm's share of it. Where one failed, the stage
goes on, from its nominal point, under the rule above.

For the push, the rule judges its search (the trials before the confirmation) by the
recommendation, which is the confirmation's first candidate; the confirmation then decides
among the candidates and the nominal push, so a settled search may still return another.

The rule reads the stored trials only, so a resumed stage decides as the uninterrupted one
did, and a stage stopped at its cap and resumed with a larger one goes on where it stopped
(a stage the rule stopped stays stopped: the same trials give the same verdict). The rule
changes how many trials run, never which: the suggestions depend on the trials alone.

Written here: a stopping test over the recommendation is a few lines, and no optimization
library has one for a recommendation restricted to observed successes.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from assemblylearn.optimization.config import StopConfig
from assemblylearn.optimization.recommend import expected_improvement_left, recommend
from assemblylearn.optimization.space import SearchSpace
from assemblylearn.optimization.trial import TrialEntry

# the trials so far -> why the stage stops now ("": it goes on)
StopCheck = Callable[[list[TrialEntry]], str]


def stop_check(cfg: StopConfig, space: SearchSpace, recommend_rule: str, *, seed: int,
               n_design: int = 0, n_prior: int = 0) -> StopCheck | None:
    """The test the loop asks after each trial under ``cfg``, or None (``fixed``: the cap
    alone); ``recommend_rule`` and ``seed``: the stage's recommendation; ``n_design``: the
    trials its engine spends before it learns (nothing settles while it explores);
    ``n_prior``: how many of its first trials are a twin's point's runs."""
    if cfg.rule == "fixed":
        return None
    memo: dict[int, int | None] = {}

    def picked(trials: list[TrialEntry], n: int) -> int | None:
        if n not in memo:
            entry = recommend(trials[:n], space, recommend_rule, seed=seed)
            memo[n] = None if entry is None or entry.penalized else entry.index
        return memo[n]

    def held_since(trials: list[TrialEntry], best: int, patience: int) -> bool:
        n = len(trials)
        return best <= n - 1 - patience and all(picked(trials, k) == best
                                                for k in range(n - patience, n))

    def prior_held(trials: list[TrialEntry]) -> str:
        if cfg.prior_runs is None or not n_prior or len(trials) < n_prior:
            return ""
        if any(t.penalized for t in trials[:n_prior]):
            return ""
        return (f"settled: the twin's point succeeded in each of its {n_prior} runs on "
                "this cell")

    def settled(trials: list[TrialEntry]) -> str:
        if why := prior_held(trials):
            return why
        n = len(trials)
        design = n_design + cfg.patience if cfg.wait_for_design else 0
        if n < max(cfg.min_trials, design, cfg.patience + 1):
            return ""
        best = picked(trials, n)
        if best is None or not held_since(trials, best, cfg.patience):
            return ""
        held = (f"settled: trial {best} has been the one to return for the last "
                f"{cfg.patience} trials")
        if not cfg.ei_test:
            return held
        ei = expected_improvement_left(space, [t.params for t in trials],
                                       np.array([t.value for t in trials], dtype=float),
                                       trials[best].value, seed=seed)
        if ei is None or ei >= cfg.ei_tolerance:
            return ""
        return f"{held}, and the expected improvement left is {ei:.3g}"

    return settled
