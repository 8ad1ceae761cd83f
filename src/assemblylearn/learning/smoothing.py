"""Smoothing the recomposed nominal trajectory: a cubic smoothing spline per DoF.

Each DoF of the selected demonstrations is replaced by the cubic smoothing spline
``f = argmin Σ_i w_i (y_i − f(t_i))² + λ ∫ f''(t)² dt`` (``scipy.interpolate.
make_smoothing_spline``; its solution is a natural cubic spline with a knot at every data
point), which bounds the accelerations the impedance setpoint asks for while keeping the
motion (paper §III: "limit the selected trajectory accelerations ... while preserving
relevant trajectory information").

Knots. At 1 kHz, a knot per sample is two orders of magnitude more than the motion needs,
and SciPy builds the spline with a Python loop per knot (~70 ms per DoF for 10 s at
1 kHz). The spline is therefore fitted to the means of consecutive blocks of
``spline_block_s`` (default 10 ms, 10 samples), one knot per block at its mean time, each
weighted by its sample count: for a curve that is straight over one block this is the same
least-squares term as the samples' own, up to a constant, so λ keeps its meaning [s³]. A
block of 10 ms passes 10 Hz with 98 % of its amplitude, so it takes nothing the spline
would keep. The remainder (under one block) at the end and the half block at either end
are covered by the spline's end pieces. ``spline_block_s = 0`` fits every sample.

Smoothing parameter. ``gcv`` (the default) minimises generalised cross-validation,
``V(λ) = N · RSS(λ) / (N − tr A(λ))²`` over the N knots, A the hat matrix (Craven and Wahba,
1979). SciPy's own GCV (``lam=None``) is exact but computes the diagonal of a banded
inverse in Python, ~4 s per DoF for 10 s at 1 kHz; here it is evaluated in Reinsch's form
(Green and Silverman, "Nonparametric regression and generalized linear models", 1994,
§2.3): on equally spaced knots with equal weights the residual is
``y − f = ρ D₂ᵀ u`` with ``(R̂ + ρ D₂ D₂ᵀ) u = D₂ y``, D₂ the second difference, R̂ =
tridiag(1/6, 2/3, 1/6) and ρ = λ / (w h³), one banded solve per λ; and
``tr A = 2 + Σ_k 1 / (1 + ρ ν_k)`` with the generalised eigenvalues ν_k of
(D₂D₂ᵀ, R̂). Both matrices are Toeplitz; with D₂D₂ᵀ's two corner entries lowered by one
they share the sine eigenvectors, so ν_k ≈ (2 − 2 cos θ_k)² / (2/3 + cos θ_k / 3), θ_k =
kπ/(N − 1). That change is positive semi-definite of rank 2, so by interlacing the trace is
off by less than 2 (of N ≈ 1000 knots), and the residual is exact. GCV is minimised over
log ρ on a grid from interpolation to the straight line (4 points per decade), then refined
by bounded Brent search around the best grid point. The spline itself is then
``make_smoothing_spline`` with that λ.

GCV assumes independent noise. Tremor is not: 8–12 Hz sampled at 1 kHz (or in 10 ms
blocks) is a smooth curve, which GCV keeps as signal when the measurement noise is small.
The ``cutoff`` rule removes it instead: away from the ends, the smoothing spline of
densely sampled data is the filter ``1 / (1 + λ (2π f)⁴ / ω)``, ω the data weight per
second (w / h, the sample rate however the samples are blocked), so ``λ = rate / (2π f_c)⁴``
halves the amplitude at f_c (default 3 Hz: a 10 Hz tremor is cut to under 1 %, a 1 Hz
motion keeps 99 %). ``fixed`` uses ``spline_lam_s3`` as given.

The check. Peak acceleration of the raw selection (second differences at the sample rate)
and of the spline (its second derivative at the sample times) are both reported, and
``acceleration_reduced`` says whether the spline's is the lower (``assemblylearn learn``
warns when it is not).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BSpline, make_smoothing_spline
from scipy.linalg import solveh_banded
from scipy.optimize import minimize_scalar

FloatArray = NDArray[np.float64]

_GRID_PER_DECADE = 4
# The search spans from ρ ν_max = 1e-3 (every eigen-component kept: interpolation) to
# ρ ν_min = 1e3 (only the straight line left).
_SPAN_DECADES = 3.0
# Fewer knots than this and block means would leave too little to fit: every sample is used.
_MIN_KNOTS = 8


@dataclass(frozen=True, eq=False)
class SmoothedSignal:
    """One DoF, smoothed.

    values, acceleration : arrays, shape (n,)
        The spline and its second derivative at the sample times [m, m/s² or rad, rad/s²].
    spline : scipy.interpolate.BSpline
    lam_s3 : float
        The smoothing parameter λ [s³].
    rule : ``gcv``, ``cutoff`` or ``fixed``.
    block_samples : int
        Samples per knot.
    effective_dof : float
        tr A, the spline's equivalent number of parameters (approximate, see module).
    rms_deviation : float
        RMS of spline minus samples [m or rad].
    peak_acc_raw, peak_acc_smooth : float
        Peak |acceleration| of the samples (second differences) and of the spline.
    """

    values: FloatArray
    acceleration: FloatArray
    spline: BSpline
    lam_s3: float
    rule: str
    block_samples: int
    effective_dof: float
    rms_deviation: float
    peak_acc_raw: float
    peak_acc_smooth: float

    @property
    def acceleration_reduced(self) -> bool:
        return self.peak_acc_smooth < self.peak_acc_raw

    @property
    def peak_acc_ratio(self) -> float:
        return self.peak_acc_smooth / self.peak_acc_raw if self.peak_acc_raw > 0 else float("inf")


def block_means(y: FloatArray, block: int) -> FloatArray:
    """Means of consecutive blocks of ``block`` samples, shape (n // block,)."""
    n = (y.shape[0] // block) * block
    return y[:n].reshape(-1, block).mean(axis=1)


def toeplitz_eigenvalues(n_knots: int) -> FloatArray:
    """ν_k, k = 1 .. n_knots − 2, of the sine-basis approximation (see module docstring)."""
    m = n_knots - 2
    theta = np.arange(1, m + 1) * np.pi / (m + 1)
    c = np.cos(theta)
    return (2.0 - 2.0 * c) ** 2 / (2.0 / 3.0 + c / 3.0)


def _banded(m: int, rho: float) -> FloatArray:
    """R̂ + ρ D₂D₂ᵀ in ``solveh_banded``'s upper form, shape (3, m)."""
    ab = np.zeros((3, m))
    ab[2, :] = 2.0 / 3.0 + 6.0 * rho
    ab[1, 1:] = 1.0 / 6.0 - 4.0 * rho
    ab[0, 2:] = rho
    return ab


def reinsch_residual(y: FloatArray, rho: float) -> FloatArray:
    """y − f for the smoothing spline on equally spaced, equally weighted knots, shape (N,)."""
    d2y = y[:-2] - 2.0 * y[1:-1] + y[2:]                                  # (N − 2,)
    u = solveh_banded(_banded(d2y.shape[0], rho), d2y, check_finite=False)
    r = np.zeros_like(y)                                                   # ρ D₂ᵀ u
    r[:-2] += u
    r[1:-1] -= 2.0 * u
    r[2:] += u
    return rho * r


def gcv_rho(y: FloatArray) -> tuple[float, float]:
    """The ρ = λ / (w h³) that minimises GCV for knots ``y``, shape (N,); and tr A there."""
    n = y.shape[0]
    nu = toeplitz_eigenvalues(n)

    def trace(rho: float) -> float:
        return 2.0 + float(np.sum(1.0 / (1.0 + rho * nu)))

    def gcv(log_rho: float) -> float:
        rho = 10.0 ** log_rho
        rss = float(np.sum(reinsch_residual(y, rho) ** 2))
        return n * rss / (n - trace(rho)) ** 2

    lo = -_SPAN_DECADES - np.log10(nu[-1])
    hi = _SPAN_DECADES - np.log10(nu[0])
    grid = np.linspace(lo, hi, max(3, int(np.ceil((hi - lo) * _GRID_PER_DECADE)) + 1))
    values = np.array([gcv(g) for g in grid])
    i = int(np.argmin(values))  # the first (least smoothing) of equal minima
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    res = minimize_scalar(gcv, bounds=(a, b), method="bounded", options={"xatol": 1e-3})
    log_rho = float(res.x) if float(res.fun) <= values[i] else float(grid[i])
    rho = 10.0 ** log_rho
    return rho, trace(rho)


def cutoff_lambda(cutoff_hz: float, rate_hz: float) -> float:
    """λ [s³] whose smoothing spline halves the amplitude at ``cutoff_hz`` (unit weights)."""
    return rate_hz / (2.0 * np.pi * cutoff_hz) ** 4


def smooth_signal(y: FloatArray, *, rate_hz: float, rule: str = "gcv", lam_s3: float = 1e-6,
                  cutoff_hz: float = 3.0, block_s: float = 0.01) -> SmoothedSignal:
    """Smooth one DoF sampled at ``rate_hz`` from t = 0, ``y``: shape (n,) [m or rad].

    ``rule``: ``gcv``, ``cutoff`` (then ``cutoff_hz``) or ``fixed`` (then ``lam_s3`` [s³]);
    ``block_s``: knot spacing [s].
    """
    y = np.asarray(y, dtype=np.float64)
    n = y.shape[0]
    if rule not in ("gcv", "cutoff", "fixed"):
        raise ValueError(f"spline rule must be 'gcv', 'cutoff' or 'fixed', got {rule!r}")
    if n < _MIN_KNOTS:
        raise ValueError(f"smoothing needs at least {_MIN_KNOTS} samples, got {n}")
    if not np.all(np.isfinite(y)):
        raise ValueError("the signal to smooth contains NaN or inf")
    block = max(1, round(block_s * rate_hz))
    if n // block < _MIN_KNOTS:
        block = 1
    dt = 1.0 / rate_hz
    h = block * dt
    knots_y = block_means(y, block)                                        # (N,)
    knots_t = (np.arange(knots_y.shape[0]) * block + 0.5 * (block - 1)) * dt
    weight = float(block)
    nu = toeplitz_eigenvalues(knots_y.shape[0])
    if rule == "gcv":
        rho, dof = gcv_rho(knots_y)
        lam = rho * weight * h**3
    else:
        lam = float(lam_s3) if rule == "fixed" else cutoff_lambda(cutoff_hz, rate_hz)
        rho = lam / (weight * h**3)
        dof = 2.0 + float(np.sum(1.0 / (1.0 + rho * nu)))
    spline = make_smoothing_spline(knots_t, knots_y, w=np.full(knots_y.shape[0], weight), lam=lam)
    t = np.arange(n) * dt
    values = np.asarray(spline(t), dtype=np.float64)
    acc = np.asarray(spline(t, 2), dtype=np.float64)
    raw_acc = np.abs(np.diff(y, 2)) * rate_hz**2 if n >= 3 else np.zeros(1)
    return SmoothedSignal(
        values=values, acceleration=acc, spline=spline, lam_s3=float(lam), rule=rule,
        block_samples=block, effective_dof=dof,
        rms_deviation=float(np.sqrt(np.mean((values - y) ** 2))),
        peak_acc_raw=float(raw_acc.max()), peak_acc_smooth=float(np.abs(acc).max()))
