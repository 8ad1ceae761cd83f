"""LBG: exact recovery of well-separated clusters, non-increasing distortion, any size."""

from __future__ import annotations

import numpy as np
import pytest

from assemblylearn.learning.features import dof_features
from assemblylearn.learning.lbg import lloyd, quantise, train_lbg
from assemblylearn.learning.learner import demonstration_poses
from assemblylearn.learning.synthetic import synthetic_set

SPREAD = 0.1         # within-cluster standard deviation
MIN_GAP = 40 * SPREAD  # what "well separated" means here: centres at least 40 σ apart


def _clusters(rng: np.random.Generator, k: int, d: int, per: int) -> tuple[np.ndarray, np.ndarray]:
    while True:
        centres = rng.uniform(-20, 20, size=(k, d))
        gaps = np.linalg.norm(centres[:, None] - centres[None], axis=2) + np.eye(k) * 1e9
        if gaps.min() >= MIN_GAP:
            break
    labels = np.repeat(np.arange(k), per)
    x = centres[labels] + rng.normal(0, SPREAD, size=(k * per, d))
    return x, labels


@pytest.mark.parametrize(("k", "d", "seed"), [(16, 9, 0), (16, 2, 1), (12, 9, 2), (5, 3, 3),
                                              (7, 9, 4)])
def test_well_separated_clusters_are_recovered_exactly(k: int, d: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    x, labels = _clusters(rng, k, d, per=25)
    book = train_lbg(x, k, epsilon=0.05, rng=np.random.default_rng(seed))
    symbols, _ = book.quantise(x)
    # each cell is exactly one cluster (a bijection between symbols and labels)
    pairs = set(zip(labels.tolist(), symbols.tolist(), strict=True))
    assert len(pairs) == k and len({s for _, s in pairs}) == k
    for lab, sym in pairs:
        np.testing.assert_allclose(book.codes[sym], x[labels == lab].mean(axis=0), atol=1e-12)


def _synthetic_features(seed: int) -> np.ndarray:
    demos, _ = synthetic_set(np.random.default_rng(seed), flaw="pause", duration_s=4.0)
    poses = demonstration_poses(demos, demos[0].n_samples)
    f = dof_features(poses[:, :, seed % 6], n_subintervals=32, n_bins=8, rate_hz=1000.0)
    return f.reshape(-1, 9)


@pytest.mark.parametrize("size", [16, 12, 9, 2])
@pytest.mark.parametrize("kind", ["blobs", "uniform", "features"])
def test_distortion_never_rises_from_one_split_to_the_next(size: int, kind: str) -> None:
    for seed in range(4):
        rng = np.random.default_rng(seed)
        if kind == "blobs":
            x, _ = _clusters(rng, 6, 4, per=30)
        elif kind == "uniform":
            x = rng.uniform(size=(160, 9))
        else:
            x = _synthetic_features(seed)
        book = train_lbg(x, size, epsilon=0.05, rng=np.random.default_rng(seed))
        hist = np.array(book.distortion)
        assert book.size == size and hist.shape == (size,)
        assert np.all(np.diff(hist) <= 1e-12 * hist[0]), hist
        _, d2 = quantise(x, book.codes)
        assert d2.mean() == pytest.approx(hist[-1], rel=1e-12)


def test_same_seed_same_codebook_and_seed_matters() -> None:
    x = np.random.default_rng(9).normal(size=(160, 9))
    a = train_lbg(x, 16, epsilon=0.05, rng=np.random.default_rng(1))
    b = train_lbg(x, 16, epsilon=0.05, rng=np.random.default_rng(1))
    c = train_lbg(x, 16, epsilon=0.05, rng=np.random.default_rng(2))
    assert np.array_equal(a.codes, b.codes)
    assert not np.array_equal(a.codes, c.codes)  # structureless data: the split draws matter


def test_fewer_distinct_vectors_than_codes_is_handled() -> None:
    x = np.repeat(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 3.0]]), 10, axis=0)
    book = train_lbg(x, 16, epsilon=0.05, rng=np.random.default_rng(0))
    assert book.size == 16 and book.distortion[-1] == 0.0
    symbols, d2 = book.quantise(x)
    assert len(set(symbols.tolist())) == 3 and np.all(d2 == 0.0)


def test_one_code_is_the_centroid_and_bad_input_is_refused() -> None:
    x = np.random.default_rng(0).normal(size=(50, 3))
    book = train_lbg(x, 1, epsilon=0.05, rng=np.random.default_rng(0))
    np.testing.assert_allclose(book.codes[0], x.mean(axis=0))
    with pytest.raises(ValueError, match="NaN"):
        train_lbg(np.array([[np.nan, 0.0]]), 2, epsilon=0.05, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="size must be >= 1"):
        train_lbg(x, 0, epsilon=0.05, rng=np.random.default_rng(0))


def test_lloyd_reseeds_an_empty_cell() -> None:
    x = np.array([[0.0], [0.1], [10.0], [10.2]])
    codes, _, d2 = lloyd(x, np.array([[0.05], [100.0]]), max_iter=20)  # 2nd code far off
    assert sorted(codes[:, 0].round(6).tolist()) == [0.05, 10.1]
    assert d2.max() < 0.02
