"""The simulated human teacher on the simulated Panda (real physics)."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from scipy.signal import welch

from assemblylearn.demos.record import Demonstration
from assemblylearn.evaluation.synth import synthesize_subject
from assemblylearn.scenario.loader import load_scenario
from assemblylearn.seam.plan import DOF_NAMES
from assemblylearn.sim.teacher import FLAWS, TeacherConfig, draw_flaw

FLAW_RATE = 0.2


@pytest.fixture(scope="module")
def two_subjects() -> list[list[Demonstration]]:
    sc = load_scenario("paper")
    return [synthesize_subject(sc, i, seed=11, per_subtask=5, cfg=TeacherConfig())
            for i in (0, 1)]


def test_flaw_draw_is_one_in_five_and_every_kind_occurs() -> None:
    cfg = TeacherConfig()
    draws = [draw_flaw(cfg, np.random.SeedSequence(s)) for s in range(4000)]
    rate = sum(d is not None for d in draws) / len(draws)
    assert abs(rate - FLAW_RATE) < 0.02
    kinds = Counter(d for d in draws if d is not None)
    assert set(kinds) == set(FLAWS) and min(kinds.values()) > 200


@pytest.mark.slow
def test_every_insertion_and_push_physically_succeeds(two_subjects) -> None:
    for demos in two_subjects:
        assert len(demos) == 15
        for d in demos:
            final = d.metadata["ground_truth"]["final_state"]
            if d.subtask == "insert":
                assert final["on_axis"] and final["engagement_m"] > 0.005, d.metadata
            elif d.subtask == "push":
                assert final["seated"] and final["meshed"], d.metadata
            assert d.metadata["redos"] == len(d.metadata["redo_reasons"])


@pytest.mark.slow
def test_recording_is_1khz_for_the_fixed_time(two_subjects) -> None:
    cfg = TeacherConfig()
    for d in two_subjects[0]:
        assert d.rate_hz == 1000.0
        assert np.allclose(np.diff(d.t), 1e-3)
        assert d.duration_s == pytest.approx(cfg.recording_s(d.subtask))
        assert d.provenance == "simulated-teacher"


@pytest.mark.slow
def test_flawed_fraction_is_near_one_in_five(two_subjects) -> None:
    flawed = [d.metadata["ground_truth"]["flaw"] for s in two_subjects for d in s]
    frac = sum(f is not None for f in flawed) / len(flawed)
    assert 0.05 <= frac <= 0.4  # 30 draws at p = 0.2: within ~2.5 standard deviations


@pytest.mark.slow
def test_subjects_differ_more_than_a_subjects_own_demonstrations(two_subjects) -> None:
    a = [d for d in two_subjects[0] if d.subtask == "approach"]
    b = [d for d in two_subjects[1] if d.subtask == "approach"]
    ratios = []
    for k in range(len(DOF_NAMES)):
        ma = np.mean([d.pose[:, k] for d in a], axis=0)
        mb = np.mean([d.pose[:, k] for d in b], axis=0)
        within = np.mean([np.sqrt(np.mean((d.pose[:, k] - ma) ** 2)) for d in a])
        ratios.append(np.sqrt(np.mean((ma - mb) ** 2)) / within)
    assert max(ratios) > 2.0, ratios


@pytest.mark.slow
def test_recorded_pose_shows_tremor_in_the_8_to_12_hz_band(two_subjects) -> None:
    d = next(d for d in two_subjects[0] if d.subtask == "approach")
    hold = d.t > d.duration_s - 1.5  # the hand holds still at the end: tremor remains
    for k in range(3):
        f, p = welch(d.pos[hold, k] - d.pos[hold, k].mean(), fs=d.rate_hz, nperseg=512)
        band = p[(f >= 8) & (f <= 12)].mean()
        around = np.concatenate([p[(f >= 2) & (f < 6)], p[(f > 15) & (f <= 25)]]).mean()
        assert band > 5 * around, (DOF_NAMES[k], band, around)
    amp = np.std(d.pos[hold, :3] - d.pos[hold, :3].mean(axis=0), axis=0).max() * np.sqrt(2)
    assert 0.05e-3 < amp < 1.0e-3  # of the order of the configured 0.3 mm
