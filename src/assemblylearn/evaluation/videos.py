"""Videos for the report: one repetition per method of the campaign's worst subject, as it
ran, so that a reader sees how the skill the rates are about fails (or succeeds).

The campaign keeps no execution records (150 repetitions × 3 subtasks per method would fill
a laptop's disk), so the repetition shown is run again from its seed: an execution is
deterministic in (seed, subject, repetition), and the video's caption says whether the re-run
came out as the campaign's execution did.
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass

from assemblylearn.demos.record import subject_number
from assemblylearn.evaluation.execute import execute_skill, render_repetition, search_config
from assemblylearn.evaluation.rundir import RunDir
from assemblylearn.scenario.loader import Scenario
from assemblylearn.skill.nominal import load_nominal_skill
from assemblylearn.skill.optimized import load_optimized_parameters
from assemblylearn.skill.skill import Skill

FPS = 30  # render_repetition's frame rate
# method → the campaign's execution summary of it (RUN/execution/ID/NAME.json)
EXECUTIONS = {"HMM": "nominal.json", "HMM+search": "nominal-search.json", "HMM+BO": "optimized.json"}


@dataclass(frozen=True, kw_only=True)
class Video:
    method: str
    file: str  # relative to the report folder
    subject: str
    rep: int
    success: bool
    same_as_campaign: bool
    speed: float = 1.0  # times real time (a long search plays faster: sim.video.MAX_VIDEO_S)

    def caption(self) -> str:
        what = "succeeded" if self.success else "failed"
        check = "" if self.same_as_campaign else " (the re-run differs from the campaign's execution)"
        fast = f", played {self.speed:.0f}× faster" if self.speed > 1.05 else ""
        return (f"{self.method}, subject {self.subject}, repetition {self.rep}: "
                f"{what}{check}{fast}")


def worst_subject_videos(rd: RunDir, scenario: Scenario, *, seed: int, subject: str,
                         searched: bool) -> list[Video]:
    """Render into ``rd.report()`` one repetition per method of ``subject``: its first
    failure in the campaign's execution (else repetition 0)."""
    nominal = load_nominal_skill(rd.skill(subject))
    search = search_config(scenario) if searched else None
    skills = {"HMM": Skill(nominal=nominal)}
    if searched:
        skills["HMM+search"] = Skill(nominal=nominal, search=search)
    skills["HMM+BO"] = Skill(nominal=nominal, parameters=load_optimized_parameters(rd.skill(subject)),
                             search=search)
    number = subject_number(subject)
    videos = []
    for method, skill in skills.items():
        done = json.loads((rd.execution(subject) / EXECUTIONS[method]).read_text())
        reps = done.get("repetitions", [])
        failed = [r for r in reps if not r["success"]]
        shown = failed[0] if failed else (reps[0] if reps else {"rep": 0, "success": True})
        rep = int(shown["rep"])
        name = f"video-{method.lower().replace('+', '-')}-subject-{subject}.mp4"
        with tempfile.TemporaryDirectory(dir=rd.report()) as tmp:
            again = execute_skill(scenario, skill, seed=seed, subject=number, reps=1,
                                  first_rep=rep, out_dir=tmp)
            frames = render_repetition(scenario, tmp, seed=seed, subject=number, rep=rep,
                                       path=rd.report() / name, fps=FPS)
        ok = again.successes == 1
        videos.append(Video(method=method, file=name, subject=subject, rep=rep, success=ok,
                            same_as_campaign=ok == bool(shown["success"]),
                            speed=round(max(1.0, again.sim_time_s * FPS / max(frames, 1)), 1)))
    return videos
