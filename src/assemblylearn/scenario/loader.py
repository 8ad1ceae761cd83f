"""Scenarios: a named TOML file that fixes the scene, the layouts and every default.

Scenario files live in ``assemblylearn/scenarios/*.toml``; ``load_scenario`` takes a
name (``paper``) or a path to a TOML file of the same tables. A file may start from
another scenario with ``base = "NAME"`` (a packaged name, or a path relative to the file)
and state only what differs: its tables are merged over the base's, key by key. Unknown
keys and bad values are errors that name the file and the dotted field.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from assemblylearn.config import OMIT_IF_NONE, from_mapping, merged, read_toml, require
from assemblylearn.errors import ConfigError
from assemblylearn.scenario.control import ImpedanceConfig
from assemblylearn.scenario.layout import Layout, LayoutSampling
from assemblylearn.scenario.monitors import MonitorConfig
from assemblylearn.scenario.scene import GearboxConfig
from assemblylearn.scenario.search import SearchConfig
from assemblylearn.scenario.sim import MismatchConfig, SimConfig
from assemblylearn.scenario.task import InsertionConfig, PartConfig, PartsConfig, TaskConfig
from assemblylearn.scenario.trial import ScriptedTrialConfig


@dataclass(frozen=True, kw_only=True)
class ProtocolConfig:
    """How parts are re-placed before autonomous work (docs/design.md "Protocol", step 4).

    placement_error_*: drawn once per subject, uniform within ±; the robot is not told.
    jitter_*: added per repetition (and per optimization trial), normal with this sd.
    Each repetition also finds the installed gear at a new tooth phase, U(±half a pitch).
    """

    placement_error_xy_m: float = 0.003
    placement_error_psi_deg: float = 1.5
    jitter_xy_m: float = 0.0002
    jitter_psi_deg: float = 0.1

    def __post_init__(self) -> None:
        for name in ("placement_error_xy_m", "placement_error_psi_deg", "jitter_xy_m",
                     "jitter_psi_deg"):
            require(getattr(self, name) >= 0, f"protocol.{name} must be >= 0")


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One scenario file: ``[scene.*]``, ``[layout]``, ``[mismatch]``, ``[control]``,
    ``[monitors]``, ``[trial]`` and ``[protocol]`` tables, all optional (defaults are
    docs/design.md's)."""

    name: str = "paper"
    description: str = ""
    tcp_offset_m: float = 0.11
    # where subjects teach: "sampled" (each subject at a layout drawn from [layout]) or
    # "nominal" (all at the nominal layout; execution then happens elsewhere)
    teach_layout: str = "sampled"
    robot: str = "panda"
    scene: GearboxConfig = field(default_factory=GearboxConfig)
    layout: LayoutSampling = field(default_factory=LayoutSampling)
    mismatch: MismatchConfig = field(default_factory=MismatchConfig)
    control: ImpedanceConfig = field(default_factory=ImpedanceConfig)
    monitors: MonitorConfig = field(default_factory=MonitorConfig)
    trial: ScriptedTrialConfig = field(default_factory=ScriptedTrialConfig)
    protocol: ProtocolConfig = field(default_factory=ProtocolConfig)
    # the insertion as a search by touch (skill.search); off: the paper's insertion
    search: SearchConfig = field(default_factory=SearchConfig)
    # overrides of the optimization's config (its [optimization] table), kept as given:
    # the simulated cell does not know the optimizer; the campaign applies them
    optimization: dict[str, Any] = field(default_factory=dict)
    # a task of the user's parts (scenario.task): its meshes and insertion; None for the
    # gearbox of [scene.*]
    parts: PartsConfig | None = field(default=None, metadata={OMIT_IF_NONE: True})
    insertion: InsertionConfig | None = field(default=None, metadata={OMIT_IF_NONE: True})

    def __post_init__(self) -> None:
        require((self.parts is None) == (self.insertion is None),
                "a task needs both [parts] and [insertion] (or neither, for the gearbox)")
        if self.search.capture_radius_m != self.scene.capture_radius_m:  # one definition
            object.__setattr__(self, "search", dataclasses.replace(
                self.search, capture_radius_m=self.scene.capture_radius_m))
        require(self.robot in ("panda", "fr3"),
                f"robot must be 'panda' or 'fr3', got {self.robot!r}")
        require(self.teach_layout in ("sampled", "nominal"),
                f"teach_layout must be 'sampled' or 'nominal', got {self.teach_layout!r}")
        require(0.05 <= self.tcp_offset_m <= 0.3,
                f"tcp_offset_m must be in [0.05, 0.3], got {self.tcp_offset_m}")

    @property
    def is_mesh_task(self) -> bool:
        return self.parts is not None

    def task_config(self) -> TaskConfig | None:
        if self.parts is None or self.insertion is None:
            return None
        return TaskConfig(name=self.name, parts=self.parts, insertion=self.insertion)

    @property
    def tooth_pitch_rad(self) -> float:
        """The period the tooth phases are drawn in: a task partner's, or the gears'
        (a task without a toothed partner draws them as the gearbox does; nothing turns)."""
        partner = None if self.parts is None else self.parts.partner
        if partner is not None and partner.period_deg > 0:
            return partner.period_rad
        return self.scene.gear.pitch_angle_rad

    def sim_config(self) -> SimConfig:
        return SimConfig(task=self.task_config(), scene=self.scene, mismatch=self.mismatch,
                         control=self.control,
                         monitors=self.monitors, tcp_offset_m=self.tcp_offset_m,
                         robot=self.robot)

    def with_tooth_model(self, tooth_model: str) -> Scenario:
        """This scenario with the gears' teeth modelled as ``tooth_model`` (scene.TOOTH_MODELS)."""
        gear = dataclasses.replace(self.scene.gear, tooth_model=tooth_model)
        return dataclasses.replace(self, scene=dataclasses.replace(self.scene, gear=gear))

    def uncertainty(self) -> str:
        """What the robot does not know about where the parts are at execution, in words
        (the report states it beside every rate)."""
        pr, lay = self.protocol, self.layout
        jitter = (f"per repetition N(0, {1e3 * pr.jitter_xy_m:g} mm) / N(0, {pr.jitter_psi_deg:g}°)")
        if self.teach_layout == "nominal":
            return (f"taught at the nominal layout, executed at a layout drawn "
                    f"±{1e3 * lay.spread_xy_m:g} mm / ±{lay.spread_psi_deg:g}° away; {jitter}")
        return (f"taught at a layout drawn ±{1e3 * lay.spread_xy_m:g} mm / "
                f"±{lay.spread_psi_deg:g}°, parts re-placed ±{1e3 * pr.placement_error_xy_m:g} mm / "
                f"±{pr.placement_error_psi_deg:g}° after teaching; {jitter}")

    def sample_layout(self, seed: int) -> Layout:
        return self.layout.sample(seed, pitch_rad=self.tooth_pitch_rad)

    def teaching_layout(self, seed: int, subject: int) -> Layout:
        """Where subject number ``subject`` of a run seeded ``seed`` teaches."""
        if self.teach_layout == "nominal":
            return self.layout.nominal()
        return self._subject_layout(seed, subject)

    def _subject_layout(self, seed: int, subject: int) -> Layout:
        layout_seed = int(np.random.SeedSequence([seed, subject, 0x7EAC]).generate_state(1)[0])
        return self.sample_layout(layout_seed)

    def execution_layout(self, seed: int, subject: int, repetition: int) -> Layout:
        """Where the parts really are for repetition ``repetition`` of autonomous work.

        ``sampled`` teaching: the taught layout plus the subject's placement error;
        ``nominal`` teaching (the relocated scenario): the subject's sampled layout, far
        from where it was taught. Both plus the repetition's jitter and tooth phase.
        """
        pr = self.protocol
        if self.teach_layout == "nominal":
            base = self._subject_layout(seed, subject)
        else:
            rng = np.random.default_rng(np.random.SeedSequence([seed, subject, 0x91AC]))
            dx, dy = rng.uniform(-pr.placement_error_xy_m, pr.placement_error_xy_m, size=2)
            dpsi = math.radians(pr.placement_error_psi_deg) * rng.uniform(-1, 1)
            base = self.teaching_layout(seed, subject).shifted(float(dx), float(dy), dpsi)
        rng = np.random.default_rng(np.random.SeedSequence([seed, subject, repetition, 0x3177]))
        jx, jy = rng.normal(0, pr.jitter_xy_m, size=2)
        jpsi = math.radians(rng.normal(0, pr.jitter_psi_deg))
        pitch = self.tooth_pitch_rad
        return Layout(x_m=base.x_m + float(jx), y_m=base.y_m + float(jy),
                      psi_rad=base.psi_rad + jpsi,
                      tooth_phase_rad=float(rng.uniform(-pitch / 2, pitch / 2)))


