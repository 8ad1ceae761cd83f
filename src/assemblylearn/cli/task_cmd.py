"""``assemblylearn task``: a task of the user's parts (meshes) checked and measured
(``check``), and the packaged peg tasks written out as files to start from (``make``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from assemblylearn.cli.common import JsonOpt, check_out_dir, emit, err_console, guarded
from assemblylearn.errors import AssemblyLearnError
from assemblylearn.provenance import provenance
from assemblylearn.scenario.loader import load_scenario

task_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                       help="Tasks defined by the parts' meshes.")


@task_app.command("check")
@guarded
def task_check(
    task: Annotated[str, typer.Argument(help="A task file (TOML with [parts] and [insertion]) "
                                             "or a packaged task's name (round-peg, keyed-peg).")],
    out: Annotated[Path | None, typer.Option(
        help="Write the check cell (scene.xml, for python -m mujoco.viewer) and the "
             "measurements (check.json) into this folder.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Check a task's meshes (closed, in metres, the axis through the hole, the held part
    narrower than it), make their collision geometry, then measure by descents in MuJoCo
    what the pipeline needs: the depth reached, the clearance and interpenetration, the
    capture radius, where a descent off the hole stops and how far off it the part stays
    on that surface. Exits 1 if a measurement fails."""
    import mujoco

    from assemblylearn.optimization.journal import write_atomic
    from assemblylearn.sim.task_check import check_task

    if out is not None:
        check_out_dir(out, "--out")
        for name in ("scene.xml", "check.json"):
            if (out / name).exists() and not _ours(out / name):
                raise AssemblyLearnError(f"--out {out}: {name} there was not written by "
                                         f"task check; choose another folder")
    sc = load_scenario(task)
    count = [0]
    with err_console.status("making the collision geometry") as status:
        def tick() -> None:
            count[0] += 1
            status.update(f"descents in the check cell: {count[0]}")

        result, cell = check_task(sc, progress=tick)
    summary: dict[str, Any] = result.to_json()
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        write_atomic(out / "scene.xml", cell.xml.encode())
        mujoco.MjModel.from_xml_path(str(out / "scene.xml"))  # what a viewer will load
        write_atomic(out / "check.json", (json.dumps(
            {"check": summary, "made_by": provenance(sc)}, indent=1, sort_keys=True) + "\n").encode())
        summary["out"] = str(out)
    if as_json:
        emit(summary, True, "task check")
    else:
        for p in result.parts:
            err_console.print(f"{p.name} {p.file}: {p.kind}, {p.method}, {p.pieces} piece(s), "
                              f"worst error {p.worst_error_mm:.4f} mm, "
                              f"{p.near_axis_error_mm:.4f} mm near the axis")
        emit({k: v for k, v in summary.items() if k not in ("parts", "descents")}, False,
             f"task check: {sc.name}")
    if not result.passed:
        raise typer.Exit(code=1)


def _ours(path: Path) -> bool:
    """Whether ``path`` is a file an earlier ``task check`` wrote."""
    try:
        head = path.read_text()[:200]
    except (OSError, UnicodeDecodeError):
        return False
    return '<mujoco model="task-check">' in head or '"check"' in head


@task_app.command("make")
@guarded
def task_make(
    name: Annotated[str, typer.Argument(
        help="A packaged peg task (round-peg, keyed-peg), or the gearbox exported from its "
             "primitives: gearbox-meshes (the gear's teeth a solid ring, no partner) or "
             "gearbox-meshes-teeth (pin teeth, the shaft on its bearing, the installed gear "
             "as the partner on its hinge).")],
    out: Annotated[Path, typer.Option(help="Folder to write NAME.toml and meshes/ into.")],
    as_json: JsonOpt = False,
) -> None:
    """Write a packaged task as files (its task file and its meshes, in millimetres, as CAD
    exports them): a start for a task of your own parts."""
    from assemblylearn.sim import partgen

    gearboxes = {"gearbox-meshes": False, "gearbox-meshes-teeth": True}
    names = [t.name for t in partgen.PEG_TASKS] + list(gearboxes)
    if name not in names:
        raise AssemblyLearnError(f"unknown task {name!r}; expected one of {names}")
    check_out_dir(out, "--out")
    files = ([f"{name}.toml"] + [f"meshes/gearbox-{p}.obj" for p in ("held", "fixed", "partner")]
             if name in gearboxes else
             [f"{name}.toml", f"meshes/{name}-held.obj", f"meshes/{name}-fixed.obj"])
    for f in (out / rel for rel in files):
        if f.exists():
            raise AssemblyLearnError(f"--out {out}: {f} exists; this command never writes "
                                     f"over a file: choose another folder")
    if name in gearboxes:
        path = partgen.write_gearbox_task(load_scenario("paper").scene, out,
                                          teeth=gearboxes[name])
    else:
        path = partgen.write_task(partgen.peg_task(name), out)
    emit({"task": str(path), "meshes": str(out / "meshes")}, as_json, "task make")
