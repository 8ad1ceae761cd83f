"""Smoothing: Reinsch form = SciPy's spline, GCV, the acceleration check, and the bars."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import make_smoothing_spline

from assemblylearn.learning.config import LearningConfig
from assemblylearn.learning.learner import learn_subtask
from assemblylearn.learning.smoothing import (
    cutoff_lambda,
    gcv_rho,
    reinsch_residual,
    smooth_signal,
    toeplitz_eigenvalues,
)
from assemblylearn.learning.synthetic import synthetic_set

RMS_MAX_M = 0.5e-3  # the bar for translations


@pytest.mark.parametrize("rho", [1e-3, 1.0, 1e3, 1e6])
def test_reinsch_residual_is_scipys_smoothing_spline(rho: float) -> None:
    rng = np.random.default_rng(0)
    h, w, n = 0.01, 10.0, 400
    t = np.arange(n) * h
    y = np.sin(3 * t) + rng.normal(0, 0.05, n)
    spl = make_smoothing_spline(t, y, w=np.full(n, w), lam=rho * w * h**3)
    np.testing.assert_allclose(reinsch_residual(y, rho), y - spl(t), atol=1e-9)


@pytest.mark.parametrize("rho", [1e-2, 1.0, 1e2, 1e5])
def test_trace_approximation_is_within_two_degrees_of_freedom(rho: float) -> None:
    n = 200
    d2 = np.zeros((n - 2, n))
    for i in range(n - 2):
        d2[i, i:i + 3] = (1.0, -2.0, 1.0)
    r = (np.diag(np.full(n - 2, 2 / 3)) + np.diag(np.full(n - 3, 1 / 6), 1)
         + np.diag(np.full(n - 3, 1 / 6), -1))
    hat = np.linalg.inv(np.eye(n) + rho * d2.T @ np.linalg.solve(r, d2))
    approx = 2 + np.sum(1 / (1 + rho * toeplitz_eigenvalues(n)))
    assert abs(np.trace(hat) - approx) < 2.0


def test_gcv_agrees_with_scipys_own_gcv() -> None:
    rng = np.random.default_rng(1)
    n, h = 300, 0.01
    t = np.arange(n) * h
    y = np.sin(2 * t) + 0.3 * np.cos(5 * t) + rng.normal(0, 0.05, n)
    rho, _ = gcv_rho(y)
    ref = make_smoothing_spline(t, y)  # SciPy's exact GCV, affordable at 300 points
    ours = make_smoothing_spline(t, y, lam=rho * h**3)
    assert np.sqrt(np.mean((ours(t) - ref(t)) ** 2)) < 0.05 * 0.05  # 5 % of the noise


def test_cutoff_rule_halves_the_amplitude_at_the_cutoff() -> None:
    rate, f = 1000.0, 3.0
    t = np.arange(20001) / rate
    for freq, gain in ((f, 0.5), (10.0, 1 / (1 + (10 / f) ** 4)), (0.5, 1 / (1 + (0.5 / f) ** 4))):
        y = np.sin(2 * np.pi * freq * t)
        s = smooth_signal(y, rate_hz=rate, rule="cutoff", cutoff_hz=f)
        mid = slice(5000, 15000)  # away from the ends
        assert np.std(s.values[mid]) / np.std(y[mid]) == pytest.approx(gain, abs=0.02)
    assert s.lam_s3 == pytest.approx(cutoff_lambda(f, rate))


def test_fixed_rule_uses_lambda_as_given_and_bad_rules_are_refused() -> None:
    y = np.sin(np.linspace(0, 3, 3000))
    assert smooth_signal(y, rate_hz=1000.0, rule="fixed", lam_s3=1e-4).lam_s3 == 1e-4
    with pytest.raises(ValueError, match="spline rule"):
        smooth_signal(y, rate_hz=1000.0, rule="loess")
    with pytest.raises(ValueError, match="NaN"):
        smooth_signal(np.full(100, np.nan), rate_hz=1000.0)


@pytest.mark.parametrize("rule", ["gcv", "cutoff"])
def test_smoothing_stays_close_and_lowers_peak_acceleration(rule: str) -> None:
    demos, _ = synthetic_set(np.random.default_rng(11), flaw="tremor")
    res = learn_subtask(demos, LearningConfig(spline_rule=rule))
    for j, name in enumerate(("x", "y", "z", "phi", "theta", "psi")):
        s = res.smoothed[name]
        rms = np.sqrt(np.mean((s.values - res.raw[:, j]) ** 2))
        assert rms == pytest.approx(s.rms_deviation)
        if j < 3:
            assert rms <= RMS_MAX_M, (name, rms)
        raw_acc = np.abs(np.diff(res.raw[:, j], 2)).max() * 1000.0**2
        assert s.peak_acc_raw == pytest.approx(raw_acc)
        assert s.peak_acc_smooth < raw_acc and s.acceleration_reduced
        print(f"\n{rule} {name}: λ {s.lam_s3:.3g} s³, RMS deviation {rms * 1e3:.3f} "
              f"{'mm' if j < 3 else 'mrad'}, peak acceleration ratio {s.peak_acc_ratio:.4f}")