def scenario_names() -> list[str]:
    root = resources.files("assemblylearn") / "scenarios"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def _scenario_path(name_or_path: str | Path) -> Path | None:
    """A scenario file's path, or None for a packaged name (a folder of that name in the
    working directory, such as a run directory called ``relocated``, is not a scenario)."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.is_file():
        return p
    return None


def _raw_scenario(name_or_path: str | Path, seen: tuple[str, ...] = ()) -> tuple[dict[str, Any], str]:
    """The scenario's tables with its ``base`` chain merged in, and the file it came from."""
    p = _scenario_path(name_or_path)
    if p is None:
        names = scenario_names()
        if str(name_or_path) not in names:
            raise ConfigError(f"unknown scenario {str(name_or_path)!r}; "
                              f"expected one of {names} or a path to a .toml file")
        res = resources.files("assemblylearn") / "scenarios" / f"{name_or_path}.toml"
        with resources.as_file(res) as path:
            data, source = read_toml(path), str(path)
        here: Path | None = None
    else:
        data, source, here = read_toml(p), str(p), p.parent
    _anchor_meshes(data, source, Path(source).parent)
    base = data.pop("base", None)
    if base is None:
        return data, source
    if not isinstance(base, str) or not base:
        raise ConfigError(f"{source}: 'base' must be a scenario name or a path, got {base!r}")
    # a file's base may be a file beside it; a packaged scenario's base is a packaged name
    key = (str(Path(here, base)) if here is not None and _scenario_path(Path(here, base))
           else base)
    if key in seen:
        raise ConfigError(f"{source}: 'base' {base!r} leads back to itself")
    parent, _ = _raw_scenario(key, (*seen, key))
    return merged(parent, data), source


