"""What every command shares: one plain error line and exit 2 for bad input, the
checks of output paths that run before any work, so that a bad output never costs a file
already saved, the consoles (messages on stderr, tables on stdout), the key/value result
(``emit``: one JSON object or a table) and the options several commands take.
"""

from __future__ import annotations

import enum
import errno
import functools
import json
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Annotated, Any, NoReturn, TypeVar

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from assemblylearn.errors import AssemblyLearnError

F = TypeVar("F", bound=Callable[..., Any])

FIGURE_SUFFIXES = (".png", ".svg", ".pdf")
VIDEO_SUFFIXES = (".mp4", ".gif")


def fail(message: object) -> NoReturn:
    """One plain line on stderr (no wrapping, no markup: scripts grep it), exit 2."""
    sys.stderr.write(f"error: {message}\n")
    raise typer.Exit(code=2)


def guarded(command: F) -> F:
    """A command whose errors on purpose (``AssemblyLearnError``) and whose file-system
    errors (a path that is a directory, unreadable, unwritable, on a full disk) end in one
    line naming the path, with exit 2; anything else is a bug and keeps its traceback."""

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except KeyboardInterrupt:  # Ctrl-C: one line, the shell's code for SIGINT
            sys.stderr.write("interrupted: what was saved so far is kept\n")
            raise typer.Exit(code=130) from None
        except AssemblyLearnError as exc:
            fail(exc)
        except OSError as exc:
            if exc.errno == errno.ENOSPC or "errno = 28" in str(exc):
                fail(disk_full_message(exc))
            if exc.filename is None:
                raise
            fail(f"{exc.filename}: {exc.strerror or exc}")

    return wrapper  # type: ignore[return-value]


# what a resumed run needs at the least to go on: a trial record of a long search is ~5 MB
RESUME_SPACE_BYTES = 50 << 20


def disk_full_message(exc: OSError) -> str:
    """One line for a full disk: the folder, what is free there, what to free."""
    name = exc.filename or (re.findall(r"name = '([^']+)'", str(exc)) or [None])[0]
    folder = Path(name).parent if name else Path.cwd()
    try:
        free = f"{shutil.disk_usage(folder).free / 2**20:.1f} MiB free"
    except OSError:
        free = "free space unknown"
    return (f"{folder}: the disk is full ({free}); free at least "
            f"{RESUME_SPACE_BYTES >> 20} MiB there and run the same command again: it goes "
            "on from what was saved")


def same_file(a: Path, b: Path) -> bool:
    """Whether two paths name one file (also through links or another spelling)."""
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return a.resolve() == b.resolve()


# what a file of each kind this tool writes holds, for the messages (HDF5 schema attribute,
# or "mjcf" for a scene file)
KINDS = {"assemblylearn.Demonstrations": "demonstrations",
         "assemblylearn.NominalSkill": "a skill",
         "assemblylearn.TrialRecord": "a trial record",
         "mjcf": "an MJCF scene"}


def file_kind(path: Path) -> str | None:
    """What an existing file holds: an HDF5 file's ``schema`` attribute, ``mjcf`` for an XML
    file whose root is ``<mujoco>``, None for anything else (another program's file)."""
    import h5py

    try:
        if h5py.is_hdf5(path):
            with h5py.File(path, "r") as f:
                schema = f.attrs.get("schema")
            return str(schema) if schema is not None else None
    except OSError:
        return None
    try:
        with path.open("rb") as fh:
            head = fh.read(4096).lstrip()
    except OSError:
        return None
    if head.startswith(b"<?xml"):
        head = head[head.find(b"?>") + 2:].lstrip()
    while head.startswith(b"<!--"):  # comments before the root
        head = head[head.find(b"-->") + 3:].lstrip()
    return "mjcf" if head.startswith(b"<mujoco") else None


