"""The run directory: one folder holding every artefact of a run, per subject ID.

``RUN/run.json`` (scenario, its resolved values and digest, seed, what made the run),
``RUN/demos/subject-ID.h5``, ``RUN/skill-ID.h5``,
``RUN/optimization/ID/``, ``RUN/execution/ID/``, ``RUN/report/``. Any stage can be re-run
or resumed from the files of the stage before.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from assemblylearn.errors import RecordError
from assemblylearn.provenance import digest, provenance, resolved_scenario, scenario_changes
from assemblylearn.scenario.loader import load_scenario
from assemblylearn.storage import temp_beside

# run.json files written before the search by touch existed ran without it
ASSUMED_INFO = {"search": False, "lend_wave": 0}


@dataclass(frozen=True)
class RunDir:
    root: Path

    @property
    def info_path(self) -> Path:
        return self.root / "run.json"

    def demos(self, subject: str) -> Path:
        return self.root / "demos" / f"subject-{subject}.h5"

    def skill(self, subject: str) -> Path:
        return self.root / f"skill-{subject}.h5"

    def optimization(self, subject: str) -> Path:
        return self.root / "optimization" / subject

    def execution(self, subject: str) -> Path:
        return self.root / "execution" / subject

    def report(self) -> Path:
        return self.root / "report"

    def read_info(self) -> dict[str, Any]:
        """run.json, checked, with what a file written before a key existed meant by its
        absence (``ASSUMED_INFO``)."""
        if not self.info_path.exists():
            raise RecordError(f"{self.info_path}: missing; a run directory is made by "
                              f"'assemblylearn demos synth --out {self.root}/demos'")
        try:
            info: dict[str, Any] = json.loads(self.info_path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise RecordError(f"{self.info_path}: not valid JSON ({exc})") from exc
        if not isinstance(info, dict):
            raise RecordError(f"{self.info_path}: expected a JSON object, got {type(info).__name__}")
        for key in ("scenario", "seed"):
            if key not in info:
                raise RecordError(f"{self.info_path}: field {key!r} missing")
        seed = info["seed"]
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise RecordError(f"{self.info_path}: field 'seed' must be a non-negative integer, "
                              f"got {seed!r}")
        if not isinstance(info["scenario"], str):
            raise RecordError(f"{self.info_path}: field 'scenario' must be a scenario name or "
                              f"TOML path, got {info['scenario']!r}")
        return {**ASSUMED_INFO, **info}

    def write_info(self, info: dict[str, Any], identity: tuple[str, ...] = ("scenario", "seed"),
                   *, scenario: Any = None) -> None:
        """Write run.json atomically; an existing one must agree on the ``identity`` keys
        it holds (what the stored results depend on; absent keys read as ``ASSUMED_INFO``).

        scenario: the Scenario the run uses; its resolved form and digest are recorded, and
        the digest is part of the identity (``check_scenario``). Every call appends what
        made it (commit, versions, command) to ``made_by``.
        """
        info = dict(info)
        if scenario is not None:
            info["scenario_resolved"] = resolved_scenario(scenario)
            info["scenario_digest"] = digest(info["scenario_resolved"])
        made = provenance()
        made["time"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        history: list[Any] = []
        if self.info_path.exists():
            old = self.read_info()
            if scenario is not None:
                self.check_scenario(scenario, old)
            clash = {k: (old.get(k), v) for k, v in info.items()
                     if k in identity and k in old and old.get(k) != v}
            if clash:
                raise RecordError(f"{self.info_path}: this run directory belongs to another "
                                  f"run ({clash}, as (stored, given))")
            history = list(old.get("made_by", []))
        info["made_by"] = history[-(MADE_BY_KEPT - 1):] + [made]
        self.root.mkdir(parents=True, exist_ok=True)
        fd, tmp = temp_beside(self.info_path)
        with os.fdopen(fd, "w") as fh:
            json.dump(info, fh, indent=2, sort_keys=True)
        os.replace(tmp, self.info_path)

    def check_scenario(self, scenario: Any, info: dict[str, Any] | None = None) -> None:
        """RecordError naming the changed fields if the run was made under a scenario that
        resolves otherwise than ``scenario`` now (a run.json older than digests passes)."""
        info = self.read_info() if info is None else info
        stored = info.get("scenario_digest")
        if stored is None:
            return
        now = resolved_scenario(scenario)
        if digest(now) == stored:
            return
        old = info.get("scenario_resolved")
        changes = (scenario_changes(old, now) if isinstance(old, dict)
                   else ["(the stored scenario's values were not recorded)"])
        shown = "; ".join(changes[:6]) + (f"; and {len(changes) - 6} more" if len(changes) > 6 else "")
        raise RecordError(
            f"{self.info_path}: the run was made with scenario {info['scenario']!r} as it was "
            f"then ({stored[:19]}…), and it now reads otherwise: {shown}. Nothing in {self.root} "
            "was changed; start a new run directory, or pass --rerun-changed to set this run's "
            "results aside and run it again")

    def set_aside(self) -> Path:
        """Move everything of this run, run.json included, into ``superseded-N/`` (kept,
        never deleted), so that the run starts again in an empty folder; returns it."""
        k = 1
        while (self.root / f"superseded-{k}").exists():
            k += 1
        target = self.root / f"superseded-{k}"
        target.mkdir()
        for p in sorted(self.root.iterdir()):
            if p != target and not p.name.startswith("superseded-"):
                os.replace(p, target / p.name)
        return target


# run.json's made_by keeps the last this many invocations
MADE_BY_KEPT = 50


def run_scenario(rd: RunDir) -> Any:
    """The scenario the run in ``rd`` was made with; RecordError if its file now searches
    by touch and the run did not (or the reverse): its results would mix both."""
    info = rd.read_info()
    sc = load_scenario(info["scenario"])
    rd.check_scenario(sc, info)
    if bool(info["search"]) != sc.search.enabled:
        raise RecordError(
            f"{rd.info_path}: the run was made with scenario {info['scenario']!r} "
            f"{'with' if info['search'] else 'without'} the search by touch, and the scenario "
            f"now {'searches' if sc.search.enabled else 'does not search'}; start a new run "
            "directory (nothing in this one was changed)")
    return sc


def run_of_demos_dir(out_dir: str | Path) -> RunDir:
    """The run directory a ``demos`` folder belongs to (its parent when named ``demos``)."""
    out = Path(out_dir)
    return RunDir(out.parent if out.name == "demos" else out)
