"""``assemblylearn bench``: the speed targets (simulation, demonstrations, the arm's
control tick, BO); ``bench learn`` is registered by ``learn_cmd``."""

from __future__ import annotations

from typing import Annotated

import typer
from rich.table import Table

from assemblylearn.cli.common import JsonOpt, ScenarioOpt, emit, err_console, guarded, out_console
from assemblylearn.scenario.loader import load_scenario

bench_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                        help="Benchmarks of the speed targets.")


@bench_app.command("sim")
@guarded
def bench_sim(
    scenario: ScenarioOpt = "paper",
    layout_seed: Annotated[int, typer.Option(help="Which layout to run.")] = 0,
    repeats: Annotated[int, typer.Option(min=1, help="Runs per law; medians reported.")] = 3,
    as_json: JsonOpt = False,
) -> None:
    """Real-time factors: free motion, contact, and the physics floor, per law and per
    tooth model."""
    from assemblylearn.bench.sim import run_sim_benchmark

    sc = load_scenario(scenario)
    with err_console.status("benchmarking") as status:
        res = run_sim_benchmark(sc, layout_seed=layout_seed, repeats=repeats,
                                progress=lambda msg: status.update(f"benchmarking: {msg}"))
    if as_json:
        emit(res, True, "")
        return
    table = Table(title=f"bench sim (median of {repeats}, one core)")
    table.add_column("metric")
    laws = [k for k in ("shaped", "franka") if k in res]
    for law in laws:
        table.add_column(law, justify="right")
    for key in sorted(res[laws[0]]):
        table.add_row(key, *(f"{res[law].get(key, float('nan')):.3g}" for law in laws))
    out_console.print(table)
    own = res["tooth_model"]
    teeth = Table(title=f"teeth ({laws[0]} law, runs interleaved with the above)")
    teeth.add_column("tooth model")
    for key in ("rtf_contact", "rtf_insert", "rtf_push", "physics_us_contact"):
        teeth.add_column(key, justify="right")
    teeth.add_column(f"over {own} (paired)", justify="right")
    for model, figs in res["teeth"].items():
        speedup = res["teeth_speedup"].get(model)
        teeth.add_row(model + (" (scenario's)" if model == own else ""),
                      *(f"{figs[k]:.3g}" for k in ("rtf_contact", "rtf_insert", "rtf_push",
                                                   "physics_us_contact")),
                      "" if speedup is None else f"{speedup:.2f}×")
    out_console.print(teeth)


@bench_app.command("demos")
@guarded
def bench_demos(
    subjects: Annotated[int, typer.Option(min=1, help="Subjects to synthesize.")] = 2,
    workers: Annotated[int, typer.Option(min=1, help="Parallel processes.")] = 2,
    as_json: JsonOpt = False,
) -> None:
    """Simulated demonstrations per minute (and the paper's set extrapolated)."""
    from assemblylearn.bench.demos import run_demos_benchmark

    with err_console.status("synthesizing demonstrations"):
        res = run_demos_benchmark(subjects=subjects, workers=workers)
    emit(res, as_json, "bench demos")


@bench_app.command("franka")
@guarded
def bench_franka(
    ticks: Annotated[int, typer.Option(min=10, help="States per pass.")] = 2000,
    repeats: Annotated[int, typer.Option(min=1, help="Passes; the median is reported.")] = 5,
    as_json: JsonOpt = False,
) -> None:
    """The real arm's control tick: compiled against the NumPy laws, per tick."""
    from assemblylearn.bench.franka import run_franka_tick_benchmark

    with err_console.status("timing the arm's control tick"):
        res = run_franka_tick_benchmark(ticks=ticks, repeats=repeats)
    emit(res, as_json, "bench franka")


@bench_app.command("bo")
@guarded
def bench_bo(as_json: JsonOpt = False) -> None:
    """Seconds per BO suggestion (100 observations, 10-D) and simulated trials per minute."""
    from assemblylearn.bench.bo import run_bo_benchmark, run_trials_benchmark

    with err_console.status("timing BO suggestions"):
        res = run_bo_benchmark()
    with err_console.status("timing simulated trials"):
        res.update(run_trials_benchmark())
    res.pop("suggestion_seconds", None)
    emit(res, as_json, "bench bo")
