"""``assemblylearn robot check``: connect to a real Franka arm (or the protocol simulator)
and see that it holds a pose in impedance."""

from __future__ import annotations

from typing import Annotated

import typer

from assemblylearn.cli.common import JsonOpt, emit, err_console, guarded
from assemblylearn.scenario.loader import load_scenario
from assemblylearn.scenario.search import SearchConfig

robot_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                        help="A real Franka arm (or a protocol simulator) through pylibfranka.")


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
    from assemblylearn.franka.backend import robot_check

    speed = SearchConfig().descent_speed_m_s
    backend = None
    if scenario is not None:
        from assemblylearn.franka.cells import franka_backend

        sc = load_scenario(scenario)
        speed = sc.search.descent_speed_m_s
    with err_console.status(f"checking the robot at {robot_ip!r}"):
        if scenario is not None:
            backend = franka_backend(robot_ip, sc, connect_timeout_s=timeout)
        res = robot_check(robot_ip, hold_s=hold_s, descent_m=descent_mm / 1000,
                          descent_speed_m_s=speed, backend=backend, connect_timeout_s=timeout)
    emit(res, as_json, "robot check")
