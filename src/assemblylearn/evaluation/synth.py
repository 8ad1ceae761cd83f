"""``demos synth``: simulated demonstrations for a set of subjects, in parallel, resumable.

Each subject is one task: it draws its teaching layout and style from the run's seed
and its index, builds its own simulator, gives ``per_subtask`` demonstrations of each
subtask, and writes ``subject-ID.h5`` atomically when complete. A run that is killed
keeps every finished subject; running it again skips them, and because every subject
depends only on (seed, index) the result equals an uninterrupted run.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from assemblylearn.demos.record import SUBTASKS, Demonstration
from assemblylearn.demos.storage import read_demonstrations, write_demonstrations
from assemblylearn.errors import RecordError
from assemblylearn.evaluation.rundir import run_of_demos_dir
from assemblylearn.scenario.loader import Scenario, load_scenario
from assemblylearn.sim.simulator import Simulator
from assemblylearn.sim.teacher import TeacherConfig, demonstrate, sample_style
from assemblylearn.workers import die_with_parent


def subject_id(index: int) -> str:
    return f"{index:02d}"


def subject_file(out_dir: str | Path, index: int) -> Path:
    return Path(out_dir) / f"subject-{subject_id(index)}.h5"


@dataclass(frozen=True)
class SubjectResult:
    index: int
    path: str
    n_demonstrations: int
    n_flawed: int
    n_redos: int
    sim_time_s: float
    wall_time_s: float
    skipped: bool


def synthesize_subject(scenario: Scenario, index: int, *, seed: int, per_subtask: int,
                       cfg: TeacherConfig) -> list[Demonstration]:
    """All demonstrations of subject ``index`` (deterministic in seed and index)."""
    layout = scenario.teaching_layout(seed, index)
    sim = Simulator(scenario.sim_config(), layout)
    ss = np.random.SeedSequence([seed, index, 0xDE30])
    style_ss, *demo_ss = ss.spawn(1 + len(SUBTASKS) * per_subtask)
    style = sample_style(cfg, np.random.default_rng(style_ss))
    demos = []
    k = 0
    for subtask in SUBTASKS:
        for _ in range(per_subtask):
            seed_k = int(demo_ss[k].generate_state(1)[0])
            demo, _ = demonstrate(sim, subject_id(index), subtask, style, cfg, seed_k)
            demos.append(demo)
            k += 1
    return demos


SYNTH_PROVENANCE = "simulated-teacher"


def _existing(path: Path, per_subtask: int) -> list[Demonstration]:
    """The demonstrations of a subject file this synthesis made before (it is skipped).

    A file is only ever written whole, so one that holds anything else (imported
    demonstrations, another number per subtask, an unreadable file) was not made by this
    run: it is refused, never replaced."""
    try:
        demos = read_demonstrations(path)
    except RecordError as exc:
        raise RecordError(f"{exc}; demos synth does not replace a file it cannot read, move "
                          "it away or choose another --out") from None
    foreign = sorted({d.provenance for d in demos if d.provenance != SYNTH_PROVENANCE})
    if foreign:
        raise RecordError(f"{path}: holds demonstrations demos synth did not make ({', '.join(foreign)}); "
                          "it keeps them: choose another --out")
    counts = {s: sum(d.subtask == s for d in demos) for s in SUBTASKS}
    if any(n != per_subtask for n in counts.values()):
        raise RecordError(f"{path}: holds {counts} demonstrations, not {per_subtask} per subtask "
                          "as asked (--per-subtask); it is kept: choose another --out")
    return demos


def _run_subject(scenario_ref: str, index: int, seed: int, per_subtask: int, out_dir: str,
                 cfg: TeacherConfig) -> SubjectResult:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    wall0 = time.perf_counter()
    scenario = load_scenario(scenario_ref)
    demos = synthesize_subject(scenario, index, seed=seed, per_subtask=per_subtask, cfg=cfg)
    path = subject_file(out_dir, index)
    write_demonstrations(path, demos)
    return _result(index, path, demos, time.perf_counter() - wall0, skipped=False)


def _result(index: int, path: Path, demos: list[Demonstration], wall_s: float,
            skipped: bool) -> SubjectResult:
    return SubjectResult(
        index=index, path=str(path), n_demonstrations=len(demos),
        n_flawed=sum(d.metadata.get("ground_truth", {}).get("flaw") is not None for d in demos),
        n_redos=sum(int(d.metadata.get("redos", 0)) for d in demos),
        sim_time_s=sum(d.duration_s for d in demos), wall_time_s=wall_s, skipped=skipped)


def synthesize(scenario_ref: str, *, subjects: int, per_subtask: int, seed: int,
               out_dir: str | Path, workers: int = 1, cfg: TeacherConfig | None = None,
               progress: Callable[[SubjectResult], None] | None = None) -> dict[str, Any]:
    """Synthesize ``subjects`` subjects into ``out_dir``; finished subjects are kept."""
    cfg = cfg or TeacherConfig()
    sc = load_scenario(scenario_ref)  # fail early on a bad scenario
    out = Path(out_dir)
    existing = {i: _existing(subject_file(out, i), per_subtask) for i in range(subjects)
                if subject_file(out, i).exists()}
    run_of_demos_dir(out).write_info({"scenario": scenario_ref, "seed": seed,
                                      "subjects": subjects, "per_subtask": per_subtask,
                                      "search": sc.search.enabled},
                                     identity=("scenario", "seed", "per_subtask", "search"),
                                     scenario=sc)
    out.mkdir(parents=True, exist_ok=True)
    wall0 = time.perf_counter()
    results: list[SubjectResult] = []
    todo = []
    for i in range(subjects):
        if i in existing:
            r = _result(i, subject_file(out, i), existing[i], 0.0, skipped=True)
            results.append(r)
            if progress:
                progress(r)
        else:
            todo.append(i)
    if workers <= 1:
        for i in todo:
            r = _run_subject(scenario_ref, i, seed, per_subtask, str(out), cfg)
            results.append(r)
            if progress:
                progress(r)
    else:
        with ProcessPoolExecutor(max_workers=workers, initializer=die_with_parent,
                                 initargs=(os.getpid(),)) as pool:
            futs = [pool.submit(_run_subject, scenario_ref, i, seed, per_subtask, str(out), cfg)
                    for i in todo]
            for fut in as_completed(futs):
                r = fut.result()
                results.append(r)
                if progress:
                    progress(r)
    results.sort(key=lambda r: r.index)
    n = sum(r.n_demonstrations for r in results)
    return {
        "subjects": subjects, "per_subtask": per_subtask, "seed": seed, "out": str(out),
        "files": [r.path for r in results], "n_demonstrations": n,
        "flawed_fraction": sum(r.n_flawed for r in results) / max(n, 1),
        "redos": sum(r.n_redos for r in results),
        "skipped_subjects": sum(r.skipped for r in results),
        "sim_time_s": sum(r.sim_time_s for r in results),
        "wall_time_s": time.perf_counter() - wall0,
    }
