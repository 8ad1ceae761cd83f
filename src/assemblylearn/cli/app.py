"""``assemblylearn``: the command line (docs/design.md's contract; scripts depend on it).

Every command takes ``--json`` and then prints exactly one JSON object on stdout;
progress and messages go to stderr. User errors exit with status 2 and one line that
names the file, field or value at fault.

The commands live in one module per group (``run_cmd``: optimize, reproduce, execute;
``learn_cmd``; ``sim_cmd``; ``bench_cmd``; ``demos_cmd``; ``robot_cmd``; ``task_cmd``); this module
puts them together.
"""

from __future__ import annotations

import typer

from assemblylearn.cli import learn_cmd, run_cmd
from assemblylearn.cli.bench_cmd import bench_app
from assemblylearn.cli.demos_cmd import demos_app
from assemblylearn.cli.robot_cmd import robot_app
from assemblylearn.cli.sim_cmd import sim_app
from assemblylearn.cli.task_cmd import task_app

# help texts are plain text: units in brackets ([mm], [deg]) and TOML tables
# ([optimization]) must not be read as rich markup (so every group has rich_markup_mode=None)
app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                  help="A sensorless robot learns and optimizes a gear assembly.")
app.add_typer(sim_app, name="sim")
app.add_typer(bench_app, name="bench")
app.add_typer(demos_app, name="demos")
app.add_typer(robot_app, name="robot")
app.add_typer(task_app, name="task")
run_cmd.register(app)
learn_cmd.register(app, bench_app)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
