"""The twin's prior on the served cell: robot trials and successes of optimizations on
`sim serve`'s cell, with and without the simulated twin's optimized skill.

    .venv/bin/python benchmarks/twin_prior.py [--subjects 3] [--only 0,2] [--seed 0]
        [--reps 10] [--scenario paper-fr3-fast] [--out DIR] [--json]

The served cell is franky-sim's FR3 through pylibfranka (`sim serve`), a reality gap of
its own: 1.14 N·m of joint friction against our simulator's 0.3, and a lag of about 1.2 mm
in free descent. First a campaign of ``--subjects`` subjects runs in our simulator (the
twin: each subject taught, learned, optimized at its optimization layout, and executed
there ``--reps`` times). Then, per subject, the cell is served at that same layout
(`sim serve --run TWIN --subject ID --for-optimization`) and the subject's learned skill
optimized on it twice, each time on a freshly started cell: without a prior, and with the
twin's optimized skill as each stage's first trial (``optimize --prior-from``). Each
optimized skill is then executed ``--reps`` times there, an operator judging each
repetition from the cell's truth file (the gear seated and meshed). Before each repetition
the operator re-places the parts (`sim serve --replace`): the shaft back where it was
placed, the installed gear at the repetition's tooth phase, as the simulated protocol
does. The optimization's trials run one after another on the cell as they leave it, as on
a real arm.

Both optimizations run under ``--scenario``'s [optimization]: `paper-fr3-fast` is
`paper-fast`'s caps and rule, with a stage that starts from the twin's point running it
twice and stopping there if both runs succeeded (``StopConfig.prior_runs``). The learned
skill itself (HMM) is executed there too, on a cell of its own, so that an optimization that
made it worse shows. It writes DIR/twin-prior.json (with the provenance) and prints, per
subject, the served trials each spent and the successes.
Only one served cell runs at a time: it keeps libfranka's 1 kHz in wall-clock time, so
run it on a machine doing nothing else.
"""

from __future__ import annotations

import argparse
import json
import re
import secrets
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from assemblylearn.config import from_mapping
from assemblylearn.evaluation.campaign import CampaignConfig, run_campaign
from assemblylearn.evaluation.execute import execute_skill
from assemblylearn.evaluation.optimize_skill import optimize_subject
from assemblylearn.evaluation.rundir import RunDir
from assemblylearn.evaluation.synth import subject_id
from assemblylearn.franka.cells import (
    FrankaCell,
    FrankaTrialCell,
    assembled_question,
    franka_backend,
)
from assemblylearn.optimization.config import OptimizationConfig
from assemblylearn.provenance import provenance
from assemblylearn.scenario.loader import Scenario, load_scenario
from assemblylearn.sim.franky_cell import request_replace
from assemblylearn.skill.nominal import NominalSkill, load_nominal_skill
from assemblylearn.skill.optimized import load_optimized_parameters
from assemblylearn.skill.skill import Skill, SubtaskParameters
from assemblylearn.workers import stop_process


