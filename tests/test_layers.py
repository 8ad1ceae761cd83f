"""The package's layers (docs/design.md "Packages"): an import goes down, never up.

Every ``from assemblylearn.X import`` and ``import assemblylearn.X`` in ``src/`` is read
from the syntax tree, function-local and ``TYPE_CHECKING`` imports included, so a cycle
cannot hide inside a function.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "assemblylearn"

# bottom to top; the modules at the package's root are the shared utilities under all
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors",), ("storage",), ("workers",), ("config",), ("figures",), ("provenance",),
    ("seam",),
    ("scenario",),
    ("control",),
    ("robot",),
    ("demos",),
    ("sim", "franka"),  # peers: neither imports the other
    ("skill",),
    ("learning",),
    ("optimization",),
    ("evaluation",),
    ("bench",),
    ("cli",),
)
RANK = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def _unit(module: str) -> str | None:
    """The layer unit of ``assemblylearn.a.b``: ``a`` (a package or a root module)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "assemblylearn" else None


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == "assemblylearn":  # from assemblylearn import x
                found += [(node.lineno, f"assemblylearn.{a.name}") for a in node.names]
            else:
                found.append((node.lineno, node.module))
        elif isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level:
            found.append((node.lineno, "<relative>"))
    return found


def _sources() -> list[Path]:
    return sorted(p for p in SRC.rglob("*.py") if p.name != "__init__.py" or p.parent != SRC)


def _unit_of(path: Path) -> str:
    rel = path.relative_to(SRC)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def test_every_unit_of_the_package_has_a_layer() -> None:
    units = {_unit_of(p) for p in _sources()}
    assert units <= set(RANK), f"no layer for {sorted(units - set(RANK))}: add it to LAYERS"


@pytest.mark.parametrize("path", _sources(), ids=lambda p: str(p.relative_to(SRC)))
def test_imports_go_down_the_layers(path: Path) -> None:
    me = _unit_of(path)
    up = []
    for line, module in _imports(path):
        assert module != "<relative>", f"{path.name}:{line}: relative import"
        other = _unit(module)
        if other is None or other == me:
            continue
        if RANK[other] >= RANK[me]:
            up.append(f"{path.relative_to(SRC)}:{line} ({me}) imports {module} ({other})")
    assert not up, "\n".join(up)


def test_the_checker_sees_an_import_that_goes_up(tmp_path: Path) -> None:
    f = tmp_path / "x.py"
    f.write_text("def f():\n    from assemblylearn.evaluation.campaign import run_campaign\n")
    assert (2, "assemblylearn.evaluation.campaign") in _imports(f)
    assert RANK[_unit("assemblylearn.evaluation.campaign") or ""] > RANK["sim"]


def test_no_source_file_is_over_500_lines() -> None:
    long = {str(p.relative_to(SRC)): n for p in _sources()
            if (n := len(p.read_text().splitlines())) > 500}
    assert not long, f"split these: {long}"
