"""The trial store's files: its header (``store.json``), its journal (``trials.jsonl``,
one chained JSON object per line) and how they are written, read and checked.
``optimization.store`` is the store built on them; its docstring gives the layout and what
is done about damage."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from assemblylearn.errors import OptimizationError
from assemblylearn.optimization.space import SearchSpace
from assemblylearn.optimization.trial import TrialEntry
from assemblylearn.storage import temp_beside

STORE_SCHEMA = "assemblylearn.TrialStore"


STORE_SCHEMA_VERSION = 1


HEADER_FILE = "store.json"


JOURNAL_FILE = "trials.jsonl"


LOCK_FILE = ".lock"


# a journal line that says which trials' records were deleted on purpose (``thin_records``)
THINNED = "thinned"
ABANDONED_EVENT = "abandoned"  # a trial the simulator's own trouble ended: run again
STOPPED_EVENT = "stopped"  # the stage's stopping rule ended it after "after" trials


_REPAIR_HINT = ("; 'assemblylearn optimize ... --resume --repair' keeps the lines before it and "
                "sets the rest aside")


# which trial records a store keeps (``TrialStore.open``)
KEEP_RECORDS = ("all", "returned", "none")


def record_file_name(index: int) -> str:
    return f"trial-{index:04d}.h5"


def fsync_dir(path: Path) -> None:
    """Make a rename or a new file in ``path`` durable."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file, fsync and rename: all or nothing."""
    fd, tmp = temp_beside(path)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def dumps(obj: Any) -> str:
    # allow_nan=False: NaN is not JSON; floats are written with repr, so they read back exactly
    return json.dumps(obj, ensure_ascii=False, allow_nan=False, separators=(",", ":"))


# Each journal line carries ``chain``: the SHA-256 of the chain before it and the line's own
# content, so that an edited value, a deleted or reordered line, or bit rot is found on
# load, at its line (it is for damage and hand edits, not for attackers: no key). Lines of
# journals written before the chain carry none; they enter the chain all the same.
CHAIN = "chain"


