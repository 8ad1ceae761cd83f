"""Selection: explicit ties, the consistency rule, and selection quality on flawed sets.

The quality test draws 100 seeded synthetic sets per flaw (5 demonstrations of 10 s at
1 kHz, one of them flawed; ``assemblylearn.learning.synthetic``) and counts, per DoF, how
often each rule selects the flawed demonstration. Run with ``-s`` to see the rates.
"""

from __future__ import annotations

import numpy as np
import pytest

from assemblylearn.learning.config import LearningConfig
from assemblylearn.learning.learner import select_subtask
from assemblylearn.learning.selection import (
    choose,
    consistency_penalty,
    pick,
    relative_deviation,
    select_dof,
)
from assemblylearn.learning.synthetic import FLAWS, synthetic_set
from assemblylearn.seam.plan import DOF_NAMES

N_SETS = 100
MAX_RATE = 0.05   # the bar: a flawed demonstration selected in at most 5 % of sets
RULES = ("hmm", "hmm+consistency")


def test_ties_go_to_the_lowest_distortion_then_the_lowest_index() -> None:
    score = np.array([-10.0, -3.0, -3.0, -3.0 + 1e-12, -7.0])
    assert pick(score, np.array([0.0, 0.5, 0.2, 0.2, 0.0]), tie_tol=1e-9) == (2, (1, 2, 3))
    assert pick(score, np.array([0.0, 0.5, 0.5, 0.5, 0.0]), tie_tol=1e-9) == (1, (1, 2, 3))
    assert pick(score, np.zeros(5), tie_tol=0.0) == (3, (3,))


def test_identical_demonstrations_tie_and_the_tie_is_broken_explicitly() -> None:
    rng = np.random.default_rng(0)
    base = np.cumsum(rng.normal(size=3200)) * 1e-4
    other = base + 0.01 * np.sin(np.linspace(0, 20, 3200))
    x = np.stack([other, base, base, other + rng.normal(0, 1e-3, 3200)])
    sel = select_dof(x, rate_hz=1000.0, config=LearningConfig(), rng=np.random.default_rng(0))
    assert sel.log_likelihood[1] == sel.log_likelihood[2]  # same symbols, same likelihood
    assert sel.tied == (1, 2) and sel.selected == 1  # equal distortion too: the lower index


def test_consistency_penalty_spares_the_typical_and_hits_the_outlier() -> None:
    r = np.array([0.4, 1.0, 1.5, 1.8, 3.0])
    pen = consistency_penalty(r, weight=1.0, threshold=1.5, n_subintervals=32)
    np.testing.assert_allclose(pen, [0.0, 0.0, 0.0, 32 * 0.09, 32 * 2.25])


def test_relative_deviation_sees_an_offset_but_not_a_time_shift() -> None:
    t = np.linspace(0, 10, 10001)
    s = lambda d: np.clip((t - d) / 7, 0, 1)  # noqa: E731 - a ramp starting at d seconds
    x = np.stack([s(0.5), s(0.7), s(0.4), s(0.6), s(0.55) + 0.1])
    r = relative_deviation(x)
    assert r[4] > 5 and np.all(r[:4] < 1.6)


def test_rule_choice_is_deterministic_and_reported() -> None:
    demos, _ = synthetic_set(np.random.default_rng(7), flaw="offset", duration_s=4.0)
    cfg = LearningConfig(selection="hmm+consistency")
    _, a, _ = select_subtask(demos, cfg)
    _, b, _ = select_subtask(demos, cfg)
    for name in DOF_NAMES:
        assert a[name].selected == b[name].selected and a[name].rule == "hmm+consistency"
        assert np.array_equal(a[name].log_likelihood, b[name].log_likelihood)
        _, score, _ = choose(a[name].log_likelihood, a[name].deviation, a[name].distortion,
                               rule="hmm", weight=1.0, threshold=1.5, n_subintervals=32,
                               tie_tol=1e-9)
        np.testing.assert_array_equal(score, a[name].log_likelihood)


def selection_rates(flaw: str, n_sets: int = N_SETS, config: LearningConfig | None = None
                    ) -> dict[str, np.ndarray]:
    """Per rule, the fraction of sets in which each DoF selected the flawed demonstration."""
    cfg = LearningConfig() if config is None else config
    hits = {rule: np.zeros(len(DOF_NAMES)) for rule in RULES}
    for k in range(n_sets):
        demos, bad = synthetic_set(np.random.default_rng(1000 + k), flaw=flaw)  # type: ignore[arg-type]
        _, dofs, _ = select_subtask(demos, cfg, rule="hmm")
        for j, name in enumerate(DOF_NAMES):
            d = dofs[name]
            for rule in RULES:
                sel, _, _ = choose(d.log_likelihood, d.deviation, d.distortion, rule=rule,  # type: ignore[arg-type]
                                   weight=cfg.consistency_weight,
                                   threshold=cfg.consistency_threshold,
                                   n_subintervals=cfg.n_subintervals, tie_tol=cfg.tie_tol_nats)
                hits[rule][j] += sel == bad
    return {rule: h / n_sets for rule, h in hits.items()}


@pytest.mark.slow
@pytest.mark.parametrize("flaw", FLAWS)
def test_flawed_demonstration_is_rarely_selected(flaw: str) -> None:
    rates = selection_rates(flaw)
    for rule in RULES:
        print(f"\nselection rate of the {flaw} demonstration, rule {rule}, {N_SETS} sets: "
              + ", ".join(f"{n} {100 * r:.0f} %" for n, r in zip(DOF_NAMES, rates[rule],
                                                               strict=True)))
    if flaw != "offset":  # the paper's rule rejects odd local dynamics ...
        assert np.all(rates["hmm"] <= MAX_RATE), rates["hmm"]
    # ... and the consistency rule keeps that and also rejects an offset demonstration
    assert np.all(rates["hmm+consistency"] <= MAX_RATE), rates["hmm+consistency"]