def check_output(path: Path, option: str, *, inputs: Iterable[Path] = (),
                 suffixes: tuple[str, ...] | None = None, kind: str | None = None) -> Path:
    """``path`` is a file this command may write: not a directory, not one of ``inputs``,
    with one of ``suffixes`` (if given), in a folder that exists or can be made and is
    writable, and, with ``kind`` (``KINDS``), either new or already a file of that kind:
    a command writes over its own kind of file only. Checked before the command does anything."""
    if path.is_dir():
        raise AssemblyLearnError(f"{option} {path}: is a directory; expected a file name")
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise AssemblyLearnError(f"{option} {path}: expected a file name ending in "
                                 f"{', '.join(suffixes)}")
    for src in inputs:
        if same_file(path, src) or path.resolve() == src.resolve():
            raise AssemblyLearnError(f"{option} {path}: is the input file; choose another "
                                     "output so that the input is kept")
    if kind is not None and path.exists():
        held = file_kind(path)
        if held != kind:
            what = KINDS.get(held or "", "a file this tool did not write")
            raise AssemblyLearnError(f"{option} {path}: already holds {what}; this command "
                                     f"writes {KINDS[kind]} and never over another kind of "
                                     "file: choose another name")
    check_writable_dir(path.parent, option, of=path)
    return path


def check_writable_dir(folder: Path, option: str, *, of: Path | None = None) -> None:
    """``folder`` exists as a writable directory, or can be made below one that is."""
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    shown = of if of is not None else folder
    if probe.exists() and not probe.is_dir():
        raise AssemblyLearnError(f"{option} {shown}: {probe} is a file, not a folder")
    try:  # a real file, not os.access: root passes that for read-only file systems too
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        raise AssemblyLearnError(f"{option} {shown}: cannot write in {probe} "
                                 f"({exc.strerror or exc})") from None


def check_out_dir(folder: Path, option: str) -> Path:
    """A folder this command fills: a directory or a path that can become one."""
    if folder.exists() and not folder.is_dir():
        raise AssemblyLearnError(f"{option} {folder}: is a file; expected a folder")
    check_writable_dir(folder, option)
    return folder


SUBJECT_ID = re.compile(r"[A-Za-z0-9_-]{1,32}")


def check_subject(subject: str, option: str = "--subject") -> str:
    """A subject ID: 1 to 32 ASCII letters, digits, '_' or '-' (``00``, ``alice``); it
    names files, so nothing else."""
    if not SUBJECT_ID.fullmatch(subject):
        raise AssemblyLearnError(f"{option} must be a subject ID of 1 to 32 letters, digits, "
                                 f"'_' or '-' like 00 or alice, got {subject!r}")
    return subject


err_console = Console(stderr=True)
out_console = Console()

JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")]


# the options' choices, so that --help lists them and a wrong one is refused by name
class BackendName(enum.StrEnum):
    sim = "sim"
    franka = "franka"


class ExecutorName(enum.StrEnum):
    local = "local"
    ray = "ray"


class OptimizerName(enum.StrEnum):  # optimization.config.OPTIMIZERS (a test holds them equal)
    bo = "bo"
    random = "random"
    cma = "cma"
    tpe = "tpe"


class KeepRecords(enum.StrEnum):  # optimization.journal.KEEP_RECORDS
    returned = "returned"
    all = "all"
    none = "none"


class SkillName(enum.StrEnum):
    nominal = "nominal"
    optimized = "optimized"


class LawName(enum.StrEnum):  # scenario.control.ImpedanceConfig.law
    shaped = "shaped"
    franka = "franka"
ScenarioOpt = Annotated[str, typer.Option(help="Scenario name (paper, relocated) or a TOML path.")]


def emit(result: dict[str, Any], as_json: bool, title: str) -> None:
    """A command's result: with ``--json`` one JSON object on stdout, else a table of its
    keys and values titled ``title``."""
    if as_json:
        sys.stdout.write(json.dumps(result, sort_keys=True) + "\n")
        return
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
