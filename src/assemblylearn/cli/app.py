"""``assemblylearn``: the command line (DESIGN's contract; scripts depend on it).

Every command takes ``--json`` and then prints exactly one JSON object on stdout;
progress and messages go to stderr. User errors exit with status 2 and one line that
names the file, field or value at fault.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from assemblylearn.errors import AssemblyLearnError

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="A sensorless robot learns and optimizes a gear assembly.")
sim_app = typer.Typer(no_args_is_help=True, help="Run the simulated cell.")
bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks of the speed targets.")
app.add_typer(sim_app, name="sim")
app.add_typer(bench_app, name="bench")

err_console = Console(stderr=True)
out_console = Console()

JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")]
ScenarioOpt = Annotated[str, typer.Option(help="Scenario name (paper, relocated) or a TOML path.")]


def _emit(result: dict[str, Any], as_json: bool, title: str) -> None:
    if as_json:
        sys.stdout.write(json.dumps(result, sort_keys=True) + "\n")
        return
    table = Table(title=title)
    table.add_column("key")
    table.add_column("value")
    for k, v in result.items():
        table.add_row(k, f"{v:.4g}" if isinstance(v, float) else str(v))
    out_console.print(table)


def _fail(exc: AssemblyLearnError) -> None:
    err_console.print(f"[red]error:[/red] {exc}")
    raise typer.Exit(code=2)


@sim_app.command("trial")
def sim_trial(
    scenario: ScenarioOpt = "paper",
    layout_seed: Annotated[int, typer.Option(help="Which layout of the scenario to draw.")] = 0,
    taught_offset_mm: Annotated[tuple[float, float], typer.Option(
        help="Taught location minus true location, x and y [mm].")] = (0.0, 0.0),
    taught_offset_deg: Annotated[float, typer.Option(
        help="Taught psi minus true psi [deg].")] = 0.0,
    law: Annotated[str, typer.Option(help="Impedance law: shaped or franka.")] = "shaped",
    video: Annotated[Path | None, typer.Option(help="Write an MP4 of the trial.")] = None,
    fps: Annotated[int, typer.Option(min=1, max=120, help="Video frame rate.")] = 30,
    as_json: JsonOpt = False,
) -> None:
    """Scripted minimum-jerk approach → insertion → push (ψ wiggle) toward the taught location."""
    from assemblylearn.sim.scenario import load_scenario
    from assemblylearn.sim.scripted import run_scripted_trial
    from assemblylearn.sim.simulator import Simulator

    if law not in ("shaped", "franka"):
        _fail(AssemblyLearnError(f"--law must be 'shaped' or 'franka', got {law!r}"))
    try:
        if video is not None:
            from assemblylearn.sim.video import check_rendering

            check_rendering()
        sc = load_scenario(scenario)
        layout = sc.sample_layout(layout_seed)
        with err_console.status("building the scene"):
            sim = Simulator(sc.sim_config(), layout)
        with err_console.status("simulating approach → insertion → push"):
            summary, records = run_scripted_trial(
                sim, sc.trial, taught_dx_m=taught_offset_mm[0] / 1000,
                taught_dy_m=taught_offset_mm[1] / 1000,
                taught_dpsi_rad=math.radians(taught_offset_deg), law=law)
        if video is not None:
            from assemblylearn.sim.video import render_records

            with err_console.status(f"rendering {video}"):
                summary["video_frames"] = render_records(sim, records, video, fps=fps)
            summary["video"] = str(video)
    except AssemblyLearnError as exc:
        _fail(exc)
    summary["layout"] = {"x_m": layout.x_m, "y_m": layout.y_m,
                         "psi_deg": math.degrees(layout.psi_rad),
                         "tooth_phase_deg": math.degrees(layout.tooth_phase_rad)}
    summary["law"] = law
    _emit(summary, as_json, "sim trial")


@bench_app.command("sim")
def bench_sim(
    scenario: ScenarioOpt = "paper",
    layout_seed: Annotated[int, typer.Option(help="Which layout to run.")] = 0,
    repeats: Annotated[int, typer.Option(min=1, help="Runs per law; medians reported.")] = 3,
    as_json: JsonOpt = False,
) -> None:
    """Real-time factors: free motion, contact, and the physics floor, per law."""
    from assemblylearn.bench.sim import run_sim_benchmark
    from assemblylearn.sim.scenario import load_scenario

    try:
        sc = load_scenario(scenario)
    except AssemblyLearnError as exc:
        _fail(exc)
    with err_console.status("benchmarking") as status:
        res = run_sim_benchmark(sc, layout_seed=layout_seed, repeats=repeats,
                                progress=lambda msg: status.update(f"benchmarking: {msg}"))
    if as_json:
        _emit(res, True, "")
        return
    table = Table(title=f"bench sim (median of {repeats}, one core)")
    table.add_column("metric")
    laws = [k for k in ("shaped", "franka") if k in res]
    for law in laws:
        table.add_column(law, justify="right")
    for key in sorted(res[laws[0]]):
        table.add_row(key, *(f"{res[law].get(key, float('nan')):.3g}" for law in laws))
    out_console.print(table)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
