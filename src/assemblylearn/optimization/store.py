"""The crash-safe trial store of one optimization: a header, a journal, and trial records.

Layout of a store directory (e.g. ``RUN/optimization/ID/stage1/``)::

    store.json        header: schema, optimizer, seed, search space, config hash (atomic write)
    trials.jsonl      journal, one JSON object per line, appended, flushed and fsync'ed
    trial-0007.h5     TrialRecord of trial 7, if the objective returned one (atomic write)
    .lock             held (flock) by the one process that writes the store

Every trial writes two journal lines: ``{"event": "start", "index": i, "params": ...}``
before it runs (``"proposed": true`` where the loop's ``propose`` chose them), and
``{"event": "end", "index": i, "value": J, "terms": ..., "status": ..., "reason": ...,
"record": ..., "record_sha256": ..., "summary": ...}`` after (the record's digest, and its
summary, which stays when the record is thinned away). Its record file is
saved before the end line, so an end line always names a complete file. Every line carries
``chain``, the SHA-256 chain that finds a hand edit or damage at its line. A start line
without an end line is a trial that was interrupted: resuming runs it again with the same
parameters (its start line is then repeated, and ``attempts`` counts the starts). Nothing
that has an end line is run again. A trial the simulator's own trouble ended writes
``{"event": "abandoned", "index": i, "reason": ...}`` instead of an end line: it stays to be
run again, with a new draw of the cell (``optimization.loop``).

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
import json
import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from assemblylearn.errors import OptimizationError
from assemblylearn.optimization.journal import (
    ABANDONED_EVENT,
    CHAIN,
    HEADER_FILE,
    JOURNAL_FILE,
    KEEP_RECORDS,
    LOCK_FILE,
    STOPPED_EVENT,
    THINNED,
    JournalState,
    PendingTrial,
    StoreHeader,
    chained,
    check_records,
    dumps,
    file_sha256,
    free_name,
    fsync_dir,
    parse_journal,
    read_header,
    read_journal,
    record_file_name,
    write_atomic,
)
from assemblylearn.optimization.trial import TrialEntry, TrialOutcome, best_entry
from assemblylearn.seam.record import save_trial_record


@dataclass(frozen=True, kw_only=True)
class StoreSnapshot:
    """A read-only view of a store (for reports): header, finished trials, interrupted
    trial, and per trial index the reasons of its abandoned attempts."""

    directory: Path
    header: StoreHeader
    trials: list[TrialEntry]
    pending: PendingTrial | None
    torn_tail_bytes: int
    abandoned: dict[int, list[str]] = field(default_factory=dict)
    stopped: tuple[int, str] | None = None  # after how many trials the rule ended it, why

    @property
    def n_abandoned(self) -> int:
        """Attempts the simulator's own trouble ended (each run again, never scored)."""
        return sum(len(v) for v in self.abandoned.values())

    @property
    def best(self) -> TrialEntry | None:
        return best_entry(self.trials)