PART_TABLES = ("held", "fixed", "partner")


def _anchor_meshes(data: dict[str, Any], source: str, folder: Path) -> None:
    """Each mesh path a file names, made absolute from that file's folder (a base's meshes
    lie beside the base)."""
    parts = data.get("parts")
    if not isinstance(parts, dict):
        return
    for name in PART_TABLES:
        part = parts.get(name)
        if isinstance(part, dict) and isinstance(part.get("mesh"), str) and part["mesh"]:
            path = Path(part["mesh"])
            part["mesh"] = str(path if path.is_absolute() else (folder / path).resolve())


P = TypeVar("P", bound=PartConfig)


def _mesh_part(part: P, where: str, source: str) -> P:
    """``part`` with its mesh named by file name beside ``source_dir`` and its content hash:
    the hash, not the machine's path, is what a result's digest carries."""
    path = Path(part.mesh)
    try:
        sha = hashlib.sha256(path.read_bytes()).hexdigest()
    except FileNotFoundError:
        raise ConfigError(f"{source}: '{where}.mesh': no such file {path}") from None
    except IsADirectoryError:
        raise ConfigError(f"{source}: '{where}.mesh': {path} is a directory, expected an "
                          f"OBJ or STL file") from None
    if part.mesh_sha256 and part.mesh_sha256 != sha:
        raise ConfigError(f"{source}: '{where}.mesh_sha256' is {part.mesh_sha256[:12]}…, but "
                          f"{path} hashes to {sha[:12]}…: the mesh changed")
    return dataclasses.replace(part, mesh=path.name, source_dir=str(path.parent),
                               mesh_sha256=sha)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """The scenario called ``name_or_path`` (a packaged name or a TOML file's path)."""
    data, source = _raw_scenario(name_or_path)
    scenario = from_mapping(Scenario, data, source=source)
    if scenario.parts is None:
        return scenario
    parts = scenario.parts
    held = _mesh_part(parts.held, "parts.held", source)
    fixed = _mesh_part(parts.fixed, "parts.fixed", source)
    partner = (None if parts.partner is None
               else _mesh_part(parts.partner, "parts.partner", source))
    return dataclasses.replace(scenario, parts=PartsConfig(held=held, fixed=fixed,
                                                           partner=partner))
