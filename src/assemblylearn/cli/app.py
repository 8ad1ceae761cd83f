"""``assemblylearn``: the command line (docs/design.md's contract; scripts depend on it).

Every command takes ``--json`` and then prints exactly one JSON object on stdout;
progress and messages go to stderr. User errors exit with status 2 and one line that
names the file, field or value at fault.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Annotated, Any, cast

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from assemblylearn.cli.common import (
    FIGURE_SUFFIXES,
    VIDEO_SUFFIXES,
    check_out_dir,
    check_output,
    check_subject,
    fail,
    guarded,
)
from assemblylearn.demos.record import subject_number
from assemblylearn.errors import AssemblyLearnError

# help texts are plain text: units in brackets ([mm], [deg]) and TOML tables
# ([optimization]) must not be read as rich markup
app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                  help="A sensorless robot learns and optimizes a gear assembly.")
sim_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help="Run the simulated cell.")
bench_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                        help="Benchmarks of the speed targets.")
demos_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                        help="Demonstrations: synthesize, import, show.")
import_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                         help="Import recordings as demonstrations.")
robot_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                        help="A real Franka arm (or a protocol simulator) through pylibfranka.")
app.add_typer(sim_app, name="sim")
app.add_typer(bench_app, name="bench")
app.add_typer(demos_app, name="demos")
demos_app.add_typer(import_app, name="import")
app.add_typer(robot_app, name="robot")

err_console = Console(stderr=True)
out_console = Console()

JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")]
ScenarioOpt = Annotated[str, typer.Option(help="Scenario name (paper, relocated) or a TOML path.")]
# a demonstration of one subtask longer than this is most likely a whole session [s]
LONG_DEMO_S = 60.0
ImportScenarioOpt = Annotated[str, typer.Option(
    help="With --out RUN/demos/subject-ID.h5: the scenario RUN's run.json records (a name or "
         "a TOML path); the cell the demonstrations were taught in.")]
KeepRecordsOpt = Annotated[str | None, typer.Option(
    help="Which optimization trials keep their full 1 kHz record: returned (each stage's "
         "returned trial; the default), all, or none. Every trial's summary and cost terms "
         "stay in its journal.")]


def _emit(result: dict[str, Any], as_json: bool, title: str) -> None:
    if as_json:
        sys.stdout.write(json.dumps(result, sort_keys=True) + "\n")
        return
    from rich.markup import escape

    table = Table(title=title)
    table.add_column("key")
    table.add_column("value")
    def text(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.4g}"
        if isinstance(v, (dict, list)):  # JSON, not Python reprs
            return json.dumps(v, sort_keys=True, default=str) if v else "none"
        return str(v)

    for k, v in result.items():  # values hold user paths: '[bold]' in one is not markup
        table.add_row(escape(k), escape(text(v)))
    out_console.print(table)




@sim_app.command("trial")
@guarded
def sim_trial(
    scenario: ScenarioOpt = "paper",
    layout_seed: Annotated[int, typer.Option(help="Which layout of the scenario to draw.")] = 0,
    taught_offset_mm: Annotated[tuple[float, float], typer.Option(
        help="Taught location minus true location, x and y [mm].")] = (0.0, 0.0),
    taught_offset_deg: Annotated[float, typer.Option(
        help="Taught psi minus true psi [deg].")] = 0.0,
    law: Annotated[str | None, typer.Option(
        help="Impedance law: shaped or franka (default: the scenario's [control] law).")] = None,
    video: Annotated[Path | None, typer.Option(help="Write an MP4 of the trial.")] = None,
    fps: Annotated[int, typer.Option(min=1, max=120, help="Video frame rate.")] = 30,
    as_json: JsonOpt = False,
) -> None:
    """Scripted minimum-jerk approach → insertion → push (ψ wiggle) toward the taught location."""
    from assemblylearn.sim.scenario import load_scenario
    from assemblylearn.sim.scripted import run_scripted_trial
    from assemblylearn.sim.simulator import Simulator

    if law is not None and law not in ("shaped", "franka"):
        fail(AssemblyLearnError(f"--law must be 'shaped' or 'franka', got {law!r}"))
    if layout_seed < 0:
        fail(f"--layout-seed must be >= 0, got {layout_seed}")
    offsets = {"--taught-offset-mm": taught_offset_mm, "--taught-offset-deg": (taught_offset_deg,)}
    for option, values in offsets.items():
        if not all(math.isfinite(v) for v in values):
            fail(f"{option} must be finite numbers, got {' '.join(str(v) for v in values)}")
    if video is not None:
        from assemblylearn.sim.video import check_rendering

        check_output(video, "--video", suffixes=VIDEO_SUFFIXES)
        check_rendering()
    sc = load_scenario(scenario)
    law = law or sc.control.law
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

        with err_console.status(f"rendering {video.name!r}"):
            summary["video_frames"] = render_records(sim, records, video, fps=fps)
        summary["video"] = str(video)
    summary["layout"] = {"x_m": layout.x_m, "y_m": layout.y_m,
                         "psi_deg": math.degrees(layout.psi_rad),
                         "tooth_phase_deg": math.degrees(layout.tooth_phase_rad)}
    summary["law"] = law
    _emit(summary, as_json, "sim trial")


@sim_app.command("scene")
@guarded
def sim_scene(
    out: Annotated[Path, typer.Option(help="Where to write the MJCF file.")],
    scenario: ScenarioOpt = "paper",
    layout_seed: Annotated[int, typer.Option(help="Which layout of the scenario to draw.")] = 0,
    as_json: JsonOpt = False,
) -> None:
    """Write the compiled cell (arm, hand, gear, gearbox; meshes inline) as one MJCF file
    that MuJoCo's own viewer opens: ``python -m mujoco.viewer --mjcf FILE``."""
    import os

    import mujoco

    from assemblylearn.sim.scenario import load_scenario
    from assemblylearn.sim.simulator import truth_scene_xml
    from assemblylearn.storage import temp_beside

    if layout_seed < 0:
        raise AssemblyLearnError(f"--layout-seed must be >= 0, got {layout_seed}")
    check_output(out, "--out", suffixes=(".xml", ".mjcf"), kind="mjcf")
    sc = load_scenario(scenario)
    layout = sc.sample_layout(layout_seed)
    xml = truth_scene_xml(sc.sim_config(), layout)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, tmp = temp_beside(out)
        with os.fdopen(fd, "w") as f:
            f.write(xml)
        model = mujoco.MjModel.from_xml_path(tmp)  # what a viewer will load
        os.replace(tmp, out)
    except OSError as exc:
        raise AssemblyLearnError(f"cannot write {out}: {exc.strerror or exc}") from exc
    _emit({"out": str(out), "scenario": sc.name, "layout_seed": layout_seed,
           "nbody": model.nbody, "ngeom": model.ngeom, "nmesh": model.nmesh,
           "layout": {"x_m": layout.x_m, "y_m": layout.y_m,
                      "psi_deg": math.degrees(layout.psi_rad),
                      "tooth_phase_deg": math.degrees(layout.tooth_phase_rad)}},
          as_json, "sim scene")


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
    from assemblylearn.sim.scenario import load_scenario

    sc = load_scenario(scenario)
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