def chained(previous: str, obj: Mapping[str, Any]) -> str:
    content = json.dumps({k: v for k, v in obj.items() if k != CHAIN}, sort_keys=True,
                         ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    return hashlib.sha256((previous + content).encode("utf-8")).hexdigest()


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@dataclass(frozen=True, kw_only=True)
class StoreHeader:
    """What identifies an optimization: a store only accepts the run it was made for.

    optimizer, seed: the engine's name and seed.
    space: the search space (names, bounds, units), which fixes the parameters' meaning.
    config_hash: a digest of the config that determines the trials (e.g.
        ``OptimizationConfig.stage_digest``), chosen by the caller.
    label: free text for people (e.g. ``subject 3, stage 1``); not compared.
    nominal_trial: which trial runs the stage's nominal point (what the robot had), the one
        a stage that saw no success returns; 0 unless a prior's point runs before it. It
        follows from the given points, which ``config_hash`` covers.
    """

    optimizer: str
    seed: int
    space: SearchSpace
    config_hash: str
    label: str = ""
    # what made the store (``assemblylearn.provenance``): for people and reports; not compared
    provenance: dict[str, Any] | None = None
    nominal_trial: int = 0

    def to_json(self) -> dict[str, Any]:
        return {"schema": STORE_SCHEMA, "schema_version": STORE_SCHEMA_VERSION,
                "optimizer": self.optimizer, "seed": self.seed, "space": self.space.to_json(),
                "config_hash": self.config_hash, "label": self.label,
                "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                **({} if self.provenance is None else {"provenance": self.provenance}),
                **({"nominal_trial": self.nominal_trial} if self.nominal_trial else {})}

    @classmethod
    def from_json(cls, data: Any, *, source: str) -> StoreHeader:
        if not isinstance(data, dict) or data.get("schema") != STORE_SCHEMA:
            raise OptimizationError(f"{source}: not a trial store header")
        if data.get("schema_version") != STORE_SCHEMA_VERSION:
            raise OptimizationError(f"{source}: trial store schema_version {data.get('schema_version')!r}, "
                                    f"this version reads {STORE_SCHEMA_VERSION}")
        try:
            return cls(optimizer=str(data["optimizer"]), seed=int(data["seed"]),
                       space=SearchSpace.from_json(data["space"]), config_hash=str(data["config_hash"]),
                       label=str(data.get("label", "")),
                       provenance=data.get("provenance") if isinstance(data.get("provenance"), dict)
                       else None, nominal_trial=int(data.get("nominal_trial", 0)))
        except (KeyError, TypeError, ValueError, OptimizationError) as exc:
            raise OptimizationError(f"{source}: malformed trial store header ({exc})") from exc

    def differences(self, other: StoreHeader) -> list[str]:
        """Human-readable differences that make ``other`` another run (label ignored)."""
        out = []
        if self.optimizer != other.optimizer:
            out.append(f"optimizer {self.optimizer!r} ≠ {other.optimizer!r}")
        if self.seed != other.seed:
            out.append(f"engine seed {self.seed} ≠ {other.seed}")
        if self.space.to_json() != other.space.to_json():
            out.append(f"search space {self.space.to_json()} ≠ {other.space.to_json()}")
        if self.config_hash != other.config_hash:
            why = ""
            if self.nominal_trial != other.nominal_trial:  # the hash covers the first points
                had = "ran a prior's point first" if self.nominal_trial else "ran no prior's point"
                now = "has one" if other.nominal_trial else "has none"
                why = f" (the store {had} and this run {now}: resume with the same prior)"
            out.append(f"config hash {self.config_hash[:12]}… ≠ {other.config_hash[:12]}…{why}")
        return out


@dataclass(frozen=True, kw_only=True)
class PendingTrial:
    """A trial whose start line has no end line: it was interrupted."""

    index: int
    params: dict[str, float]
    attempts: int


@dataclass(frozen=True, kw_only=True)
class JournalState:
    """What a journal holds: finished trials in order, an interrupted one, a torn tail."""

    trials: list[TrialEntry] = field(default_factory=list)
    pending: PendingTrial | None = None
    torn_tail: bytes = b""
    complete_bytes: int = 0
    chain: str = ""  # the last complete line's chain value (what the next line continues)
    # per finished trial with a record, the SHA-256 its end line gives for it (journals
    # written before record digests give none)
    record_sha256: dict[int, str] = field(default_factory=dict)
    # per trial index, the reasons of its attempts that were abandoned (in order)
    abandoned: dict[int, list[str]] = field(default_factory=dict)
    # the last time the stopping rule ended the stage: after how many trials, and why
    stopped: tuple[int, str] | None = None


def _params_from_json(obj: Any, where: str) -> dict[str, float]:
    if not isinstance(obj, dict) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                            for v in obj.values()):
        raise OptimizationError(f"{where}: 'params' must map names to numbers, got {obj!r}")
    return {str(k): float(v) for k, v in obj.items()}


