"""The run directory: one folder holding every artefact of a run, per subject ID.

``RUN/run.json`` (scenario and seed), ``RUN/demos/subject-ID.h5``, ``RUN/skill-ID.h5``,
``RUN/optimization/ID/``, ``RUN/execution/ID/``, ``RUN/report/``. Any stage can be re-run
or resumed from the files of the stage before.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from assemblylearn.errors import RecordError
from assemblylearn.storage import temp_beside

# run.json files written before the search by touch existed ran without it
ASSUMED_INFO = {"search": False}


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

    def write_info(self, info: dict[str, Any], identity: tuple[str, ...] = ("scenario", "seed")
                   ) -> None:
        """Write run.json atomically; an existing one must agree on the ``identity`` keys
        it holds (what the stored results depend on; absent keys read as ``ASSUMED_INFO``)."""
        if self.info_path.exists():
            old = self.read_info()
            clash = {k: (old.get(k), v) for k, v in info.items()
                     if k in identity and k in old and old.get(k) != v}
            if clash:
                raise RecordError(f"{self.info_path}: this run directory belongs to another "
                                  f"run ({clash}, as (stored, given))")
        self.root.mkdir(parents=True, exist_ok=True)
        fd, tmp = temp_beside(self.info_path)
        with os.fdopen(fd, "w") as fh:
            json.dump(info, fh, indent=2, sort_keys=True)
        os.replace(tmp, self.info_path)


def run_scenario(rd: RunDir) -> Any:
    """The scenario the run in ``rd`` was made with; RecordError if its file now searches
    by touch and the run did not (or the reverse): its results would mix both."""
    from assemblylearn.sim.scenario import load_scenario

    info = rd.read_info()
    sc = load_scenario(info["scenario"])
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
