"""STFT features: one Hann-windowed, mean-removed spectrum per sub-interval plus its mean."""

from __future__ import annotations

import numpy as np
import pytest

from assemblylearn.learning.features import dof_features, raw_features, scale_features


def _manual(x: np.ndarray, n_sub: int, n_bins: int) -> np.ndarray:
    """The definition, written out: per segment |rfft(hann · (seg − mean))|[:n_bins], mean."""
    seg = x.shape[-1] // n_sub
    k = np.arange(seg)
    hann = 0.5 - 0.5 * np.cos(2 * np.pi * k / seg)  # periodic Hann
    out = []
    for d in x:
        rows = []
        for m in range(n_sub):
            s = d[m * seg:(m + 1) * seg]
            spec = np.abs(np.fft.rfft(hann * (s - s.mean())))[:n_bins]
            rows.append(np.concatenate([spec, [s.mean()]]))
        out.append(rows)
    return np.array(out)


@pytest.mark.parametrize("n", [10001, 1000, 777])
def test_short_time_fft_matches_the_definition(n: int) -> None:
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(size=(3, n)), axis=1)
    got = raw_features(x, n_subintervals=32, n_bins=8, rate_hz=1000.0)
    assert got.shape == (3, 32, 9)
    np.testing.assert_allclose(got, _manual(x, 32, 8), rtol=1e-10, atol=1e-10)


def test_spectrum_ignores_level_and_mean_keeps_it() -> None:
    rng = np.random.default_rng(4)
    x = np.cumsum(rng.normal(size=(2, 3200)), axis=1)
    a = raw_features(x, n_subintervals=32, n_bins=8, rate_hz=1000.0)
    b = raw_features(x + 5.0, n_subintervals=32, n_bins=8, rate_hz=1000.0)
    np.testing.assert_allclose(a[..., :8], b[..., :8], atol=1e-9)
    np.testing.assert_allclose(b[..., 8] - a[..., 8], 5.0, atol=1e-12)


def test_scaling_centres_bins_shares_one_spread_and_zscores_the_level() -> None:
    rng = np.random.default_rng(5)
    f = rng.normal(size=(5, 32, 9)) * np.array([10, 5, 1, 1, 1, 0.1, 0.1, 0.1, 3.0]) + 7.0
    s = scale_features(f).reshape(-1, 9)
    np.testing.assert_allclose(s.mean(axis=0), 0.0, atol=1e-12)
    assert np.mean(s[:, :8].var(axis=0)) == pytest.approx(1.0)  # one spread for the spectrum
    assert s[:, 0].std() > 5 * s[:, 7].std()                   # bins keep their relative weight
    assert s[:, 8].std() == pytest.approx(1.0)                  # the level is z-scored


def test_constant_dof_gives_finite_zero_features() -> None:
    x = np.full((3, 2000), 3.14)
    f = dof_features(x, n_subintervals=32, n_bins=8, rate_hz=1000.0)
    assert np.all(np.isfinite(f)) and np.allclose(f, 0.0)


def test_too_short_segments_are_rejected() -> None:
    with pytest.raises(ValueError, match="fewer than n_bins"):
        raw_features(np.zeros((2, 32 * 10)), n_subintervals=32, n_bins=8, rate_hz=1000.0)
