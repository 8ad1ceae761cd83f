"""Synthetic demonstration sets with one known flawed member, to validate the selector.

Not the simulated teacher (that one moves the simulated robot by a simulated hand, see
``assemblylearn.demos``): these are pose trajectories written directly as arrays, cheap
enough to draw hundreds of sets, for the selection-quality tests and the benchmark.

A set is one subject's intended motion, demonstrated ``n_demos`` times. The intent: a
move in all six DoFs from a start pose to a goal pose along a curved path (a half-sine
bump on each DoF), with the tool pointing down (φ near π), over ~70 % of the recording,
with a minimum-jerk progress ``s(t)``. Each demonstration varies as a person does:

* timing: start delay U(0.3, 0.9) s, move duration ×U(0.93, 1.07), and a smooth speed
  profile warp (τ + κ sin(2πτ) / 2π, κ ~ U(±0.15));
* aim: goal perceived with N(0, 1 mm) and N(0, 0.15°) error, bump ×U(0.9, 1.1);
* physiological tremor: 8–12 Hz, ~0.3 mm (docs/design.md's synthetic human) and ~1 mrad (0.06°),
  amplitude slowly modulated by ±30 %;
* measurement noise: N(0, 0.02 mm), N(0, 0.02 mrad).

Flaws (one demonstration of the set, at a random index):

``pause``      the hand stops for U(0.8, 1.2) s mid-move (progress 30–70 %), then goes on;
``overshoot``  the move overshoots its goal by U(10, 20) % of the displacement and is
               corrected back in U(0.6, 1.0) s;
``tremor``     a burst of U(0.8, 1.5) s of tremor five times the normal amplitude;
``offset``     the whole demonstration displaced by 10 % of the motion's range, per DoF.

The flawed index and the flaw sit in ``metadata["ground_truth"]``, which the learner never
reads.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from assemblylearn.demos.record import Demonstration
from assemblylearn.learning.learner import quat_from_euler_series

FloatArray = NDArray[np.float64]

Flaw = Literal["none", "pause", "overshoot", "tremor", "offset"]
FLAWS: tuple[Flaw, ...] = ("pause", "overshoot", "tremor", "offset")

_TREMOR_TRANS_M = 0.3e-3
_TREMOR_ROT_RAD = 1.0e-3
_NOISE_TRANS_M = 0.02e-3
_NOISE_ROT_RAD = 0.02e-3
_OFFSET_FRACTION = 0.10
_BURST_GAIN = 5.0


def _min_jerk(tau: FloatArray) -> FloatArray:
    s = np.clip(tau, 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _intent(rng: np.random.Generator) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Start pose, goal pose and path bump, each shape (6,) [m, rad]."""
    start = np.array([0.45, 0.0, 0.45, np.pi, 0.0, 0.0]) + rng.uniform(-0.02, 0.02, 6)
    lo = np.array([0.05, 0.05, 0.05, 0.10, 0.10, 0.15])
    hi = np.array([0.20, 0.20, 0.25, 0.30, 0.30, 0.50])
    disp = rng.uniform(lo, hi) * rng.choice([-1.0, 1.0], 6)
    bump = rng.uniform(0.1, 0.3, 6) * np.abs(disp) * rng.choice([-1.0, 1.0], 6)
    return start, start + disp, bump


def _progress(t: FloatArray, *, delay_s: float, move_s: float, warp: float) -> FloatArray:
    tau = np.clip((t - delay_s) / move_s, 0.0, 1.0)
    return _min_jerk(tau + warp * np.sin(2 * np.pi * tau) / (2 * np.pi))


def _tremor(rng: np.random.Generator, t: FloatArray, amp: FloatArray) -> FloatArray:
    """8–12 Hz tremor per DoF, shape (n, 6), amplitude ``amp`` (6,) modulated by ±30 %."""
    f = rng.uniform(8.0, 12.0, 6)
    ph = rng.uniform(0, 2 * np.pi, 6)
    mod = 1.0 + 0.3 * np.sin(2 * np.pi * rng.uniform(0.1, 0.5, 6) * t[:, None]
                             + rng.uniform(0, 2 * np.pi, 6))
    return amp * mod * np.sin(2 * np.pi * f * t[:, None] + ph)


