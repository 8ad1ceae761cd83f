"""The crash-safe trial store of one optimization: a header, a journal, and trial records.

Layout of a store directory (e.g. ``RUN/optimization/ID/stage1/``)::

    store.json        header: schema, optimizer, seed, search space, config hash (atomic write)
    trials.jsonl      journal, one JSON object per line, appended, flushed and fsync'ed
    trial-0007.h5     TrialRecord of trial 7, if the objective returned one (atomic write)
    .lock             held (flock) by the one process that writes the store

Every trial writes two journal lines: ``{"event": "start", "index": i, "params": ...}``
before it runs, and ``{"event": "end", "index": i, "value": J, "terms": ..., "status": ...,
"reason": ..., "record": ..., "record_sha256": ..., "summary": ...}`` after (the record's
digest, and its summary, which stays when the record is thinned away). Its record file is
saved before the end line, so an end line always names a complete file. Every line carries
``chain``, the SHA-256 chain that finds a hand edit or damage at its line. A start line
without an end line is a trial that was interrupted: resuming runs it again with the same
parameters (its start line is then repeated, and ``attempts`` counts the starts). Nothing
that has an end line is run again.

Damage, and what is done about it:

* A final line without its newline is a write that did not complete (the process died in
  the middle of it): it is treated as absent. The file is never truncated in place: before
  the next line is written, the fragment is kept in ``trials.jsonl.torn-N`` and the
  journal is then replaced atomically by its complete lines.
* Any other unreadable or inconsistent line (bad JSON, a trial that ends without having
  started, indices out of order) is not a crash artefact: ``OptimizationError`` naming the
  file and line, and the store is left as it is.
* A store of another run (optimizer, seed, search space or config hash differ) is refused
  with an error that names the differences; so is an existing store opened without
  ``resume``. A failing open writes nothing into the store.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import hashlib
import json
import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from assemblylearn.errors import OptimizationError
from assemblylearn.optimization.space import SearchSpace
from assemblylearn.optimization.trial import TrialEntry, TrialOutcome, best_entry
from assemblylearn.skill.record import save_trial_record
from assemblylearn.storage import temp_beside

STORE_SCHEMA = "assemblylearn.TrialStore"
STORE_SCHEMA_VERSION = 1
HEADER_FILE = "store.json"
JOURNAL_FILE = "trials.jsonl"
LOCK_FILE = ".lock"
# a journal line that says which trials' records were deleted on purpose (``thin_records``)
THINNED = "thinned"
_REPAIR_HINT = ("; 'assemblylearn optimize ... --resume --repair' keeps the lines before it and "
                "sets the rest aside")
# which trial records a store keeps (``TrialStore.open``)
KEEP_RECORDS = ("all", "returned", "none")


def record_file_name(index: int) -> str:
    return f"trial-{index:04d}.h5"


def _fsync_dir(path: Path) -> None:
    """Make a rename or a new file in ``path`` durable."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_atomic(path: Path, data: bytes) -> None:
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
    _fsync_dir(path.parent)


def _dumps(obj: Any) -> str:
    # allow_nan=False: NaN is not JSON; floats are written with repr, so they read back exactly
    return json.dumps(obj, ensure_ascii=False, allow_nan=False, separators=(",", ":"))


# Each journal line carries ``chain``: the SHA-256 of the chain before it and the line's own
# content, so that an edited value, a deleted or reordered line, or bit rot is found on
# load, at its line (it is for damage and hand edits, not for attackers: no key). Lines of
# journals written before the chain carry none; they enter the chain all the same.
CHAIN = "chain"


