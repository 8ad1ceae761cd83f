"""``assemblylearn demos``: synthesize demonstrations in the simulated cell, import
recordings (CSV, ROS bags), record them on the arm by kinesthetic teaching, show a subject
file."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.progress import Progress

from assemblylearn.cli.common import (
    FIGURE_SUFFIXES,
    JsonOpt,
    ScenarioOpt,
    check_out_dir,
    check_output,
    check_subject,
    emit,
    err_console,
    fail,
    guarded,
)
from assemblylearn.demos.plot import plot_demonstrations
from assemblylearn.demos.record import SUBTASKS
from assemblylearn.scenario.loader import load_scenario

demos_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                        help="Demonstrations: synthesize, import, show.")
import_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                         help="Import recordings as demonstrations.")
demos_app.add_typer(import_app, name="import")

# a demonstration of one subtask longer than this is most likely a whole session [s]
LONG_DEMO_S = 60.0
ImportScenarioOpt = Annotated[str, typer.Option(
    help="With --out RUN/demos/subject-ID.h5: the scenario RUN's run.json records (a name or "
         "a TOML path); the cell the demonstrations were taught in.")]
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
    from assemblylearn.evaluation.synth import synthesize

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
    emit(res, as_json, "demos synth")


def _import(demo_fn: Any, src: Path, subject: str, out: Path, as_json: bool,
            scenario: str) -> None:
    from assemblylearn.demos.storage import append_demonstrations
    from assemblylearn.evaluation.rundir import RunDir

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
    emit({"out": str(out), "subject": demo.subject, "subtask": demo.subtask,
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
    from assemblylearn.demos.storage import append_demonstrations
    from assemblylearn.franka.backend import FrankaBackend
    from assemblylearn.franka.teach import record_demonstration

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
    emit({"out": str(out), "subject": subject, "subtask": subtask, "n_samples": demo.n_samples,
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
        res["plot"] = str(plot_demonstrations(demos, plot, title=f"subject {res['subject']}"))
    emit(res, as_json, "demos show")