SubjectOpt = Annotated[str, typer.Option(help="Subject ID the demonstration belongs to.")]
SubtaskOpt = Annotated[str, typer.Option(help="Subtask: approach, insert or push.")]
OutOpt = Annotated[Path, typer.Option(help="Subject file (HDF5) to add the demonstration to.")]
RateOpt = Annotated[float, typer.Option(help="Resample to this rate [Hz].")]


@demos_app.command("synth")
@guarded
def demos_synth(
    scenario: ScenarioOpt = "paper",
    subjects: Annotated[int, typer.Option(min=1, help="How many subjects.")] = 15,
    per_subtask: Annotated[int, typer.Option(min=2, help="Demonstrations per subtask.")] = 5,
    seed: Annotated[int, typer.Option(help="Seed of the run (layouts, styles, demos).")] = 0,
    out: Annotated[Path | None, typer.Option(
        help="Folder for subject-ID.h5 files, e.g. RUN/demos (RUN becomes the run directory); "
             "required.")] = None,
    workers: Annotated[int, typer.Option(min=1, help="Subjects simulated in parallel.")] = 1,
    as_json: JsonOpt = False,
) -> None:
    """Simulated kinesthetic teaching; resumable (finished subjects are kept and skipped)."""
    from rich.progress import Progress

    from assemblylearn.demos.synth import synthesize

    if out is None:
        fail("--out is required: the folder for the subject files, e.g. runs/mine/demos")
    assert out is not None
    check_out_dir(out, "--out")
    with Progress(console=err_console, transient=as_json) as progress:
        task = progress.add_task("subjects", total=subjects)
        res = synthesize(scenario, subjects=subjects, per_subtask=per_subtask, seed=seed,
                         out_dir=out, workers=workers,
                         progress=lambda r: progress.advance(task))
    if not as_json:
        res = {k: v for k, v in res.items() if k != "files"}
    _emit(res, as_json, "demos synth")


def _import(demo_fn: Any, src: Path, subject: str, out: Path, as_json: bool,
            scenario: str) -> None:
    from assemblylearn.demos.storage import append_demonstrations
    from assemblylearn.evaluation.rundir import RunDir
    from assemblylearn.sim.scenario import load_scenario

    check_subject(subject)
    check_output(out, "--out", inputs=[src], suffixes=(".h5", ".hdf5"),
                 kind="assemblylearn.Demonstrations")
    # into RUN/demos/: RUN becomes a run directory of the scenario (checked before the import)
    run_dir = RunDir(out.parent.parent) if out.parent.name == "demos" else None
    sc = load_scenario(scenario)
    if run_dir is not None and run_dir.info_path.exists():
        run_dir.check_scenario(sc)
    demo = demo_fn()
    if run_dir is not None:
        kept = run_dir.read_info() if run_dir.info_path.exists() else {"seed": 0}
        run_dir.write_info({**kept, "scenario": scenario, "search": sc.search.enabled},
                           identity=("scenario", "search"), scenario=sc)
    if demo.duration_s > LONG_DEMO_S:
        err_console.print(f"note: {src}: this {demo.subtask!r} demonstration lasts "
                          f"{demo.duration_s:.0f} s, far longer than a subtask's (~10 s): is it "
                          "one recording of one subtask?", markup=False, highlight=False)
    total = append_demonstrations(out, [demo])
    _emit({"out": str(out), "subject": demo.subject, "subtask": demo.subtask,
           "n_samples": demo.n_samples, "rate_hz": demo.rate_hz, "duration_s": demo.duration_s,
           "provenance": demo.provenance, "n_demonstrations": total}, as_json, "demos import")


@import_app.command("csv")
@guarded
def demos_import_csv(
    src: Annotated[Path, typer.Argument(help="CSV file: t,x,y,z,qw,qx,qy,qz or t,O_T_EE_0..15.")],
    subject: SubjectOpt, subtask: SubtaskOpt, out: OutOpt, rate_hz: RateOpt = 1000.0,
    scenario: ImportScenarioOpt = "paper", as_json: JsonOpt = False,
) -> None:
    """Import a CSV recording (see the README for its columns)."""
    from assemblylearn.demos.importers import import_csv

    _import(lambda: import_csv(src, subject=subject, subtask=subtask, rate_hz=rate_hz), src,
            subject, out, as_json, scenario)


