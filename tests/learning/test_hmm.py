"""The discrete HMM: golden forward values, left-to-right structure kept, repairs, no noise."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from assemblylearn.learning.hmm import SymbolHMM, fit_hmm, initial_parameters

# The textbook weather HMM (the forward algorithm's example on Wikipedia and hmmlearn's
# own tests): states (rainy, sunny), symbols (walk, shop, clean).
WEATHER = dict(startprob=np.array([0.6, 0.4]),
               transmat=np.array([[0.7, 0.3], [0.4, 0.6]]),
               emissionprob=np.array([[0.1, 0.4, 0.5], [0.6, 0.3, 0.1]]))


def forward_log_likelihood(start: np.ndarray, trans: np.ndarray, emis: np.ndarray,
                           seq: np.ndarray) -> float:
    """The forward algorithm by hand: α_1 = π ∘ b(o_1), α_t = (α_{t−1} A) ∘ b(o_t), with the
    per-step normalisation kept as a log sum so that long sequences do not underflow."""
    alpha = start * emis[:, seq[0]]
    total = 0.0
    for o in seq[1:]:
        c = alpha.sum()
        total += math.log(c)
        alpha = (alpha / c) @ trans * emis[:, o]
    return total + math.log(alpha.sum())


def test_weather_golden_value() -> None:
    model = SymbolHMM.from_parameters(**WEATHER)
    seq = np.array([0, 1, 2])  # walk, shop, clean
    # α by hand: (0.06, 0.24) → (0.0552, 0.0486) → (0.02904, 0.004572); P = 0.033612
    assert math.exp(model.score(seq)) == pytest.approx(0.033612, abs=1e-12)
    assert forward_log_likelihood(seq=seq, start=WEATHER["startprob"], trans=WEATHER["transmat"],
                                  emis=WEATHER["emissionprob"]) == pytest.approx(math.log(0.033612))


def test_fitted_model_scores_like_the_hand_forward_algorithm() -> None:
    rng = np.random.default_rng(0)
    seqs = np.sort(rng.integers(0, 10, size=(5, 32)), axis=1)  # ordered: a left-to-right task
    model = fit_hmm(seqs, 16, n_states=5, topology="left-right", stay=1 - 5 / 32, n_iter=300,
                    tol=1e-6)
    for s in seqs:
        want = forward_log_likelihood(model.startprob, model.transmat, model.emissionprob, s)
        assert model.score(s) == pytest.approx(want, rel=1e-10, abs=1e-10)


def test_left_to_right_initialisation_is_kept_and_deterministic() -> None:
    seqs = np.array([[0] * 8 + [1] * 8 + [2] * 8 + [3] * 8] * 3)
    start, trans, emis = initial_parameters(seqs, 4, n_states=4, topology="left-right", stay=0.8)
    assert start.tolist() == [1.0, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(np.triu(trans), trans)               # never back
    np.testing.assert_allclose(np.triu(trans, 2), 0.0)             # never skip
    assert np.argmax(emis, axis=1).tolist() == [0, 1, 2, 3]        # from the segmentation
    a = fit_hmm(seqs, 16, n_states=4, topology="left-right", stay=0.8, n_iter=300, tol=1e-6)
    b = fit_hmm(seqs, 16, n_states=4, topology="left-right", stay=0.8, n_iter=300, tol=1e-6)
    assert np.array_equal(a.transmat, b.transmat) and np.array_equal(a.emissionprob, b.emissionprob)
    assert a.startprob.tolist() == [1.0, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(np.triu(a.transmat), a.transmat)
    assert a.emissionprob.shape == (4, 16)  # n_features = the codebook size


def test_unseen_symbol_scores_minus_infinity_instead_of_raising() -> None:
    seqs = np.array([[0, 0, 1, 1, 2, 2, 3, 3]] * 3)
    model = fit_hmm(seqs, 16, n_states=3, topology="left-right", stay=0.6, n_iter=300, tol=1e-6)
    assert model.score(np.array([0, 0, 1, 15, 2, 2, 3, 3])) == -math.inf
    with pytest.raises(ValueError, match=r"symbols must lie in \[0, 16\)"):
        model.score(np.array([0, 16]))


def test_unreached_states_are_repaired_so_scoring_works() -> None:
    seqs = np.array([[0, 1, 2], [0, 1, 1], [0, 0, 1]])  # 3 steps cannot reach 5 states
    model = fit_hmm(seqs, 4, n_states=5, topology="left-right", stay=0.5, n_iter=300, tol=1e-6)
    assert set(model.repaired_states) >= {3, 4}
    np.testing.assert_allclose(model.transmat.sum(axis=1), 1.0)
    np.testing.assert_allclose(model.emissionprob.sum(axis=1), 1.0)
    assert all(np.isfinite(model.score(s)) for s in seqs)


def test_hmmlearn_messages_are_kept_not_printed(caplog: pytest.LogCaptureFixture,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    seqs = np.array([[0, 1, 2, 3]] * 2)  # 8 observations, far fewer than the free parameters
    with caplog.at_level(logging.DEBUG):
        model = fit_hmm(seqs, 16, n_states=3, topology="left-right", stay=0.5, n_iter=300,
                        tol=1e-6)
    assert any("degenerate solution" in m for m in model.log_messages)
    assert caplog.records == [] and capsys.readouterr().err == ""


def test_enough_iterations_to_converge() -> None:
    rng = np.random.default_rng(1)
    seqs = np.sort(rng.integers(0, 16, size=(5, 32)), axis=1)
    model = fit_hmm(seqs, 16, n_states=5, topology="ergodic", stay=0.8, n_iter=300, tol=1e-6)
    assert model.converged and 10 < model.n_iter < 300
