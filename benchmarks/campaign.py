"""The campaign benchmark: the full ``paper`` reproduction on 2 workers, its wall time
against DESIGN's 10-minute target and where the time goes.

    .venv/bin/python benchmarks/campaign.py [--scenario paper] [--quick] [--workers 2]
                                           [--budgets 60,50,30] [--out DIR] [--json]

It runs in a fresh temporary run directory (or ``--out``, which must be new), so nothing is
reused from an earlier run.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

from assemblylearn.evaluation.campaign import CampaignConfig, run_campaign

TARGET_WALL_S = 600.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--quick", action="store_true", help="3 subjects, reduced budgets")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--budgets", default=None, help="e.g. 40,35,25")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    extra: dict[str, Any] = {"scenario": args.scenario}
    if args.budgets:
        extra["budgets"] = tuple(int(b) for b in args.budgets.split(","))
    cfg = CampaignConfig.quick(**extra) if args.quick else CampaignConfig(**extra)
    with tempfile.TemporaryDirectory(prefix="assemblylearn-campaign-") as tmp:
        out = args.out or Path(tmp) / "run"
        if out.exists():
            print(f"--out {out}: must not exist (the benchmark recomputes everything)",
                  file=sys.stderr)
            return 2
        done = [0]

        def progress(r: dict[str, object]) -> None:
            done[0] += 1
            print(f"  subject {r['subject']} done ({done[0]}/{cfg.subjects})", file=sys.stderr)

        res = run_campaign(cfg, out, workers=args.workers, progress=progress)
    steps = res["step_wall_s"]
    busy = sum(steps.values())
    if args.json:
        print(json.dumps({k: res[k] for k in ("wall_time_s", "step_wall_s", "hmm_success_rate",
                                               "hmm_success_ci", "hmm_bo_success_rate",
                                               "hmm_bo_success_ci", "trials_per_subject",
                                               "sim_time_s")}, sort_keys=True))
        return 0
    print(f"campaign {res['scenario']}: {res['subjects']} subjects × {res['reps']} reps, "
          f"budgets {res['budgets']}, {args.workers} workers")
    target = "" if args.quick else f" (target ≤ {TARGET_WALL_S:.0f} s, ratio " \
        f"{res['wall_time_s'] / TARGET_WALL_S:.2f})"
    print(f"  wall time {res['wall_time_s']:.0f} s{target}")
    print(f"  simulated {res['sim_time_s']:.0f} s of executions; worker time {busy:.0f} s, "
          f"parallel efficiency {busy / (args.workers * res['wall_time_s']):.2f}")
    for step, sec in sorted(steps.items(), key=lambda kv: -kv[1]):
        print(f"  {step:18s} {sec:8.0f} s  {100 * sec / busy:5.1f} %")
    lo, hi = res["hmm_success_ci"]
    print(f"  HMM    {100 * res['hmm_success_rate']:.1f} % ({100 * lo:.0f}–{100 * hi:.0f})")
    lo, hi = res["hmm_bo_success_ci"]
    print(f"  HMM+BO {100 * res['hmm_bo_success_rate']:.1f} % ({100 * lo:.0f}–{100 * hi:.0f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
