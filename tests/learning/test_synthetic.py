"""The synthetic sets the selector is validated on: the flaw is where the ground truth says."""

from __future__ import annotations

import numpy as np
import pytest

from assemblylearn.learning.learner import demonstration_poses
from assemblylearn.learning.synthetic import FLAWS, synthetic_set


@pytest.mark.parametrize("flaw", FLAWS)
def test_one_flawed_demonstration_marked_in_the_ground_truth(flaw: str) -> None:
    demos, bad = synthetic_set(np.random.default_rng(3), flaw=flaw)  # type: ignore[arg-type]
    truth = [d.metadata["ground_truth"]["flaw"] for d in demos]
    assert bad is not None and truth[bad] == flaw and truth.count("none") == 4
    assert all(d.n_samples == 10001 and d.rate_hz == 1000.0 for d in demos)


def test_same_seed_same_set_and_no_flaw_without_one() -> None:
    a, _ = synthetic_set(np.random.default_rng(5))
    b, none = synthetic_set(np.random.default_rng(5))
    assert none is None and all(x.same_data(y) for x, y in zip(a, b, strict=True))


def test_offset_is_ten_percent_of_the_range() -> None:
    demos, bad = synthetic_set(np.random.default_rng(8), flaw="offset")
    poses = demonstration_poses(demos, demos[0].n_samples)
    others = np.delete(poses, bad, axis=0)
    span = np.ptp(np.median(others, axis=0), axis=0)                  # (6,)
    # before anyone moves (every start delay is >= 0.3 s) all start from the same pose
    rest = slice(0, 200)
    shift = np.abs(np.mean(poses[bad, rest] - np.median(others[:, rest], axis=0), axis=0))
    np.testing.assert_allclose(shift / span, 0.10, rtol=0.05)


def test_pause_holds_still() -> None:
    demos, bad = synthetic_set(np.random.default_rng(9), flaw="pause")
    gt = demos[bad].metadata["ground_truth"]
    k0, k1 = round(1000 * gt["at_s"]) + 50, round(1000 * (gt["at_s"] + gt["duration_s"])) - 50
    held = demos[bad].pos[k0:k1]
    assert np.ptp(held, axis=0).max() < 3e-3  # tremor only (±0.4 mm), no motion
    moving = demos[(bad + 1) % 5].pos[k0:k1]
    assert np.ptp(moving, axis=0).max() > 10 * np.ptp(held, axis=0).max()