@import_app.command("rosbag")
@guarded
def demos_import_rosbag(
    src: Annotated[Path, typer.Argument(help="ROS 1 .bag or ROS 2 bag folder / .db3 / .mcap.")],
    subject: SubjectOpt, subtask: SubtaskOpt, out: OutOpt,
    topic: Annotated[str, typer.Option(help="franka_msgs/FrankaState or PoseStamped topic.")]
    = "/franka_state_controller/franka_states",
    rate_hz: RateOpt = 1000.0, scenario: ImportScenarioOpt = "paper", as_json: JsonOpt = False,
) -> None:
    """Import one topic of a ROS 1 / ROS 2 bag."""
    from assemblylearn.demos.importers import import_rosbag

    _import(lambda: import_rosbag(src, topic=topic, subject=subject, subtask=subtask,
                                  rate_hz=rate_hz), src, subject, out, as_json, scenario)


@demos_app.command("record")
@guarded
def demos_record(
    robot_ip: Annotated[str, typer.Option(help="The arm's (or protocol simulator's) address.")],
    subject: SubjectOpt, subtask: SubtaskOpt, out: OutOpt,
    seconds: Annotated[float, typer.Option(min=0.1, max=600.0, help="Recording time [s].")],
    countdown: Annotated[int, typer.Option(min=0, max=30,
                                           help="Seconds to get ready before it records.")] = 3,
    scenario: Annotated[str, typer.Option(
        help="The scenario the cell's run directory is made for (with --out RUN/demos/...).")]
    = "paper",
    as_json: JsonOpt = False,
) -> None:
    """Kinesthetic teaching on the arm: it floats (gravity compensated, no stiffness), you
    guide it through the subtask, its TCP pose is recorded at 1 kHz into the subject file.
    With --out RUN/demos/subject-ID.h5, RUN becomes a run directory (run.json) that learn,
    optimize and execute take."""
    import time

    from rich.progress import Progress

    from assemblylearn.demos.record import SUBTASKS
    from assemblylearn.demos.storage import append_demonstrations
    from assemblylearn.robot.franka import FrankaBackend
    from assemblylearn.robot.teach import record_demonstration

    check_subject(subject)
    if subtask not in SUBTASKS:
        fail(f"--subtask must be one of {', '.join(SUBTASKS)}, got {subtask!r}")
    check_output(out, "--out", suffixes=(".h5", ".hdf5"), kind="assemblylearn.Demonstrations")
    if out.exists():  # refuse before the person teaches, not after
        from assemblylearn.demos.storage import read_demonstrations

        old = read_demonstrations(out)
        if old and old[0].subject != subject:
            fail(f"--out {out}: holds subject {old[0].subject}'s demonstrations, not {subject}'s")
        if any(d.subtask == subtask and d.rate_hz != 1000.0 for d in old):
            fail(f"--out {out}: its {subtask!r} demonstrations are not at 1000 Hz, the rate "
                  "a recording on the arm has")
    from assemblylearn.evaluation.rundir import RunDir
    from assemblylearn.sim.scenario import load_scenario

    sc = load_scenario(scenario)
    run_dir = RunDir(out.parent.parent) if out.parent.name == "demos" else None
    info = {"scenario": scenario, "seed": 0, "search": sc.search.enabled, "backend": "franka"}
    if run_dir is not None:  # refuse a run of another scenario before the person teaches
        kept = run_dir.read_info() if run_dir.info_path.exists() else {}
        run_dir.write_info({**info, **kept, "scenario": scenario, "search": sc.search.enabled},
                           identity=("scenario", "search"), scenario=sc)
    out.parent.mkdir(parents=True, exist_ok=True)
    robot = FrankaBackend(robot_ip)
    for k in range(countdown, 0, -1):
        err_console.print(f"recording {subtask} in {k} s: take the arm", markup=False)
        time.sleep(1.0)
    with Progress(console=err_console, transient=as_json) as bar:
        task = bar.add_task(f"recording {subtask}", total=seconds)
        demo = record_demonstration(robot, subject=subject, subtask=subtask, seconds=seconds,
                                    progress=lambda t: bar.update(task, completed=t))
    total = append_demonstrations(out, [demo])
    _emit({"out": str(out), "subject": subject, "subtask": subtask, "n_samples": demo.n_samples,
           "rate_hz": demo.rate_hz, "duration_s": demo.duration_s, "provenance": demo.provenance,
           "path_length_m": float(np.sum(np.linalg.norm(np.diff(demo.pos, axis=0), axis=1))),
           "n_demonstrations": total}, as_json, "demos record")


