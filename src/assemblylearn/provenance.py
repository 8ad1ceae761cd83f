"""What made an artefact: the code's commit, the packages' versions, the scenario, the
command and the machine, recorded in run.json, every trial store's header, every summary
and report.

The scenario enters as it was resolved (its ``base`` chain merged, every default filled
in) and as a digest of that resolved form, so two runs compare by what they ran, not by
a scenario's name: editing ``paper.toml`` changes the digest of every run made from it.

``python -m assemblylearn.provenance --versions`` prints the versions that matter.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import json
import platform
import subprocess
import sys
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from assemblylearn.config import to_mapping

# the packages whose releases can move a figure: physics, numerics, the optimizer's models,
# the HMM
PACKAGES = ("mujoco", "numpy", "scipy", "torch", "botorch", "gpytorch", "hmmlearn")

_SOURCE = Path(__file__).resolve().parent


def versions() -> dict[str, str]:
    """Installed versions of ``PACKAGES``, this package and Python ('absent' if missing);
    read from the installed metadata, so nothing heavy is imported."""
    out = {"python": ".".join(map(str, sys.version_info[:3]))}
    for name in ("assemblylearn", *PACKAGES):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


# the CPU's vector extensions that change how floating point is computed (fused
# multiply-add, vector widths): contact-rich rollouts diverge between CPUs that differ here
SIMD_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f")


def machine() -> dict[str, Any]:
    """See ``_machine``; read once per process."""
    return copy.deepcopy(_machine())


@functools.lru_cache(maxsize=1)
def _machine() -> dict[str, Any]:
    """The machine an artefact was made on: OS and architecture, the CPU's model and its
    ``SIMD_FLAGS``. The same commit and versions give bit-identical records on one machine;
    where the rounding of the physics or the compiled loop differs (another CPU), single
    trials of a contact-rich rollout may end otherwise, so a result names its machine."""
    cpu, flags = platform.processor() or "unknown", set[str]()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and cpu in ("unknown", platform.machine()):
                cpu = value.strip()
            elif key.strip() == "flags" and not flags:
                flags = set(value.split())
    except OSError:  # not Linux: the processor string alone
        pass
    return {"system": f"{platform.system()} {platform.machine()}", "cpu": cpu,
            "simd": [f for f in SIMD_FLAGS if f in flags]}


def source_commit(source: Path = _SOURCE) -> tuple[str | None, bool]:
    """(commit, dirty) of the git checkout this package is imported from; (None, False)
    for an installed copy or where git does not answer within 5 s. ``dirty``: tracked
    files differ from the commit (what was run is not exactly that commit)."""
    def git(*args: str) -> str | None:
        try:
            res = subprocess.run(["git", "-C", str(source), *args], capture_output=True,
                                 text=True, timeout=5, check=False)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return res.stdout.strip() if res.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    if not commit:
        return None, False
    status = git("status", "--porcelain", "--untracked-files=no")
    return commit, bool(status)


def canonical_json(data: Any) -> str:
    """One text for one value: sorted keys, no spaces, floats as Python's shortest repr."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


def digest(data: Any) -> str:
    """``sha256:<hex>`` of ``data``'s canonical JSON."""
    return "sha256:" + hashlib.sha256(canonical_json(data).encode()).hexdigest()


def resolved_scenario(scenario: Any) -> dict[str, Any]:
    """A Scenario as plain data: every table and default, tuples as lists."""
    return to_mapping(scenario)


def scenario_digest(scenario: Any) -> str:
    return digest(resolved_scenario(scenario))


def scenario_changes(old: Mapping[str, Any], new: Mapping[str, Any], prefix: str = ""
                     ) -> list[str]:
    """Dotted fields whose values differ between two resolved scenarios, with both values
    (``control.stiffness_n_per_m: 2500 → 3000``); added and removed fields included."""
    out = []
    for key in sorted(set(old) | set(new)):
        where = f"{prefix}{key}"
        a, b = old.get(key, "<absent>"), new.get(key, "<absent>")
        if isinstance(a, Mapping) and isinstance(b, Mapping):
            out += scenario_changes(a, b, where + ".")
        elif a != b:
            out.append(f"{where}: {a!r} → {b!r}")
    return out


def provenance(scenario: Any = None, argv: Sequence[str] | None = None) -> dict[str, Any]:
    """What makes an artefact now: commit, dirty, versions, command line and, given a
    Scenario, its resolved form and digest."""
    commit, dirty = source_commit()
    command = list(sys.argv if argv is None else argv)
    if command:  # the program by its name, not where it is installed
        command[0] = Path(command[0]).name
    out: dict[str, Any] = {
        "commit": commit, "dirty": dirty, "versions": versions(), "command": command,
        "machine": machine(),
    }
    if scenario is not None:
        out["scenario"] = resolved_scenario(scenario)
        out["scenario_digest"] = digest(out["scenario"])
    return out


def describe(prov: Mapping[str, Any] | None) -> str:
    """One line for people: ``commit 83e3f33 (dirty), mujoco 4.0.1, ..., scenario sha256:ab12…``."""
    if not prov:
        return "provenance not recorded"
    commit = prov.get("commit")
    parts = [f"commit {commit[:7]}" + (" (dirty)" if prov.get("dirty") else "")
             if commit else "commit unknown"]
    vers = prov.get("versions", {})
    parts += [f"{k} {vers[k]}" for k in PACKAGES if k in vers]
    if prov.get("scenario_digest"):
        parts.append(f"scenario {str(prov['scenario_digest'])[:19]}")
    if isinstance(prov.get("machine"), Mapping):
        parts.append(f"on {prov['machine'].get('cpu', 'unknown')}")
    return ", ".join(parts)


def main(args: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if args is None else args)
    if args != ["--versions"]:
        print("usage: python -m assemblylearn.provenance --versions", file=sys.stderr)
        return 2
    commit, dirty = source_commit()
    for k, v in versions().items():
        print(f"{k:14s} {v}")
    print(f"{'commit':14s} {commit or 'unknown'}{' (dirty)' if dirty else ''}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