def _chained(previous: str, obj: Mapping[str, Any]) -> str:
    content = json.dumps({k: v for k, v in obj.items() if k != CHAIN}, sort_keys=True,
                         ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    return hashlib.sha256((previous + content).encode("utf-8")).hexdigest()


def _file_sha256(path: Path) -> str:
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
    """

    optimizer: str
    seed: int
    space: SearchSpace
    config_hash: str
    label: str = ""
    # what made the store (``assemblylearn.provenance``): for people and reports; not compared
    provenance: dict[str, Any] | None = None

    def to_json(self) -> dict[str, Any]:
        return {"schema": STORE_SCHEMA, "schema_version": STORE_SCHEMA_VERSION,
                "optimizer": self.optimizer, "seed": self.seed, "space": self.space.to_json(),
                "config_hash": self.config_hash, "label": self.label,
                "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                **({} if self.provenance is None else {"provenance": self.provenance})}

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
                       else None)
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
            out.append(f"config hash {self.config_hash[:12]}… ≠ {other.config_hash[:12]}…")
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
        if not isinstance(obj, dict) or obj.get("event") not in ("start", "end", THINNED):
            raise OptimizationError(f"{where}: not a journal event: {raw[:80]!r}{_REPAIR_HINT}")
        expected = _chained(chain, obj)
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
        index = obj.get("index")
        if not isinstance(index, int) or isinstance(index, bool):
            raise OptimizationError(f"{where}: 'index' must be an integer, got {index!r}")
        if obj["event"] == "start":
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
                               attempts=pending.attempts, wall_time_s=float(obj.get("wall_time_s", 0.0)))
        except (KeyError, TypeError, ValueError) as exc:
            raise OptimizationError(f"{where}: malformed end of trial {index} ({exc})") from exc
        digest = obj.get("record_sha256")
        if record is not None and isinstance(digest, str):
            record_sha[index] = digest
        trials.append(entry)
        pending = None
    return JournalState(trials=trials, pending=pending, torn_tail=torn, complete_bytes=cut,
                        chain=chain, record_sha256=record_sha)


def _free_name(path: Path, what: str) -> Path:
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
        if want is not None and _file_sha256(path) != want:
            raise OptimizationError(f"{path}: trial {t.index}'s record differs from the digest "
                                    f"its journal gives for it (edited or damaged){_REPAIR_HINT}")


def _read_header(path: Path) -> StoreHeader:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise OptimizationError(f"{path}: trial store header is not valid JSON ({exc})") from exc
    return StoreHeader.from_json(data, source=str(path))


@dataclass(frozen=True, kw_only=True)
class StoreSnapshot:
    """A read-only view of a store (for reports): header, finished trials, interrupted trial."""

    directory: Path
    header: StoreHeader
    trials: list[TrialEntry]
    pending: PendingTrial | None
    torn_tail_bytes: int

    @property
    def best(self) -> TrialEntry | None:
        return best_entry(self.trials)


class TrialStore:
    """The journal of one optimization, open for writing by this process only.

    Use ``TrialStore.open`` (as a context manager, or call ``close``), then ``begin`` and
    ``finish`` each trial in turn; ``trials`` are the finished ones, ``pending`` the one
    an interrupted run left unfinished.
    """

    def __init__(self, directory: Path, header: StoreHeader, state: JournalState, lock: IO[bytes]):
        self.directory = directory
        self.header = header
        self._trials = list(state.trials)
        self._pending = state.pending
        self._lock: IO[bytes] | None = lock
        self._journal: IO[bytes] | None = None
        # a torn final line is set aside only when something is written, so that a run
        # that fails before its first trial leaves the store exactly as it found it
        self._torn: JournalState | None = state if state.torn_tail else None
        self.keep_records = "all"
        self._chain = state.chain

    # ------------------------------------------------------------------ opening
    @classmethod
    def open(cls, directory: str | Path, header: StoreHeader, *, resume: bool = False,
             keep_records: str = "all") -> TrialStore:
        """Create the store in ``directory``, or with ``resume`` reopen the one there.

        keep_records: ``all`` saves every trial's record; ``returned`` too (the caller
        thins the rest with ``thin_records`` once it knows what it returns); ``none``
        saves none (the journal keeps every trial's summary and cost terms).

        A new directory (or one without a store) starts an empty store, with or without
        ``resume``. An existing store needs ``resume`` and the same run (``header``);
        otherwise OptimizationError, and nothing in the directory is changed.
        """
        directory = Path(directory)
        if keep_records not in KEEP_RECORDS:
            raise OptimizationError(f"keep_records: expected one of {list(KEEP_RECORDS)}, "
                                    f"got {keep_records!r}")
        header_path, journal_path = directory / HEADER_FILE, directory / JOURNAL_FILE
        if directory.exists() and not directory.is_dir():
            raise OptimizationError(f"{directory}: not a directory")
        if not header_path.exists() and journal_path.exists():
            raise OptimizationError(f"{directory}: has a journal {JOURNAL_FILE} but no header {HEADER_FILE}; "
                                    "not opening a store whose run is unknown")
        directory.mkdir(parents=True, exist_ok=True)
        lock = cls._acquire_lock(directory)
        try:
            if not header_path.exists():
                _write_atomic(header_path, (json.dumps(header.to_json(), indent=2, ensure_ascii=False)
                                            + "\n").encode("utf-8"))
                store = cls(directory, header, JournalState(), lock)
                store.keep_records = keep_records
                return store
            stored = _read_header(header_path)
            state = read_journal(journal_path)
            check_records(directory, state)
            if not resume:
                what = stored.label or f"{stored.optimizer}, engine seed {stored.seed}"
                raise OptimizationError(
                    f"{directory}: already holds an optimization ({what}, "
                    f"{len(state.trials)} finished trials); resume it or choose another directory")
            diff = stored.differences(header)
            if diff:
                theirs = f" ({stored.label})" if stored.label else ""
                raise OptimizationError(f"{directory}: the trial store belongs to another run{theirs}: "
                                        + "; ".join(f"stored {d}" for d in diff))
            store = cls(directory, stored, state, lock)
            store.keep_records = keep_records
            return store
        except BaseException:
            cls._release(lock)
            raise

    @staticmethod
    def load(directory: str | Path) -> StoreSnapshot:
        """Read a store without opening it for writing (a torn final line is ignored)."""
        directory = Path(directory)
        header_path = directory / HEADER_FILE
        if not header_path.exists():
            raise OptimizationError(f"{directory}: no trial store here (no {HEADER_FILE})")
        header = _read_header(header_path)
        state = read_journal(directory / JOURNAL_FILE)
        check_records(directory, state)
        return StoreSnapshot(directory=directory, header=header, trials=state.trials,
                             pending=state.pending, torn_tail_bytes=len(state.torn_tail))

    @staticmethod
    def _acquire_lock(directory: Path) -> IO[bytes]:
        fh = open(directory / LOCK_FILE, "ab")  # held for the store's lifetime
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as exc:
            fh.close()
            raise OptimizationError(f"{directory}: the trial store is in use by another process") from exc
        return fh

    @staticmethod
    def _release(lock: IO[bytes] | None) -> None:
        if lock is not None:
            with contextlib.suppress(OSError):
                fcntl.flock(lock.fileno(), fcntl.LOCK_UN)
            lock.close()

    @staticmethod
    def _set_torn_tail_aside(journal_path: Path, state: JournalState) -> None:
        """Keep the fragment of an unfinished write, then drop it from the journal atomically."""
        k = 1
        while (aside := journal_path.with_name(f"{journal_path.name}.torn-{k}")).exists():
            k += 1
        _write_atomic(aside, state.torn_tail)
        _write_atomic(journal_path, journal_path.read_bytes()[:state.complete_bytes])

    # ------------------------------------------------------------------ state
    @property
    def trials(self) -> list[TrialEntry]:
        """Finished trials, in order (index 0, 1, ...)."""
        return list(self._trials)

    @property
    def pending(self) -> PendingTrial | None:
        """The trial an interrupted run started and did not finish, if any."""
        return self._pending

    @property
    def best(self) -> TrialEntry | None:
        return best_entry(self._trials)

    @property
    def closed(self) -> bool:
        return self._lock is None

    # ------------------------------------------------------------------ writing
    def _append(self, obj: Mapping[str, Any]) -> None:
        """Append one line and make it durable before returning."""
        if self._lock is None:
            raise OptimizationError(f"{self.directory}: the trial store is closed")
        chain = _chained(self._chain, obj)
        data = (_dumps({**obj, CHAIN: chain}) + "\n").encode("utf-8")
        if self._journal is None:
            path = self.directory / JOURNAL_FILE
            if self._torn is not None:
                self._set_torn_tail_aside(path, self._torn)
                self._torn = None
            new = not path.exists()
            self._journal = open(path, "ab", buffering=0)  # closed in close()
            if new:
                _fsync_dir(self.directory)
        view = memoryview(data)
        while view:
            n = self._journal.write(view)
            view = view[n or 0:]
        os.fsync(self._journal.fileno())
        self._chain = chain

    def begin(self, index: int, params: Mapping[str, float]) -> None:
        """Journal that trial ``index`` starts with ``params`` (durable when this returns)."""
        if index != len(self._trials):
            raise OptimizationError(f"{self.directory}: trial {index} cannot start, "
                                    f"trial {len(self._trials)} is the next one")
        if set(params) != set(self.header.space.names):
            raise OptimizationError(f"trial {index}: parameters {sorted(params)} do not match the "
                                    f"store's search space {list(self.header.space.names)}")
        values = {k: float(v) for k, v in params.items()}
        if not all(math.isfinite(v) for v in values.values()):
            raise OptimizationError(f"trial {index}: parameters must be finite, got {values}")
        attempts = 1
        if self._pending is not None:
            if self._pending.index != index or self._pending.params != values:
                raise OptimizationError(f"{self.directory}: trial {self._pending.index} was interrupted "
                                        f"with {self._pending.params}; it must be run again with them "
                                        f"before trial {index} with {values}")
            attempts = self._pending.attempts + 1
        self._append({"event": "start", "index": index, "params": values, "attempt": attempts,
                      "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        self._pending = PendingTrial(index=index, params=values, attempts=attempts)

    def finish(self, index: int, outcome: TrialOutcome, *, wall_time_s: float = 0.0) -> TrialEntry:
        """Save the trial's record (if any), then journal its end; returns the stored entry."""
        if self._pending is None or self._pending.index != index:
            raise OptimizationError(f"{self.directory}: trial {index} ends without having started")
        record_file, record_sha = None, None
        if outcome.record is not None and self.keep_records != "none":
            record_file = record_file_name(index)
            # an earlier, interrupted attempt of this trial may have left a file: replaced
            # atomically, and no end line ever named it
            save_trial_record(outcome.record, self.directory / record_file)
            record_sha = _file_sha256(self.directory / record_file)
        entry = TrialEntry(index=index, params=dict(self._pending.params), value=outcome.value,
                           terms=dict(outcome.terms), status=outcome.status, reason=outcome.reason,
                           penalized=outcome.penalized, record_file=record_file,
                           attempts=self._pending.attempts, wall_time_s=float(wall_time_s))
        self._append({"event": "end", "index": index, "value": entry.value, "terms": entry.terms,
                      "status": entry.status, "reason": entry.reason, "penalized": entry.penalized,
                      "record": record_file,
                      **({} if record_sha is None else {"record_sha256": record_sha}),
                      # the record's summary (a search's account: falls, paths) stays when
                      # its arrays are thinned away
                      **({} if outcome.record is None else {"summary": outcome.record.summary}),
                      "wall_time_s": entry.wall_time_s,
                      "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        self._trials.append(entry)
        self._pending = None
        return entry

    @classmethod
    def thin(cls, directory: str | Path, keep: set[int]) -> list[int]:
        """``thin_records`` on the store in ``directory`` (under its lock); [] if none."""
        directory = Path(directory)
        if not (directory / HEADER_FILE).exists():
            return []
        lock = cls._acquire_lock(directory)
        store = cls(directory, _read_header(directory / HEADER_FILE),
                    read_journal(directory / JOURNAL_FILE), lock)
        with store:
            return store.thin_records(keep)

    @classmethod
    def repair(cls, directory: str | Path) -> list[str]:
        """Make a damaged store whole again, losing nothing: a journal that does not read is
        cut after its longest prefix that does (the rest kept in ``trials.jsonl.damaged-N``),
        and records that are missing or differ from their digest are dropped (one that
        differs kept as ``trial-NNNN.h5.damaged-N``); the trials they belonged to keep their
        journal lines. Returns what was done, one line each ([] for a sound store)."""
        directory = Path(directory)
        journal = directory / JOURNAL_FILE
        if not (directory / HEADER_FILE).exists():
            raise OptimizationError(f"{directory}: no trial store here (no {HEADER_FILE})")
        lock = cls._acquire_lock(directory)
        done: list[str] = []
        try:
            data = journal.read_bytes() if journal.exists() else b""
            try:
                state = parse_journal(data, journal)
            except OptimizationError:
                lines = data[:data.rfind(b"\n") + 1].split(b"\n")[:-1]
                good = 0
                for k in range(len(lines) - 1, -1, -1):
                    try:
                        parse_journal(b"".join(ln + b"\n" for ln in lines[:k]), journal)
                    except OptimizationError:
                        continue
                    good = k
                    break
                keep = b"".join(ln + b"\n" for ln in lines[:good])
                aside = _free_name(journal, "damaged")
                _write_atomic(aside, data[len(keep):])
                _write_atomic(journal, keep)
                done.append(f"{journal}: kept lines 1-{good}; lines {good + 1}-{len(lines)} "
                            f"set aside in {aside.name}")
                state = parse_journal(keep, journal)
            bad = []
            for t in state.trials:
                if t.record_file is None:
                    continue
                path = directory / t.record_file
                if not path.exists():
                    bad.append(t.index)
                    done.append(f"{path}: trial {t.index}'s record is missing: dropped")
                elif (t.index in state.record_sha256
                      and _file_sha256(path) != state.record_sha256[t.index]):
                    bad.append(t.index)
                    kept_as = _free_name(path, "damaged")
                    os.replace(path, kept_as)
                    done.append(f"{path}: trial {t.index}'s record differs from its digest: "
                                f"kept as {kept_as.name}, dropped")
        except BaseException:
            cls._release(lock)
            raise
        with cls(directory, _read_header(directory / HEADER_FILE), state, lock) as store:
            if bad:
                store.thin_records({t.index for t in state.trials
                                    if t.record_file is not None and t.index not in bad})
        return done

    def thin_records(self, keep: set[int]) -> list[int]:
        """Delete the records of the finished trials not in ``keep`` (their summaries and
        cost terms stay in the journal), journalling first which ones, so that a record
        missing after this is known to have been dropped; returns their indices."""
        dropped = [t.index for t in self._trials if t.record_file is not None and t.index not in keep]
        if not dropped:
            return []
        self._append({"event": THINNED, "index": dropped[-1], "dropped": dropped,
                      "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        for t in self._trials:
            if t.index in dropped and t.record_file is not None:
                (self.directory / t.record_file).unlink(missing_ok=True)
        self._trials = [dataclasses.replace(t, record_file=None) if t.index in dropped else t
                        for t in self._trials]
        return dropped

    def close(self) -> None:
        if self._journal is not None:
            self._journal.close()
            self._journal = None
        self._release(self._lock)
        self._lock = None

    def __enter__(self) -> TrialStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