def serve(twin: Path, sid: str, ip: str, truth: Path) -> subprocess.Popen[str]:
    """`sim serve` of subject ``sid``'s optimization layout in run ``twin`` on ``ip``
    (loopback), once it accepts clients; its output into a log beside ``truth``."""
    log = truth.with_name("server.log")
    with log.open("w") as out:
        proc = subprocess.Popen([sys.executable, "-m", "assemblylearn.cli.app", "sim", "serve",
                                 "--hostname", ip, "--run", str(twin), "--subject", sid,
                                 "--for-optimization", "--truth", str(truth),
                                 "--replace", str(truth.with_name("replace.json"))],
                                stdout=out, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if "Connect to the server" in log.read_text():
            return proc
        time.sleep(0.1)
    stop_process(proc)
    raise RuntimeError(f"sim serve did not start: {log.read_text()[-2000:]}")


def on_served_cell(sc: Scenario, twin_run: Path, index: int, nominal: NominalSkill,
                   cfg: OptimizationConfig | None, twin: dict[str, SubtaskParameters] | None,
                   reps: int, seed: int, work: Path) -> dict[str, Any]:
    """One optimization of subject ``index`` on a fresh served cell (none with ``cfg``
    None: the learned skill as it is), and its skill's executions there."""
    work.mkdir(parents=True)
    truth = work / "truth.json"
    ip = f"127.{secrets.randbelow(250) + 1}.{secrets.randbelow(250) + 1}.{secrets.randbelow(250) + 1}"
    proc = serve(twin_run, subject_id(index), ip, truth)

    def operator(question: str) -> str:
        if (asked := re.match(r"repetition (\d+): re-place the parts", question)):
            # re-placed as the simulated protocol re-places them: the fixed part where it
            # was placed, the partner at the repetition's tooth phase
            request_replace(truth.with_name("replace.json"),
                            sc.execution_layout(seed, index, int(asked[1])).tooth_phase_rad)
            return ""
        if "[y/n]" not in question:
            return ""
        time.sleep(0.3)  # the truth file is rewritten every 0.1 s
        seen = json.loads(truth.read_text())
        return "y" if seen["seated"] and seen["meshed"] else "n"

    try:
        robot = franka_backend(ip, sc)
        cell = FrankaCell(robot, ask=operator, move_s=3.0, assembled=assembled_question(sc))
        if cfg is None:
            ex = execute_skill(sc, Skill(nominal=nominal), seed=seed, subject=index, reps=reps,
                               cell=cell)
            return {"successes": ex.successes, "reps": reps, "failures": ex.failure_reasons}
        t0 = time.perf_counter()
        res = optimize_subject(sc, nominal, seed=seed, subject=index, cfg=cfg,
                               directory=work / "opt",
                               cell=FrankaTrialCell(robot, move_s=2.0), twin=twin)
        wall = time.perf_counter() - t0
        ex = execute_skill(sc, Skill(nominal=nominal, parameters=res.parameters), seed=seed,
                           subject=index, reps=reps, cell=cell)
    finally:
        stop_process(proc)
    return {"trials": res.trials, "per_stage": {s: len(v.values) for s, v in res.stages.items()},
            "stopped": {s: v.stopped for s, v in res.stages.items() if v.stopped},
            "skipped": res.skipped, "robot_minutes": round(res.robot_time_s / 60, 2),
            "wall_s": round(wall, 1), "successes": ex.successes, "reps": reps,
            "failures": ex.failure_reasons,
            "first_trial_succeeded": {s: len(v.values) > 0 and not v.penalized[0]
                                      for s, v in res.stages.items()}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=3)
    ap.add_argument("--only", default=None,
                    help="serve only these subjects of the twin's (comma-separated numbers)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reps", type=int, default=10)
    ap.add_argument("--scenario", default="paper-fr3-fast",
                    help="an FR3 scenario: the twin's task and both runs' [optimization]")
    ap.add_argument("--out", type=Path, default=None,
                    help="where the runs go (default: a new temporary directory)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    cfg = from_mapping(OptimizationConfig, sc.optimization,
                       source=f"scenario {args.scenario!r} [optimization]")
    work = args.out or Path(tempfile.mkdtemp(prefix="twin-prior-"))
    out_json = work / "twin-prior.json"
    if out_json.exists():
        print(f"{out_json} exists: give another --out", file=sys.stderr)
        return 2
    twin_run = work / "twin"
    summary = run_campaign(CampaignConfig(scenario=args.scenario, subjects=args.subjects,
                                          reps=args.reps, seed=args.seed), twin_run)
    rd = RunDir(twin_run)
    subjects: list[dict[str, Any]] = []
    only = None if args.only is None else {int(k) for k in args.only.split(",")}
    for index, sim in enumerate(summary.per_subject):
        if only is not None and index not in only:
            continue
        sid = subject_id(index)
        nominal = load_nominal_skill(rd.skill(sid))
        twin = load_optimized_parameters(rd.skill(sid))
        served = {name: on_served_cell(sc, twin_run, index, nominal, c, prior, args.reps,
                                       args.seed, work / sid / name)
                  for name, c, prior in (("hmm", None, None), ("without", cfg, None),
                                         ("with_twin", cfg, twin))}
        subjects.append({"subject": sid, "twin_trials": sim.trials,
                         "sim_hmm": sim.hmm_successes, "sim_hmm_bo": sim.hmm_bo_successes,
                         **served})
        print(json.dumps(subjects[-1]), flush=True)
    out = {"scenario": args.scenario, "seed": args.seed, "reps": args.reps,
           "subjects": subjects, "provenance": provenance(sc)}
    out_json.write_text(json.dumps(out, indent=2))
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    table = Table(title=f"served cell, {args.scenario}, seed {args.seed} ({out_json})")
    for col in ("subject", "twin: sim trials", "sim HMM / HMM+BO", "served HMM",
                "served trials without", "successes", "served trials with twin", "successes"):
        table.add_column(col)
    for s in subjects:
        table.add_row(s["subject"], str(s["twin_trials"]),
                      f"{s['sim_hmm']}/{args.reps} · {s['sim_hmm_bo']}/{args.reps}",
                      f"{s['hmm']['successes']}/{args.reps}",
                      f"{s['without']['trials']} {s['without']['per_stage']}",
                      f"{s['without']['successes']}/{args.reps}",
                      f"{s['with_twin']['trials']} {s['with_twin']['per_stage']}",
                      f"{s['with_twin']['successes']}/{args.reps}")
    Console().print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