def _duration_s(outcome: TrialOutcome) -> float:
    """How long the robot ran a trial: its record's span [s] (0 without a record)."""
    rec = outcome.record
    if rec is None or len(rec.t) == 0:
        return 0.0
    t = float(rec.t[-1] - rec.t[0])
    return t if math.isfinite(t) else 0.0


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
        self._abandoned = {k: list(v) for k, v in state.abandoned.items()}
        self._stopped = state.stopped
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
                write_atomic(header_path, (json.dumps(header.to_json(), indent=2, ensure_ascii=False)
                                            + "\n").encode("utf-8"))
                store = cls(directory, header, JournalState(), lock)
                store.keep_records = keep_records
                return store
            stored = read_header(header_path)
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
        header = read_header(header_path)
        state = read_journal(directory / JOURNAL_FILE)
        check_records(directory, state)
        return StoreSnapshot(directory=directory, header=header, trials=state.trials,
                             pending=state.pending, torn_tail_bytes=len(state.torn_tail),
                             abandoned={k: list(v) for k, v in state.abandoned.items()},
                             stopped=state.stopped)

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
        write_atomic(aside, state.torn_tail)
        write_atomic(journal_path, journal_path.read_bytes()[:state.complete_bytes])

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
        chain = chained(self._chain, obj)
        data = (dumps({**obj, CHAIN: chain}) + "\n").encode("utf-8")
        if self._journal is None:
            path = self.directory / JOURNAL_FILE
            if self._torn is not None:
                self._set_torn_tail_aside(path, self._torn)
                self._torn = None
            new = not path.exists()
            self._journal = open(path, "ab", buffering=0)  # closed in close()
            if new:
                fsync_dir(self.directory)
        view = memoryview(data)
        while view:
            n = self._journal.write(view)
            view = view[n or 0:]
        os.fsync(self._journal.fileno())
        self._chain = chain

    def begin(self, index: int, params: Mapping[str, float], *, proposed: bool = False) -> None:
        """Journal that trial ``index`` starts with ``params`` (durable when this returns);
        ``proposed``: the loop's ``propose`` chose them, not the engine (marked so)."""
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
                      **({"proposed": True} if proposed else {}),
                      "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        self._pending = PendingTrial(index=index, params=values, attempts=attempts)
        self._stopped = None  # it goes on after a stop (a raised cap, another rule)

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
            record_sha = file_sha256(self.directory / record_file)
        entry = TrialEntry(index=index, params=dict(self._pending.params), value=outcome.value,
                           terms=dict(outcome.terms), status=outcome.status, reason=outcome.reason,
                           penalized=outcome.penalized, record_file=record_file,
                           attempts=self._pending.attempts, wall_time_s=float(wall_time_s),
                           robot_time_s=_duration_s(outcome))
        self._append({"event": "end", "index": index, "value": entry.value, "terms": entry.terms,
                      "status": entry.status, "reason": entry.reason, "penalized": entry.penalized,
                      "record": record_file,
                      **({} if record_sha is None else {"record_sha256": record_sha}),
                      # the record's summary (a search's account: falls, paths) stays when
                      # its arrays are thinned away
                      **({} if outcome.record is None else {"summary": outcome.record.summary}),
                      "wall_time_s": entry.wall_time_s, "robot_time_s": entry.robot_time_s,
                      "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        self._trials.append(entry)
        self._pending = None
        return entry

    def abandon(self, index: int, outcome: TrialOutcome, *, wall_time_s: float = 0.0) -> None:
        """Journal that the running trial ``index`` was abandoned (the simulator's own
        trouble ended it): it is not scored, keeps no record, and stays to be run again."""
        if self._pending is None or self._pending.index != index:
            raise OptimizationError(f"{self.directory}: trial {index} is abandoned without "
                                    "having started")
        self._append({"event": ABANDONED_EVENT, "index": index, "reason": outcome.reason,
                      "wall_time_s": float(wall_time_s),
                      "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        self._abandoned.setdefault(index, []).append(outcome.reason)

    def stop(self, reason: str) -> None:
        """Journal that the stopping rule ended the stage after the trials it holds (once
        for a given number of trials: a resumed stage that stops again adds nothing)."""
        if self._pending is not None:
            raise OptimizationError(f"{self.directory}: the stage stops while trial "
                                    f"{self._pending.index} runs")
        after = len(self._trials)
        if self._stopped == (after, reason):
            return
        self._append({"event": STOPPED_EVENT, "after": after, "reason": reason,
                      "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        self._stopped = (after, reason)

    @property
    def stopped(self) -> tuple[int, str] | None:
        """After how many trials the stopping rule last ended the stage, and why."""
        return self._stopped

    def abandoned_of(self, index: int) -> int:
        """How many attempts of trial ``index`` were abandoned."""
        return len(self._abandoned.get(index, []))

    @property
    def abandoned(self) -> dict[int, list[str]]:
        """Per trial index, the reasons of its abandoned attempts."""
        return {k: list(v) for k, v in self._abandoned.items()}

    @classmethod
    def thin(cls, directory: str | Path, keep: set[int]) -> list[int]:
        """``thin_records`` on the store in ``directory`` (under its lock); [] if none."""
        directory = Path(directory)
        if not (directory / HEADER_FILE).exists():
            return []
        lock = cls._acquire_lock(directory)
        store = cls(directory, read_header(directory / HEADER_FILE),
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
                aside = free_name(journal, "damaged")
                write_atomic(aside, data[len(keep):])
                write_atomic(journal, keep)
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
                      and file_sha256(path) != state.record_sha256[t.index]):
                    bad.append(t.index)
                    kept_as = free_name(path, "damaged")
                    os.replace(path, kept_as)
                    done.append(f"{path}: trial {t.index}'s record differs from its digest: "
                                f"kept as {kept_as.name}, dropped")
        except BaseException:
            cls._release(lock)
            raise
        with cls(directory, read_header(directory / HEADER_FILE), state, lock) as store:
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


def supersede(store_dir: Path, header: StoreHeader, superseded: dict[str, str]) -> None:
    """A resumed stage whose store was made for another starting point (the stage before
    it returned another trial, after its budget was raised) starts again; the old store is
    kept beside it as ``STAGE.superseded-N``, never deleted."""
    if not (store_dir / HEADER_FILE).exists():
        return
    if not TrialStore.load(store_dir).header.differences(header):
        return
    set_aside(store_dir, superseded)


def set_aside(store_dir: Path, superseded: dict[str, str]) -> None:
    """Keep a store this run does not use beside its place as ``STAGE.superseded-N``."""
    if not store_dir.exists():
        return
    k = 1
    while store_dir.with_name(f"{store_dir.name}.superseded-{k}").exists():
        k += 1
    target = store_dir.with_name(f"{store_dir.name}.superseded-{k}")
    os.replace(store_dir, target)
    superseded[store_dir.name] = str(target)
