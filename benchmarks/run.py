"""Run every benchmark of the speed targets in one process and print the figures side by side.

    .venv/bin/python benchmarks/run.py [--repeats N] [--json]

Machines are shared and noisy: the figures are medians over repeats, and each ratio
(controller ÷ physics, contact ÷ floor) is measured within one run on the same states.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from assemblylearn.bench.demos import run_demos_benchmark
from assemblylearn.bench.franka import run_franka_tick_benchmark
from assemblylearn.bench.learn import run_learn_benchmark
from assemblylearn.bench.sim import run_sim_benchmark
from assemblylearn.scenario.loader import load_scenario

TARGETS = {  # docs/design.md's speed targets, one core
    "rtf_contact": 40.0,
    "rtf_free": 80.0,
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    # one core, as the targets are stated
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    res = run_sim_benchmark(load_scenario("paper"), repeats=args.repeats,
                            progress=lambda m: print(f"  sim: {m}", file=sys.stderr))
    print("  demos: 4 subjects on 2 workers", file=sys.stderr)
    demos = run_demos_benchmark(subjects=4, workers=2)
    print("  learn: 5 demonstrations × 6 DoF × 10 s", file=sys.stderr)
    learn = run_learn_benchmark()
    print("  franka: the arm's control tick, compiled and NumPy", file=sys.stderr)
    franka = run_franka_tick_benchmark(repeats=args.repeats)
    if args.json:
        print(json.dumps({"sim": res, "demos": demos, "learn": learn, "franka": franka},
                         sort_keys=True))
        return 0
    print(f"bench sim (median of {args.repeats} runs of the scripted assembly, layout 0)")
    laws = ("shaped", "franka")
    print(f"{'metric':28s}" + "".join(f"{law:>12s}" for law in laws) + f"{'target':>10s}")
    for key in sorted(res["shaped"]):
        target = TARGETS.get(key)
        row = "".join(f"{res[law].get(key, float('nan')):12.3g}" for law in laws)
        print(f"{key:28s}{row}{'' if target is None else f'{target:>10.0f}'}")
    own = res["tooth_model"]
    for other, speedup in res["teeth_speedup"].items():
        print(f"teeth: {own} {res['teeth'][own]['rtf_contact']:.3g}× vs {other} "
              f"{res['teeth'][other]['rtf_contact']:.3g}× in contact (push "
              f"{res['teeth'][own]['rtf_push']:.3g}× vs {res['teeth'][other]['rtf_push']:.3g}×),"
              f" {other} ÷ {own} = {speedup:.2f} (paired runs, shaped law)")
    print()
    print("bench demos (simulated teacher, 4 subjects × 3 subtasks × 5, 2 workers)")
    print(f"  {demos['demonstrations_per_minute']:.0f} demonstrations/min; the paper's set "
          f"(225) in {demos['paper_set_minutes']:.2f} min (target < 5); "
          f"{demos['real_time_factor']:.0f}× real time")
    print()
    print(f"bench learn: {learn['seconds']:.3f} s for 5 demonstrations × 6 DoF × 10 s at 1 kHz "
          f"(target < 0.5 s)")
    print()
    print(f"bench franka: the arm's tick {franka['compiled_tick_us']:.1f} µs compiled, "
          f"{franka['numpy_tick_us']:.1f} µs with the NumPy laws ({franka['speedup']:.1f}× "
          f"faster; 1000 µs per tick at 1 kHz)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