def _demo_pose(rng: np.random.Generator, t: FloatArray, start: FloatArray, goal: FloatArray,
               bump: FloatArray, flaw: Flaw, duration_s: float) -> tuple[FloatArray, dict[str, float]]:
    """One demonstration's pose, shape (n, 6), and the flaw's parameters."""
    move_s = 0.7 * duration_s * rng.uniform(0.93, 1.07)
    delay_s = duration_s * rng.uniform(0.03, 0.09)
    warp = rng.uniform(-0.15, 0.15)
    aim = goal + np.concatenate([rng.normal(0, 1e-3, 3), rng.normal(0, np.radians(0.15), 3)])
    bmp = bump * rng.uniform(0.9, 1.1, 6)
    info: dict[str, float] = {}
    t_eff = t
    if flaw == "pause":
        at = delay_s + move_s * rng.uniform(0.3, 0.7)
        hold = rng.uniform(0.8, 1.2)
        t_eff = np.where(t < at, t, np.where(t < at + hold, at, t - hold))
        info = {"at_s": at, "duration_s": hold}
    s = _progress(t_eff, delay_s=delay_s, move_s=move_s, warp=warp)
    if flaw == "overshoot":
        over = rng.uniform(0.10, 0.20)
        back_s = rng.uniform(0.6, 1.0)
        s = s * (1.0 + over) - over * _min_jerk((t - delay_s - move_s) / back_s)
        info = {"fraction": over, "correction_s": back_s}
    pose = start + np.outer(s, aim - start) + np.outer(np.sin(np.pi * s), bmp)
    amp = np.array([_TREMOR_TRANS_M] * 3 + [_TREMOR_ROT_RAD] * 3) * rng.uniform(0.7, 1.3, 6)
    pose += _tremor(rng, t, amp)
    if flaw == "tremor":
        at = delay_s + move_s * rng.uniform(0.2, 0.7)
        length = rng.uniform(0.8, 1.5)
        window = ((t >= at) & (t < at + length)).astype(float)
        # a burst fades in and out over 0.1 s, as a person's does
        ramp = np.convolve(window, np.ones(101) / 101, mode="same")
        pose += ramp[:, None] * _tremor(rng, t, _BURST_GAIN * amp)
        info = {"at_s": at, "duration_s": length}
    if flaw == "offset":
        s_grid = np.linspace(0.0, 1.0, 1001)[:, None]
        rng_span = np.ptp((goal - start) * s_grid + bump * np.sin(np.pi * s_grid), axis=0)
        sign = rng.choice([-1.0, 1.0], 6)
        pose += _OFFSET_FRACTION * rng_span * sign
        info = {"fraction_of_range": _OFFSET_FRACTION}
    noise = np.array([_NOISE_TRANS_M] * 3 + [_NOISE_ROT_RAD] * 3)
    pose += rng.normal(0.0, 1.0, pose.shape) * noise
    return pose, info


def synthetic_set(rng: np.random.Generator, *, flaw: Flaw = "none", n_demos: int = 5,
                  duration_s: float = 10.0, rate_hz: float = 1000.0, subject: str = "00",
                  subtask: str = "insert") -> tuple[list[Demonstration], int | None]:
    """``n_demos`` demonstrations of one intent, one of them flawed (unless ``none``).

    Returns the demonstrations and the flawed one's index (None without a flaw).
    """
    n = round(duration_s * rate_hz) + 1
    t = np.arange(n) / rate_hz
    start, goal, bump = _intent(rng)
    flawed = int(rng.integers(n_demos)) if flaw != "none" else None
    demos = []
    for i in range(n_demos):
        this: Flaw = flaw if i == flawed else "none"
        pose, info = _demo_pose(rng, t, start, goal, bump, this, duration_s)
        quat = quat_from_euler_series(pose[:, 3:])
        demos.append(Demonstration(
            subject=subject, subtask=subtask, t=t, pos=pose[:, :3], quat=quat, rate_hz=rate_hz,
            provenance="synthetic",
            metadata={"ground_truth": {"flaw": this, **info}}))
    return demos, flawed
