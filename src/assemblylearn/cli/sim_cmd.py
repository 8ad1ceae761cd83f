"""``assemblylearn sim``: one scripted trial in the simulated cell (``trial``), the cell
as an MJCF file (``scene``), and the cell served on libfranka's protocol (``serve``)."""

from __future__ import annotations

import ipaddress
import math
import os
from pathlib import Path
from typing import Annotated

import typer

from assemblylearn.cli.common import (
    VIDEO_SUFFIXES,
    JsonOpt,
    LawName,
    ScenarioOpt,
    check_output,
    check_subject,
    emit,
    err_console,
    fail,
    guarded,
)
from assemblylearn.demos.record import subject_number
from assemblylearn.errors import AssemblyLearnError
from assemblylearn.scenario.loader import load_scenario

sim_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help="Run the simulated cell.")


@sim_app.command("trial")
@guarded
def sim_trial(
    scenario: ScenarioOpt = "paper",
    layout_seed: Annotated[int, typer.Option(help="Which layout of the scenario to draw.")] = 0,
    taught_offset_mm: Annotated[tuple[float, float], typer.Option(
        help="Taught location minus true location, x and y [mm].")] = (0.0, 0.0),
    taught_offset_deg: Annotated[float, typer.Option(
        help="Taught psi minus true psi [deg].")] = 0.0,
    law: Annotated[LawName | None, typer.Option(
        help="Impedance law (default: the scenario's [control] law).")] = None,
    video: Annotated[Path | None, typer.Option(help="Write an MP4 of the trial.")] = None,
    fps: Annotated[int, typer.Option(min=1, max=120, help="Video frame rate.")] = 30,
    as_json: JsonOpt = False,
) -> None:
    """Scripted minimum-jerk approach → insertion → push (ψ wiggle) toward the taught location."""
    from assemblylearn.sim.scripted import run_scripted_trial
    from assemblylearn.sim.simulator import Simulator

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
    law_name = str(law or sc.control.law)
    layout = sc.sample_layout(layout_seed)
    with err_console.status("building the scene"):
        sim = Simulator(sc.sim_config(), layout)
    with err_console.status("simulating approach → insertion → push"):
        summary, records = run_scripted_trial(
            sim, sc.trial, taught_dx_m=taught_offset_mm[0] / 1000,
            taught_dy_m=taught_offset_mm[1] / 1000,
            taught_dpsi_rad=math.radians(taught_offset_deg), law=law_name)
    if video is not None:
        from assemblylearn.sim.video import render_records

        with err_console.status(f"rendering {video.name!r}"):
            summary["video_frames"] = render_records(sim, records, video, fps=fps)
        summary["video"] = str(video)
    summary["layout"] = {"x_m": layout.x_m, "y_m": layout.y_m,
                         "psi_deg": math.degrees(layout.psi_rad),
                         "tooth_phase_deg": math.degrees(layout.tooth_phase_rad)}
    summary["law"] = law_name
    emit(summary, as_json, "sim trial")


@sim_app.command("scene")
@guarded
def sim_scene(
    out: Annotated[Path, typer.Option(help="Where to write the MJCF file.")],
    scenario: ScenarioOpt = "paper",
    layout_seed: Annotated[int, typer.Option(help="Which layout of the scenario to draw.")] = 0,
    as_json: JsonOpt = False,
) -> None:
    """Write the compiled cell (arm, hand, gear, gearbox, or a task's parts; meshes inline) as one MJCF file
    that MuJoCo's own viewer opens: ``python -m mujoco.viewer --mjcf FILE``."""
    import mujoco

    from assemblylearn.sim.models import cell_scene_xml
    from assemblylearn.storage import temp_beside

    if layout_seed < 0:
        raise AssemblyLearnError(f"--layout-seed must be >= 0, got {layout_seed}")
    check_output(out, "--out", suffixes=(".xml", ".mjcf"), kind="mjcf")
    sc = load_scenario(scenario)
    layout = sc.sample_layout(layout_seed)
    xml = cell_scene_xml(sc.sim_config(), layout)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, tmp = temp_beside(out)
        with os.fdopen(fd, "w") as f:
            f.write(xml)
        model = mujoco.MjModel.from_xml_path(tmp)  # what a viewer will load
        os.replace(tmp, out)
    except OSError as exc:
        raise AssemblyLearnError(f"cannot write {out}: {exc.strerror or exc}") from exc
    emit({"out": str(out), "scenario": sc.name, "layout_seed": layout_seed,
           "nbody": model.nbody, "ngeom": model.ngeom, "nmesh": model.nmesh,
           "layout": {"x_m": layout.x_m, "y_m": layout.y_m,
                      "psi_deg": math.degrees(layout.psi_rad),
                      "tooth_phase_deg": math.degrees(layout.tooth_phase_rad)}},
          as_json, "sim scene")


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
    replace: Annotated[Path | None, typer.Option(
        help="A file the operator writes ({\"tooth_phase_rad\": x}) to re-place the parts: "
             "the fixed part back on its placement, the partner turned to x.")] = None,
    for_optimization: Annotated[bool, typer.Option(
        "--for-optimization",
        help="With --run/--subject: the layout the subject's optimization runs at (the "
             "twin's, for optimize --prior-from), not a repetition's.")] = False,
) -> None:
    """Serve the simulated cell on libfranka's protocol (franky-sim's FR3 holding the gear,
    the gearbox in its world) for the real-robot path: robot check, demos record,
    optimize and execute with --backend franka --robot-ip HOSTNAME. Ctrl+C or SIGTERM
    stops it."""
    from assemblylearn.evaluation.optimize_skill import optimization_layout
    from assemblylearn.evaluation.rundir import RunDir, run_scenario
    from assemblylearn.sim.franky_cell import check_servable, serve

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
    if replace is not None and (replace.is_dir() or replace.suffix != ".json"):
        raise AssemblyLearnError(f"--replace {replace}: expected a JSON file's path (it is "
                                 "read and taken away each time the parts are re-placed)")
    if for_optimization and (run is None or rep is not None):
        raise AssemblyLearnError("--for-optimization needs --run and --subject, and no "
                                 "--rep: it serves the subject's optimization layout")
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
        run_seed, number = int(rd.read_info()["seed"]), subject_number(subject)
        layout = (optimization_layout(sc, run_seed, number) if for_optimization
                  else sc.execution_layout(run_seed, number, rep or 0))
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
    serve(sc, layout, hostname, truth_path=truth, replace_path=replace,
          ready=lambda msg: print(msg, flush=True))