def read_journal(path: Path) -> JournalState:
    """Parse a journal; OptimizationError (file, line) on anything but a torn final line."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return JournalState()
    return parse_journal(data, path)


def parse_journal(data: bytes, path: Path) -> JournalState:
    """``read_journal`` of the bytes ``data`` (``path`` names them in errors)."""
    cut = data.rfind(b"\n") + 1
    record_sha: dict[int, str] = {}
    body, torn = data[:cut], data[cut:]
    trials: list[TrialEntry] = []
    pending: PendingTrial | None = None
    abandoned: dict[int, list[str]] = {}
    stopped: tuple[int, str] | None = None
    lines = body.split(b"\n")[:-1] if body else []
    chain, chained_from = "", 0
    for lineno, raw in enumerate(lines, start=1):
        where = f"{path}: line {lineno}"
        try:
            obj = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise OptimizationError(f"{where} is not valid JSON ({exc}); the journal is damaged "
                                    "(only a final line cut short is taken as an unfinished write)"
                                    f"{_REPAIR_HINT}") from exc
        if not isinstance(obj, dict) or obj.get("event") not in ("start", "end", THINNED,
                                                                  ABANDONED_EVENT, STOPPED_EVENT):
            raise OptimizationError(f"{where}: not a journal event: {raw[:80]!r}{_REPAIR_HINT}")
        expected = chained(chain, obj)
        if CHAIN in obj:
            if obj[CHAIN] != expected:
                raise OptimizationError(
                    f"{where}: its checksum does not match its content and the lines before "
                    f"it: the journal was edited or damaged at or before this line{_REPAIR_HINT}")
            chained_from = chained_from or lineno
        elif chained_from:
            raise OptimizationError(f"{where}: no checksum after checksummed lines: the "
                                    f"journal was edited{_REPAIR_HINT}")
        chain = expected
        if obj["event"] == THINNED:
            dropped = obj.get("dropped")
            if (not isinstance(dropped, list)
                    or not all(isinstance(i, int) and 0 <= i < len(trials) for i in dropped)):
                raise OptimizationError(f"{where}: 'dropped' must list finished trials, got {dropped!r}")
            trials = [dataclasses.replace(t, record_file=None) if t.index in dropped else t
                      for t in trials]
            for i in dropped:
                record_sha.pop(i, None)
            continue
        if obj["event"] == STOPPED_EVENT:
            after = obj.get("after")
            if pending is not None:
                raise OptimizationError(f"{where}: the stage stops while trial "
                                        f"{pending.index} runs{_REPAIR_HINT}")
            if isinstance(after, bool) or not isinstance(after, int) or after != len(trials):
                raise OptimizationError(f"{where}: 'after' must be the {len(trials)} trials "
                                        f"finished before it, got {after!r}{_REPAIR_HINT}")
            stopped = (after, str(obj.get("reason", "")))
            continue
        index = obj.get("index")
        if not isinstance(index, int) or isinstance(index, bool):
            raise OptimizationError(f"{where}: 'index' must be an integer, got {index!r}")
        if obj["event"] == "start":
            stopped = None  # a stage that went on after it stopped is no longer stopped
            params = _params_from_json(obj.get("params"), where)
            if pending is not None:
                if index != pending.index or params != pending.params:
                    raise OptimizationError(f"{where}: trial {index} starts while trial {pending.index} "
                                            "started with other parameters and never ended")
                pending = PendingTrial(index=index, params=params, attempts=pending.attempts + 1)
            else:
                if index != len(trials):
                    raise OptimizationError(f"{where}: trial {index} starts, but trial {len(trials)} "
                                            "is the next one")
                pending = PendingTrial(index=index, params=params, attempts=1)
            continue
        if pending is None or pending.index != index:
            raise OptimizationError(f"{where}: trial {index} ends without having started")
        if obj["event"] == ABANDONED_EVENT:  # the trial stays to be run again
            abandoned.setdefault(index, []).append(str(obj.get("reason", "")))
            continue
        try:
            value = obj["value"]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise TypeError(f"'value' must be a finite number, got {value!r}")
            terms = obj.get("terms", {})
            if not isinstance(terms, dict):
                raise TypeError(f"'terms' must be an object, got {terms!r}")
            record = obj.get("record")
            if record is not None and not isinstance(record, str):
                raise TypeError(f"'record' must be a file name or null, got {record!r}")
            entry = TrialEntry(index=index, params=pending.params, value=float(value),
                               terms={str(k): float(v) for k, v in terms.items()},
                               status=str(obj["status"]), reason=str(obj.get("reason", "")),
                               penalized=bool(obj.get("penalized", False)), record_file=record,
                               attempts=pending.attempts, wall_time_s=float(obj.get("wall_time_s", 0.0)),
                               robot_time_s=float(obj.get("robot_time_s", 0.0)))
        except (KeyError, TypeError, ValueError) as exc:
            raise OptimizationError(f"{where}: malformed end of trial {index} ({exc})") from exc
        digest = obj.get("record_sha256")
        if record is not None and isinstance(digest, str):
            record_sha[index] = digest
        trials.append(entry)
        pending = None
    return JournalState(trials=trials, pending=pending, torn_tail=torn, complete_bytes=cut,
                        chain=chain, record_sha256=record_sha, abandoned=abandoned,
                        stopped=stopped)


def free_name(path: Path, what: str) -> Path:
    """``path`` with ``.WHAT-N`` added, for the first N that is not taken."""
    k = 1
    while (candidate := path.with_name(f"{path.name}.{what}-{k}")).exists():
        k += 1
    return candidate


def check_records(directory: Path, state: JournalState) -> None:
    """OptimizationError naming the trial if a record its journal names is missing, or
    differs from the digest the journal gives for it."""
    for t in state.trials:
        if t.record_file is None:
            continue
        path = directory / t.record_file
        if not path.exists():
            raise OptimizationError(f"{path}: trial {t.index}'s record is missing (the journal "
                                    f"names it and did not drop it){_REPAIR_HINT}")
        want = state.record_sha256.get(t.index)
        if want is not None and file_sha256(path) != want:
            raise OptimizationError(f"{path}: trial {t.index}'s record differs from the digest "
                                    f"its journal gives for it (edited or damaged){_REPAIR_HINT}")


def read_header(path: Path) -> StoreHeader:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise OptimizationError(f"{path}: trial store header is not valid JSON ({exc})") from exc
    return StoreHeader.from_json(data, source=str(path))
