"""``demos synth``: deterministic per subject, and a killed run resumes to the same result."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from assemblylearn.demos.storage import read_demonstrations
from assemblylearn.evaluation.synth import synthesize

ARGS = ["demos", "synth", "--scenario", "paper", "--subjects", "3", "--per-subtask", "2",
        "--seed", "5", "--workers", "1"]


def _cli(*args: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-m", "assemblylearn.cli.app", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


@pytest.mark.slow
def test_killed_run_resumes_to_what_an_uninterrupted_run_gives(tmp_path: Path) -> None:
    killed, fresh = tmp_path / "killed", tmp_path / "fresh"
    proc = _cli(*ARGS, "--out", str(killed), "--json")
    deadline = time.monotonic() + 300
    while not (killed / "subject-00.h5").exists():
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = sorted(p.name for p in killed.glob("subject-*.h5"))
    assert "subject-00.h5" in finished and len(finished) < 3
    kept = read_demonstrations(killed / "subject-00.h5")  # readable after the kill
    assert len(kept) == 6
    resumed = synthesize("paper", subjects=3, per_subtask=2, seed=5, out_dir=killed)
    assert resumed["skipped_subjects"] == len(finished)
    synthesize("paper", subjects=3, per_subtask=2, seed=5, out_dir=fresh, workers=2)
    for i in range(3):
        a = read_demonstrations(killed / f"subject-{i:02d}.h5")
        b = read_demonstrations(fresh / f"subject-{i:02d}.h5")
        assert len(a) == len(b) == 6
        assert all(x.same_data(y) for x, y in zip(a, b, strict=True))
    assert not list(killed.glob("*.tmp"))