@demos_app.command("show")
@guarded
def demos_show(
    src: Annotated[Path, typer.Argument(help="A subject file (HDF5).")],
    plot: Annotated[Path | None, typer.Option(help="Write the Fig. 3-style plot (PNG).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Summarize a subject file; optionally plot all demonstrations per subtask and DoF."""
    from assemblylearn.demos.record import SUBTASKS
    from assemblylearn.demos.storage import read_demonstrations

    if plot is not None:
        check_output(plot, "--plot", inputs=[src], suffixes=FIGURE_SUFFIXES)
    demos = read_demonstrations(src)
    rates = sorted({d.rate_hz for d in demos})
    res: dict[str, Any] = {
        "file": str(src), "subject": demos[0].subject if demos else None,
        "n_demonstrations": len(demos),
        "per_subtask": {s: sum(d.subtask == s for d in demos) for s in SUBTASKS},
        "rate_hz": rates[0] if len(rates) == 1 else rates,
        "duration_s": {s: sorted({round(d.duration_s, 6) for d in demos if d.subtask == s})
                       for s in SUBTASKS},
        "provenance": sorted({d.provenance for d in demos}),
    }
    if plot is not None:
        from assemblylearn.demos.plot import plot_demonstrations

        res["plot"] = str(plot_demonstrations(demos, plot, title=f"subject {res['subject']}"))
    _emit(res, as_json, "demos show")


@sim_app.command("serve")
@guarded
def sim_serve(
    hostname: Annotated[str, typer.Option(help="Loopback address to serve on (127.x.y.z).")
                        ] = "127.0.0.1",
    scenario: Annotated[str | None, typer.Option(
        help="Scenario name or TOML path, for an FR3 (default: paper-fr3).")] = None,
    layout_seed: Annotated[int | None, typer.Option(
        help="Which layout of the scenario to draw; default: the nominal one.")] = None,
    truth: Annotated[Path | None, typer.Option(
        help="JSON file rewritten ten times a second with what an operator would see "
             "(seated, on axis, meshed, the gear's height above the seat).")] = None,
    run: Annotated[Path | None, typer.Option(
        help="A run directory: serve its scenario at a subject's execution layout.")] = None,
    subject: Annotated[str | None, typer.Option(help="Subject ID, e.g. 00 (with --run).")] = None,
    rep: Annotated[int | None, typer.Option(
        help="Which repetition's layout (with --run; default 0).")] = None,
) -> None:
    """Serve the simulated cell on libfranka's protocol (franky-sim's FR3 holding the gear,
    the gearbox in its world) for the real-robot path: robot check, demos record,
    optimize and execute with --backend franka --robot-ip HOSTNAME. Ctrl+C or SIGTERM
    stops it."""
    import ipaddress

    from assemblylearn.evaluation.rundir import RunDir, run_scenario
    from assemblylearn.sim.franky_cell import check_servable, serve
    from assemblylearn.sim.scenario import load_scenario

    try:
        loopback = ipaddress.ip_address(hostname).is_loopback
    except ValueError:
        loopback = False
    if not loopback:
        raise AssemblyLearnError(f"--hostname {hostname!r}: the protocol simulator serves on "
                                 "a loopback address only (127.x.y.z)")
    if layout_seed is not None and layout_seed < 0:
        raise AssemblyLearnError(f"--layout-seed must be >= 0, got {layout_seed}")
    if rep is not None and rep < 0:
        raise AssemblyLearnError(f"--rep must be >= 0, got {rep}")
    if (run is None) != (subject is None):
        raise AssemblyLearnError("--run and --subject go together: a subject's execution "
                                 "layout in that run")
    if run is None and rep is not None:
        raise AssemblyLearnError("--rep needs --run and --subject: it picks a repetition's "
                                 "layout of that run")
    if run is not None and subject is not None:
        for given, option in ((layout_seed, "--layout-seed"), (scenario, "--scenario")):
            if given is not None:
                raise AssemblyLearnError(f"{option} or --run/--subject, not both: the run "
                                         "says its scenario and where its subject works")
        rd = RunDir(run)
        sc = run_scenario(rd)
        check_subject(subject)
        if not (rd.skill(subject).exists() or rd.demos(subject).exists()):
            raise AssemblyLearnError(f"--subject {subject}: {run} has neither "
                                     f"{rd.skill(subject).name} nor demos/"
                                     f"{rd.demos(subject).name}")
        inputs = [rd.info_path, rd.skill(subject), rd.demos(subject)]
        layout = sc.execution_layout(int(rd.read_info()["seed"]), subject_number(subject), rep or 0)
    else:
        sc = load_scenario(scenario or "paper-fr3")
        inputs = []
        layout = sc.layout.nominal() if layout_seed is None else sc.sample_layout(layout_seed)
    check_servable(sc)
    if truth is not None:
        check_output(truth, "--truth", inputs=inputs, suffixes=(".json",))
        truth.parent.mkdir(parents=True, exist_ok=True)
    err_console.print(f"cell: {sc.name}, gearbox at x {layout.x_m * 1000:.1f} mm, "
                      f"y {layout.y_m * 1000:.1f} mm, ψ {math.degrees(layout.psi_rad):.2f}°")
    serve(sc, layout, hostname, truth_path=truth,
          ready=lambda msg: print(msg, flush=True))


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
    _emit(res, as_json, "bench demos")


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
    _emit(res, as_json, "bench franka")


@app.command("optimize")
@guarded
def optimize(
    run: Annotated[Path, typer.Argument(help="The run directory (with skill-ID.h5).")],
    subject: Annotated[str, typer.Option(help="Subject ID, e.g. 00.")],
    budgets: Annotated[str | None, typer.Option(
        help="Trials of stage 1, stage 2, pushing (default: the scenario's, 60,50,30).")] = None,
    keep_records: KeepRecordsOpt = None,
    optimizer: Annotated[str | None, typer.Option(
        help="bo, random, cma or tpe (default: the config's, bo).")] = None,
    optimizer_seed: Annotated[int | None, typer.Option(
        help="Seed of the optimizer's suggestions (default: the scenario's [optimization] "
             "seed, 0); the run's own seed (layouts, tooth phases) is run.json's.")] = None,
    config: Annotated[Path | None, typer.Option(
        help="TOML file with an [optimization] table (ranges, gains, engines, budgets); its "
             "keys replace the scenario's, and options given here replace both.")] = None,
    resume: Annotated[bool, typer.Option(help="Continue a killed optimization.")] = False,
    repair: Annotated[bool, typer.Option(
        help="With --resume: first cut a damaged or hand-edited trial journal after its last "
             "sound line (the rest kept beside it) and drop records that are missing or "
             "changed; the trials after the cut run again.")] = False,
    backend: Annotated[str, typer.Option(
        help="sim (the simulated cell) or franka (a real arm at --robot-ip: it moves back to "
             "each subtask's start between trials).")] = "sim",
    robot_ip: Annotated[str | None, typer.Option(help="The arm's address (--backend franka).")]
    = None,
    as_json: JsonOpt = False,
) -> None:
    """Optimize insertion (two stages) and pushing by trials on the simulated cell or an arm."""
    import dataclasses

    from rich.progress import BarColumn, Progress, TextColumn

    from assemblylearn.config import from_mapping, merged, read_toml_table
    from assemblylearn.evaluation.optimize_skill import optimize_subject, stage_figure
    from assemblylearn.evaluation.rundir import RunDir, run_scenario
    from assemblylearn.optimization.config import OptimizationConfig
    from assemblylearn.skill.nominal import load_nominal_skill
    from assemblylearn.skill.optimized import save_optimized_parameters

    if backend not in ("sim", "franka"):
        fail(f"--backend must be 'sim' or 'franka', got {backend!r}")
    if backend == "franka" and not robot_ip:
        fail("--backend franka needs --robot-ip")
    rd = RunDir(run)
    triple = None if budgets is None else _budget_triple(budgets)
    check_subject(subject)
    info = rd.read_info()
    sc = run_scenario(rd)
    # the scenario's [optimization] settings, then the config file's over them, then
    # the options given on the command line over both
    table = dict(sc.optimization)
    source = f"scenario {info['scenario']!r} [optimization]"
    if config is not None:
        table = merged(table, read_toml_table(config, "optimization"))
        source = f"{config} [optimization] over {source}"
    base = from_mapping(OptimizationConfig, table, source=source)
    try:
        cfg = dataclasses.replace(base, optimizer=cast(Any, optimizer or base.optimizer),
                                  seed=base.seed if optimizer_seed is None else optimizer_seed)
        if triple is not None:
            cfg = cfg.with_budgets(*triple)
        if keep_records is not None:
            cfg = dataclasses.replace(cfg, keep_records=keep_records)
    except ValueError as exc:
        raise AssemblyLearnError(f"--budgets/--optimizer/--optimizer-seed: {exc}") from exc
    b1, b2, b3 = cfg.budgets
    optimizer, seed = cfg.optimizer, cfg.seed
    if repair:
        if not resume:
            raise AssemblyLearnError("--repair goes with --resume")
        from assemblylearn.optimization.store import HEADER_FILE, TrialStore

        for store_dir in sorted(rd.optimization(subject).glob(f"*/{HEADER_FILE}")):
            for line in TrialStore.repair(store_dir.parent):
                err_console.print(f"repaired: {line}", markup=False, highlight=False)
    nominal = load_nominal_skill(rd.skill(subject))
    missing = [s for s in ("approach", "insert", "push") if s not in nominal.subtasks]
    if missing:
        raise AssemblyLearnError(f"{rd.skill(subject)}: the skill lacks subtask(s) {missing}")
    total = b1 + b2 + b3
    trial_cell = None
    if backend == "franka":  # before the progress bar, which would redraw over the prompt
        from assemblylearn.evaluation.cell import FrankaTrialCell, franka_backend

        robot = franka_backend(str(robot_ip), sc)
        _ask_operator("place the parts for autonomous work, keep clear of the arm, "
                      "then press Enter")
        trial_cell = FrankaTrialCell(robot)
    with Progress(TextColumn("{task.description}"), BarColumn(),
                  TextColumn("{task.completed}/{task.total}  best J {task.fields[best]}"),
                  console=err_console, transient=as_json) as bar:
        task = bar.add_task(f"subject {subject}", total=total, best="–")
        offsets = {"stage1": 0, "stage2": b1, "push": b1 + b2,
                   "confirm": b1 + b2 + cfg.push.confirm_plan()[0]}

        def progress(stage: str, p: Any) -> None:
            bar.update(task, completed=offsets[stage] + p.n_done,
                       description=f"subject {subject} {stage}", best=f"{p.best.value:.3f}")

        res = optimize_subject(sc, nominal, seed=int(info["seed"]), subject=subject_number(subject),
                               cfg=cfg, directory=rd.optimization(subject), resume=resume,
                               progress=progress, cell=trial_cell)
    save_optimized_parameters(rd.skill(subject), res.parameters,
                              {"optimizer": optimizer, "seed": seed, "budget": [b1, b2, b3],
                               "best": {k: v.best_value for k, v in res.stages.items()},
                               "skipped": res.skipped})
    fig = stage_figure(res, rd.optimization(subject) / "costs.png",
                       title=f"subject {subject}, {optimizer}")
    for stage, kept in res.superseded.items():
        err_console.print(f"note: {stage} started again from the new result of the stage "
                          f"before it; its earlier trials are kept in {kept}", markup=False)
    out = {"subject": subject, "optimizer": optimizer, "seed": seed, "trials": res.trials,
           "best": {k: v.best_value for k, v in res.stages.items()},
           "best_params": {k: v.best_params for k, v in res.stages.items()},
           "skipped": res.skipped, "figure": str(fig), "superseded": res.superseded,
           "nominal_moved_into_box": res.nominal_moved_into_box,
           "resumed_trials": sum(v.n_resumed for v in res.stages.values())}
    if as_json:
        _emit(out, as_json, "optimize")
        return
    stages = Table(title=f"subject {subject}: {res.trials} trials, {optimizer} (seed {seed})")
    for col in ("stage", "trials", "seen to fail", "returned trial", "its J"):
        stages.add_column(col, justify="left" if col == "stage" else "right")
    for name, st in res.stages.items():
        stages.add_row(name, str(len(st.values)), str(sum(st.penalized)),
                      "—" if st.best_index is None else str(st.best_index),
                      "—" if st.best_value is None else f"{st.best_value:.3f}")
    out_console.print(stages)
    for name, why in res.skipped.items():
        out_console.print(f"{name} skipped: {why}", markup=False, highlight=False)
    out_console.print(f"optimized skill saved in {rd.skill(subject)}; costs per trial: {fig}",
                      markup=False, highlight=False)


def _keep_records(value: str | None) -> str | None:
    if value is not None and value not in ("all", "returned", "none"):
        raise AssemblyLearnError(f"--keep-records must be all, returned or none, got {value!r}")
    return value


def _campaign_table(res: Any, out: Path) -> None:
    """The campaign's result for people: rates with Wilson intervals beside the paper's,
    the worst subject, the subjects made worse, where the report is."""
    from assemblylearn.provenance import describe

    def pct(rate: float, ci: list[float] | None) -> str:
        return f"{100 * rate:.1f} %" + ("" if not ci else f"  ({100 * ci[0]:.0f}–{100 * ci[1]:.0f} %)")

    table = Table(title=f"{res.scenario}: {res.subjects} subjects × {res.reps} repetitions, "
                        f"seed {res.seed}, budgets {'+'.join(map(str, res.budgets))}")
    table.add_column("method")
    table.add_column("success (95 % Wilson)", justify="right")
    table.add_column("paper (real robot)", justify="right")
    table.add_row("HMM", pct(res.hmm_success_rate, res.hmm_success_ci),
                  f"{100 * res.paper_hmm_success_rate:.0f} %")
    searched = res.hmm_search_success_rate is not None
    if searched:
        table.add_row("HMM+search", pct(res.hmm_search_success_rate, res.hmm_search_success_ci), "—")
    table.add_row("HMM+search+BO" if searched else "HMM+BO",
                  pct(res.hmm_bo_success_rate, res.hmm_bo_success_ci),
                  f"{100 * res.paper_hmm_bo_success_rate:.0f} %")
    out_console.print(table)
    worst = res.worst_subject
    lines = [f"worst subject: {worst.subject}, {worst.hmm_bo_successes}/{res.reps} after "
             f"optimization ({worst.hmm_successes}/{res.reps} before)",
             f"made worse by the optimization: {', '.join(res.worse_than_nominal) or 'none'}",
             f"wall time {res.wall_time_s:.0f} s; report: {out / res.report}",
             f"made by: {describe(res.provenance)}"]
    for line in lines:
        out_console.print(line, markup=False, highlight=False)


def _optimizer_list(text: str | None) -> tuple[str, ...]:
    if text is None:
        return ()
    from assemblylearn.optimization.config import OPTIMIZERS

    names = tuple(n.strip() for n in text.split(",") if n.strip())
    bad = [n for n in names if n not in OPTIMIZERS]
    if bad or not names:
        raise AssemblyLearnError(f"--optimizers: expected a comma-separated list of bo, random, "
                                 f"cma, tpe, got {text!r}")
    return names


def _int_triple(text: str) -> tuple[int, int, int] | None:
    """Three comma-separated integers (trial budgets), or None."""
    try:
        values = [int(p) for p in text.split(",")]
    except ValueError:
        return None
    return (values[0], values[1], values[2]) if len(values) == 3 else None


def _budget_triple(text: str) -> tuple[int, int, int]:
    triple = _int_triple(text)
    if triple is None or min(triple) < 1:
        raise AssemblyLearnError(f"--budgets: expected three positive trial counts like "
                                 f"40,35,25 (stage 1, stage 2, pushing), got {text!r}")
    return triple


@app.command("reproduce")
@guarded
def reproduce(
    scenario: ScenarioOpt = "paper",
    subjects: Annotated[int | None, typer.Option(
        min=1, help="Subjects (default 15; --quick: 3).")] = None,
    reps: Annotated[int | None, typer.Option(
        min=1, help="Repetitions per method (default 10; --quick: 3).")] = None,
    out: Annotated[Path | None, typer.Option(
        help="The run directory (default runs/SCENARIO, with --quick runs/SCENARIO-quick).")]
    = None,
    quick: Annotated[bool, typer.Option(
        help="3 subjects, 3 repetitions, 3 demonstrations, budgets 16,8,6.")] = False,
    executor: Annotated[str, typer.Option(help="local (a process per core) or ray.")] = "local",
    ray_address: Annotated[str | None, typer.Option(help="Ray cluster address (ray executor).")]
    = None,
    workers: Annotated[int, typer.Option(min=1, help="Parallel subjects.")] = 2,
    seed: Annotated[int, typer.Option(
        help="Seed of the run: subjects' layouts, styles and demonstrations, placement "
             "errors, jitter and tooth phases (as demos synth --seed).")] = 0,
    optimizer: Annotated[str, typer.Option(help="bo, random, cma or tpe.")] = "bo",
    optimizers: Annotated[str | None, typer.Option(
        help="Comma-separated optimizers (e.g. bo,random,cma,tpe) whose success versus "
             "trials spent is measured; the baselines run their own optimizations.")] = None,
    budgets: Annotated[str | None, typer.Option(
        help="Trials of stage 1, stage 2 and pushing, e.g. 40,35,25 (default: the scenario's, "
             "60,50,30; --quick: 16,8,6).")] = None,
    keep_records: KeepRecordsOpt = None,
    videos: Annotated[bool | None, typer.Option(
        "--videos/--no-videos",
        help="Render one repetition per method of the worst subject into the report "
             "(default: on, off with --quick).")] = None,
    rerun_changed: Annotated[bool, typer.Option(
        help="If --out was made under other values of the scenario, move its results into "
             "--out/superseded-N/ and run again (without it: refused).")] = False,
    as_json: JsonOpt = False,
) -> None:
    """The paper's experiment: per subject teach, learn, execute (HMM), optimize, execute
    (HMM+BO); resumable; a report with success rates and Wilson intervals."""
    from rich.progress import Progress

    from assemblylearn.evaluation.campaign import CampaignConfig, CampaignInterrupted, run_campaign
    from assemblylearn.evaluation.rundir import RunDir
    from assemblylearn.sim.scenario import load_scenario

    if executor not in ("local", "ray"):
        raise AssemblyLearnError(f"--executor must be 'local' or 'ray', got {executor!r}")
    extra: dict[str, Any] = {"scenario": scenario, "seed": seed, "optimizer": optimizer,
                             "optimizers": _optimizer_list(optimizers),
                             "keep_records": _keep_records(keep_records),
                             "videos": not quick if videos is None else videos}
    if budgets is not None:
        extra["budgets"] = _budget_triple(budgets)
    if subjects is not None:
        extra["subjects"] = subjects
    if reps is not None:
        extra["reps"] = reps
    try:
        cfg = CampaignConfig.quick(**extra) if quick else CampaignConfig(**extra)
    except ValueError as exc:  # the campaign config's own checks
        fail(exc)
    if cfg.videos:  # before hours of work, not after
        from assemblylearn.sim.video import check_rendering

        check_rendering()
    if out is None:
        out = Path("runs") / (Path(scenario).stem + ("-quick" if quick else ""))
    check_out_dir(out, "--out")
    rd = RunDir(out)
    if rd.info_path.exists() and not rerun_changed:  # before the progress bar draws
        rd.check_scenario(load_scenario(scenario))
    try:
        with Progress(console=err_console, transient=as_json) as bar:
            task = bar.add_task("subjects", total=cfg.subjects)
            res = run_campaign(cfg, out, workers=workers, executor=executor,
                               ray_address=ray_address, progress=lambda r: bar.advance(task),
                               rerun_changed=rerun_changed)
    except CampaignInterrupted as stop:
        where = f"; the report of those is {stop.report}" if stop.report else ""
        sys.stderr.write(f"interrupted: {stop.finished} of {stop.subjects} subjects finished"
                         f"{where}; run the same command again to go on from there\n")
        raise typer.Exit(code=130) from None
    if as_json:
        _emit(res.to_json(), as_json, "reproduce")
    else:
        _campaign_table(res, out)


@app.command("execute")
@guarded
def execute(
    run: Annotated[Path, typer.Argument(help="The run directory (made by demos synth).")],
    subject: Annotated[str, typer.Option(help="Subject ID, e.g. 00.")],
    skill: Annotated[str, typer.Option(help="nominal or optimized.")] = "nominal",
    reps: Annotated[int, typer.Option(min=1, help="Repetitions.")] = 10,
    backend: Annotated[str, typer.Option(
        help="sim (the simulated cell) or franka (a real arm at --robot-ip, with its "
             "operator re-placing the parts and judging each repetition).")] = "sim",
    robot_ip: Annotated[str | None, typer.Option(help="The arm's address (--backend franka).")]
    = None,
    search: Annotated[bool | None, typer.Option(
        "--search/--no-search",
        help="Insert with the search by touch (default: as the run's scenario says).")] = None,
    video: Annotated[Path | None, typer.Option(
        help="Write an MP4 (or GIF) of one repetition as it ran, the search by touch included "
             "(--backend sim).")] = None,
    video_rep: Annotated[int | None, typer.Option(
        min=0, help="Which repetition --video shows (default: the first that failed, else 0).")]
    = None,
    as_json: JsonOpt = False,
) -> None:
    """Execute a subject's skill for repetitions at the execution layouts (parts re-placed)."""
    import json as _json
    import os
    import shutil
    import tempfile

    from assemblylearn.evaluation.execute import execute_skill
    from assemblylearn.evaluation.rundir import RunDir, run_scenario
    from assemblylearn.skill.nominal import load_nominal_skill
    from assemblylearn.skill.skill import Skill
    from assemblylearn.storage import DIR_MODE

    if skill not in ("nominal", "optimized"):
        fail(AssemblyLearnError(f"--skill must be 'nominal' or 'optimized', got {skill!r}"))
    if backend not in ("sim", "franka"):
        fail(f"--backend must be 'sim' or 'franka', got {backend!r}")
    if backend == "franka" and not robot_ip:
        fail("--backend franka needs --robot-ip")
    if video is not None:
        from assemblylearn.sim.video import check_rendering

        if backend != "sim":
            fail("--video replays the simulator's state: it needs --backend sim")
        if video_rep is not None and video_rep >= reps:
            fail(f"--video-rep {video_rep}: only repetitions 0 to {reps - 1} run (--reps {reps})")
        check_output(video, "--video", suffixes=VIDEO_SUFFIXES)
        check_rendering()
    rd = RunDir(run)
    info = rd.read_info()
    sc = run_scenario(rd)
    check_subject(subject)
    nominal = load_nominal_skill(rd.skill(subject))
    searching = sc.search.enabled if search is None else search
    how = dataclasses.replace(sc.search, enabled=True) if searching else None
    if skill == "optimized":
        from assemblylearn.skill.optimized import load_optimized_parameters

        the_skill = Skill(nominal=nominal,
                          parameters=load_optimized_parameters(rd.skill(subject)), search=how)
    else:
        the_skill = Skill(nominal=nominal, search=how)
    # the records go to a new folder that replaces the previous execution's only when
    # complete, so that no record of an earlier --reps is left beside the new ones;
    # the summary is RUN/execution/ID/SKILL/summary.json (the campaign's own summaries,
    # RUN/execution/ID/SKILL.json, are not touched)
    out = rd.execution(subject) / skill
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{skill}.", dir=out.parent))
    try:
        cell = None
        if backend == "franka":
            from assemblylearn.evaluation.cell import FrankaCell, franka_backend

            cell = FrankaCell(franka_backend(str(robot_ip), sc), ask=_ask_operator)
            ex = execute_skill(sc, the_skill, seed=int(info["seed"]), subject=subject_number(subject),
                               reps=reps, out_dir=staging, cell=cell)
        else:
            with err_console.status(f"executing {skill} skill of subject {subject}"):
                ex = execute_skill(sc, the_skill, seed=int(info["seed"]),
                                   subject=subject_number(subject), reps=reps, out_dir=staging)
        res = {**ex.to_json(), "subject": subject, "skill": skill, "out": str(out),
               "backend": backend, "search": searching}
        (staging / "summary.json").write_text(_json.dumps(res, indent=2, sort_keys=True))
        os.chmod(staging, DIR_MODE)  # mkdtemp makes it 0700
        if out.exists():
            old = out.with_name(f".{skill}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(out, old)
            os.replace(staging, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, out)
    except BaseException:
        # an execution stopped half-way (a reflex on the arm, Ctrl-C) keeps what it recorded
        if staging.exists() and any(staging.iterdir()):
            k = 1
            while out.with_name(f"{skill}.partial-{k}").exists():
                k += 1
            os.replace(staging, out.with_name(f"{skill}.partial-{k}"))
            err_console.print(f"note: the repetitions recorded so far are kept in "
                              f"{out.with_name(f'{skill}.partial-{k}')}", markup=False)
        raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    if video is not None:
        from assemblylearn.evaluation.execute import render_repetition

        failed = [r.rep for r in ex.repetitions if not r.success]
        rep = video_rep if video_rep is not None else (failed[0] if failed else 0)
        with err_console.status(f"rendering repetition {rep} into {video.name!r}"):
            res["video"] = {"path": str(video), "rep": rep,
                            "frames": render_repetition(sc, out, seed=int(info["seed"]),
                                                        subject=subject_number(subject), rep=rep,
                                                        path=video)}
    if not as_json:
        res = {k: v for k, v in res.items() if k != "repetitions"}
    _emit(res, as_json, f"execute {skill}")


@robot_app.command("check")
@guarded
def robot_check_cmd(
    robot_ip: Annotated[str, typer.Option(help="The arm's (or protocol simulator's) address.")],
    hold_s: Annotated[float, typer.Option(min=0.1, max=60.0, help="Impedance hold [s].")] = 2.0,
    descent_mm: Annotated[float, typer.Option(
        min=0.0, max=100.0,
        help="Then descend this far in free space at the search's descent speed and come "
             "back up, to read the press the arm's tracking lag shows there (the search's "
             "contact threshold must stand clear of it); 0: no motion. [mm]")] = 0.0,
    scenario: Annotated[str | None, typer.Option(
        help="Set the arm up for this scenario's gear first (payload, end effector at its "
             "bottom face, impedance defaults, search speed), as optimize and execute do.")
    ] = None,
    timeout: Annotated[float, typer.Option(
        min=0.5, max=600.0, help="How long connecting may take before the arm is taken as "
                                 "unreachable [s].")] = 10.0,
    as_json: JsonOpt = False,
) -> None:
    """Connect, read the state, print the TCP pose, hold it in gravity-compensated
    Cartesian impedance for a while; the control rate, tracking error and any reflex."""
    from assemblylearn.robot.franka import robot_check
    from assemblylearn.skill.search import SearchConfig

    speed = SearchConfig().descent_speed_m_s
    backend = None
    if scenario is not None:
        from assemblylearn.evaluation.cell import franka_backend
        from assemblylearn.sim.scenario import load_scenario

        sc = load_scenario(scenario)
        speed = sc.search.descent_speed_m_s
    with err_console.status(f"checking the robot at {robot_ip!r}"):
        if scenario is not None:
            backend = franka_backend(robot_ip, sc, connect_timeout_s=timeout)
        res = robot_check(robot_ip, hold_s=hold_s, descent_m=descent_mm / 1000,
                          descent_speed_m_s=speed, backend=backend, connect_timeout_s=timeout)
    _emit(res, as_json, "robot check")


def _ask_operator(question: str) -> str:
    """A question to the person at the cell on stderr (stdout stays the JSON), the answer
    from stdin."""
    sys.stderr.write(f"{question} ")
    sys.stderr.flush()
    answer = sys.stdin.readline()
    if not answer:
        raise AssemblyLearnError("the operator's answer is needed, but standard input is closed")
    return answer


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
    _emit(res, as_json, "bench bo")


def _register_learning() -> None:
    from assemblylearn.cli.learn_cmd import register as register_learn

    register_learn(app, bench_app)


_register_learning()


def main() -> None:
    app()


if __name__ == "__main__":
    main()
