"""kill -9 in the middle of a trial, then resume: no trial lost, none repeated, and the same
final best as a run that was never interrupted (same seed).

The optimization runs in a subprocess (``tests.optimization.helpers hang``) whose objective
writes a marker file and sleeps inside trial HANG_AT; the test SIGKILLs it there, resumes the
store in this process, and compares with an uninterrupted run.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from assemblylearn.optimization import TrialOutcome, TrialStore
from assemblylearn.optimization.store import JOURNAL_FILE
from assemblylearn.seam.record import load_trial_record
from tests.optimization.helpers import run_into, smooth_objective

ROOT = Path(__file__).resolve().parents[2]
MARKER_TIMEOUT_S = 120.0  # the subprocess imports torch and runs HANG_AT trials first


def kill_during_trial(store: Path, optimizer: str, seed: int, budget: int, hang_at: int) -> None:
    marker = store.parent / f"{store.name}.in-trial"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tests.optimization.helpers", "hang", str(store), optimizer, str(seed),
         str(budget), str(hang_at), str(marker)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        t0 = time.monotonic()
        while not marker.exists():
            if proc.poll() is not None:
                _, err = proc.communicate()
                pytest.fail(f"the optimization ended before trial {hang_at} (rc {proc.returncode}):\n"
                            f"{err.decode()}")
            if time.monotonic() - t0 > MARKER_TIMEOUT_S:
                pytest.fail(f"trial {hang_at} did not start within {MARKER_TIMEOUT_S} s")
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        assert proc.returncode == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()  # type: ignore[union-attr]
        proc.stderr.close()  # type: ignore[union-attr]


@pytest.mark.slow
@pytest.mark.parametrize(("optimizer", "budget", "hang_at"), [("random", 8, 5), ("bo", 9, 7)])
def test_kill_9_during_a_trial_then_resume(tmp_path: Path, optimizer: str, budget: int,
                                           hang_at: int) -> None:
    # bo: 5 Sobol points, then GP suggestions; trial 7 is a GP suggestion
    seed = 11
    store = tmp_path / "killed"
    kill_during_trial(store, optimizer, seed, budget, hang_at)

    killed = TrialStore.load(store)
    assert len(killed.trials) == hang_at
    assert killed.pending is not None and killed.pending.index == hang_at
    last = (store / JOURNAL_FILE).read_bytes().splitlines()[-1]
    assert json.loads(last)["event"] == "start"

    calls: list[dict[str, float]] = []

    def counting(params: dict[str, float]) -> TrialOutcome:
        calls.append(params)
        return smooth_objective(params)

    resumed = run_into(store, optimizer, seed, budget, counting)
    reference = run_into(tmp_path / "uninterrupted", optimizer, seed, budget)

    # none lost, none repeated: exactly the unfinished trials ran, the interrupted one first
    assert len(calls) == budget - hang_at
    assert calls[0] == killed.pending.params
    assert resumed.n_resumed == hang_at and resumed.n_rerun == 1
    assert [t.index for t in resumed.trials] == list(range(budget))
    assert [t.attempts for t in resumed.trials] == [2 if i == hang_at else 1 for i in range(budget)]
    ends = [json.loads(x) for x in (store / JOURNAL_FILE).read_bytes().splitlines()]
    end_indices = [x["index"] for x in ends if x["event"] == "end"]
    assert end_indices == list(range(budget))
    # the same trials, values and best as the uninterrupted run
    assert [(t.params, t.value) for t in resumed.trials] == [(t.params, t.value) for t in reference.trials]
    assert resumed.best is not None and reference.best is not None
    assert (resumed.best.index, resumed.best.params, resumed.best.value) == \
        (reference.best.index, reference.best.params, reference.best.value)
    for t in resumed.trials:
        assert t.record_file is not None
        assert load_trial_record(store / t.record_file).x_pos[0, 0] == t.value
