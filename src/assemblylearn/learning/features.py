"""Sub-intervals and their STFT features: the observations the codebook quantises.

Each demonstration of one DoF, ``n`` samples long, is cut into ``n_subintervals`` (paper:
32) sub-intervals of equal duration, ``L = n // n_subintervals`` samples each, starting at
sample 0 (the last ``n mod n_subintervals`` samples, under one sub-interval, are left out).
For every sub-interval the feature vector is

* the magnitudes of the first ``n_bins`` (docs/design.md: 8) one-sided DFT bins, 0 Hz upwards
  (bin spacing ``rate / L``), of the Hann-windowed, mean-removed segment: its local
  dynamics, blind to where the segment sits;
* the segment's mean: its level, which the spectrum has removed. Without it a pause,
  whose segments are all flat, looks like the flat segments that every demonstration has
  at its start and end (a pilot on human handwriting let such demonstrations win ~15 % of
  the time; with the level kept, 0–3 %).

The spectra are one ``scipy.signal.ShortTimeFFT`` with hop = window = L (non-overlapping
slices, one per sub-interval) and constant detrending.

Scaling makes the features unitless and sets what each weighs in the codebook's Euclidean
distance: over all segments of all demonstrations of the DoF, each spectrum bin is
centred and the spectrum as a whole divided by one spread (the root mean of the bins'
variances), and the mean is z-scored. Scaling every bin to unit variance instead (a
z-score per feature) would blow up the bins where the DoF has only tremor (8–12 Hz falls
in bins 2–4 of 312 ms sub-intervals): their spread is the differing tremor of the
demonstrations, which would then decide the symbols of every resting segment and split
the demonstrations into tremor "styles": in a trial on synthetic sets (``synthetic``), a
pausing demonstration was then selected in up to 6 % of sets per DoF, against at most 2 %
with one spread. With one spread, a bin weighs what it varies: the motion's bins most, a
tremor burst (five times the normal tremor) still visibly.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.signal import ShortTimeFFT
from scipy.signal.windows import hann

FloatArray = NDArray[np.float64]

# A feature (or the spectrum) whose spread over all segments is below this is constant
# (e.g. a DoF that never moves): it is centred but not scaled, so it contributes nothing
# instead of amplifying rounding noise. 1e-12 is far below any physical level in m or rad.
_CONSTANT_FEATURE_STD = 1e-12


def segment_length(n_samples: int, n_subintervals: int) -> int:
    """Samples per sub-interval, ``n_samples // n_subintervals``."""
    return n_samples // n_subintervals


def raw_features(signals: FloatArray, *, n_subintervals: int, n_bins: int,
                 rate_hz: float) -> FloatArray:
    """Per-segment spectra and means of one DoF, before z-scoring.

    Parameters
    ----------
    signals : array, shape (n_demos, n_samples)
        The DoF's trajectory in each demonstration, on a common time grid.
    n_subintervals, n_bins : int
        Sub-intervals per demonstration; spectrum bins kept.
    rate_hz : float
        Sample rate [Hz] (sets the bin frequencies only; magnitudes do not depend on it).

    Returns
    -------
    features : array, shape (n_demos, n_subintervals, n_bins + 1)
        ``[..., :n_bins]``: |DFT| of the Hann-windowed, mean-removed segment, bins 0..n_bins−1;
        ``[..., n_bins]``: the segment mean, in the DoF's units.
    """
    x = np.asarray(signals, dtype=np.float64)
    seg = segment_length(x.shape[1], n_subintervals)
    if seg // 2 + 1 < n_bins:
        raise ValueError(f"sub-intervals of {seg} samples have {seg // 2 + 1} spectrum bins, "
                         f"fewer than n_bins = {n_bins}")
    x = x[:, : seg * n_subintervals]                                   # (n_demos, 32 L)
    sft = ShortTimeFFT(hann(seg, sym=False), hop=seg, fs=rate_hz, fft_mode="onesided")
    # k_offset = the window's middle sample puts slice p on samples [p L, (p + 1) L)
    spec = sft.stft_detrend(x, "constant", p0=0, p1=n_subintervals, k_offset=sft.m_num_mid)
    mag = np.abs(spec[:, :n_bins, :]).transpose(0, 2, 1)               # (n_demos, 32, n_bins)
    means = x.reshape(x.shape[0], n_subintervals, seg).mean(axis=2)    # (n_demos, 32)
    return np.concatenate([mag, means[:, :, None]], axis=2)           # (n_demos, 32, n_bins+1)


def zscore(features: FloatArray) -> FloatArray:
    """Z-score each feature over all segments of all demonstrations (the last axis is the
    feature axis); constant features are centred only. Same shape as ``features``."""
    flat = features.reshape(-1, features.shape[-1])                     # (n_demos 32, d)
    mean = flat.mean(axis=0)
    std = flat.std(axis=0)
    std = np.where(std > _CONSTANT_FEATURE_STD, std, 1.0)
    return (features - mean) / std


def scale_features(features: FloatArray) -> FloatArray:
    """The module's scaling: spectrum bins centred and divided by one common spread, the
    level (last feature) z-scored. Same shape as ``features``, (..., n_bins + 1)."""
    spec = features[..., :-1]
    flat = spec.reshape(-1, spec.shape[-1])                              # (n_demos 32, n_bins)
    spread = float(np.sqrt(flat.var(axis=0).mean()))
    spread = spread if spread > _CONSTANT_FEATURE_STD else 1.0
    return np.concatenate([(spec - flat.mean(axis=0)) / spread, zscore(features[..., -1:])],
                          axis=-1)


def dof_features(signals: FloatArray, *, n_subintervals: int, n_bins: int,
                 rate_hz: float) -> FloatArray:
    """The scaled feature sequences of one DoF, shape (n_demos, n_subintervals, n_bins + 1)."""
    return scale_features(raw_features(signals, n_subintervals=n_subintervals, n_bins=n_bins,
                                       rate_hz=rate_hz))
