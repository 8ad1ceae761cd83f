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


# --------------------------------------------------------------- function-local imports
# libraries slow to import or not always installed: a module may import one inside a
# function so that importing the module does not load it (the CLI's --help, the real arm's
# path where MuJoCo is absent, BoTorch only for the engine that needs it)
HEAVY = frozenset({
    "botorch", "cma", "coacd", "franky_sim", "gpytorch", "h5py", "hmmlearn", "imageio",
    "linear_operator", "matplotlib", "mujoco", "optuna", "pylibfranka", "ray", "rich",
    "manifold3d", "rosbags", "scipy", "sklearn", "torch", "trimesh", "typer"})


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in SRC.rglob("*.py")}


def _imported(node: ast.Import | ast.ImportFrom) -> list[str]:
    """The modules a statement imports (``from package import submodule`` included)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    base = node.module or ""
    subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in MODULES]
    return [base, *subs]


def _module_level_imports(tree: ast.Module) -> list[str]:
    """What importing the module imports: its top-level statements, into ``if``/``try``
    blocks, ``if TYPE_CHECKING:`` left out."""
    found: list[str] = []

    def visit(body: list[ast.stmt]) -> None:
        for s in body:
            if isinstance(s, ast.Import | ast.ImportFrom):
                found.extend(_imported(s))
            elif isinstance(s, ast.If):
                if "TYPE_CHECKING" not in ast.unparse(s.test):
                    visit(s.body)
                    visit(s.orelse)
            elif isinstance(s, ast.Try):
                for block in (s.body, s.orelse, s.finalbody, *(h.body for h in s.handlers)):
                    visit(block)

    visit(tree.body)
    return found


TREES = {m: ast.parse(p.read_text(), filename=str(p)) for m, p in MODULES.items()}
TOP = {m: _module_level_imports(t) for m, t in TREES.items()}


def _packages(module: str) -> list[str]:
    parts = module.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def _loads(module: str, *, packages: bool) -> tuple[set[str], set[str]]:
    """The package's modules and the heavy libraries that importing ``module`` loads;
    with ``packages``, the packages' ``__init__`` each import runs too."""
    seen: set[str] = set()
    heavy: set[str] = set()
    todo = [module, *(_packages(module) if packages else [])]
    while todo:
        m = todo.pop()
        if m in seen or m not in MODULES:
            continue
        seen.add(m)
        for name in TOP[m]:
            root = name.split(".")[0]
            if root != "assemblylearn":
                heavy |= {root} & HEAVY
                continue
            target = name if name in MODULES else name.rsplit(".", 1)[0]
            todo += [target, *(_packages(target) if packages else [])]
    return seen, heavy


def _needless_local_imports(trees: dict[str, ast.Module]) -> list[str]:
    needless = []
    for m, tree in trees.items():
        _, mine = _loads(m, packages=True)
        for fn in ast.walk(tree):
            if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            for node in ast.walk(fn):
                if not isinstance(node, ast.Import | ast.ImportFrom):
                    continue
                names = _imported(node)
                # each name of `import a, b` on its own; `from pkg import sub`: the submodules
                for name in names[1:] or names if isinstance(node, ast.ImportFrom) else names:
                    if name.split(".")[0] == "assemblylearn":
                        target = name if name in MODULES else name.rsplit(".", 1)[0]
                        cycle = m in _loads(target, packages=False)[0]
                        needed = cycle or bool(_loads(target, packages=True)[1] - mine)
                    else:
                        needed = name.split(".")[0] in HEAVY - mine
                    if not needed:
                        needless.append(f"{m}:{node.lineno} {name}")
    return needless


def test_a_function_local_import_breaks_a_cycle_or_defers_a_heavy_library() -> None:
    """An import inside a function hides what a module depends on; it is there only if the
    module-level import would close a cycle or load a library (``HEAVY``) the module does
    not load already."""
    needless = _needless_local_imports(TREES)
    assert not needless, "import these at the module's top:\n" + "\n".join(needless)


def test_the_local_import_checker_sees_a_needless_one() -> None:
    tree = ast.parse("import json\n\ndef f():\n    import os\n    import mujoco, re\n"
                     "    from assemblylearn.seam.plan import SUBTASKS\n"
                     "    from assemblylearn.sim.cells import SimCell\n")
    assert _module_level_imports(tree) == ["json"]
    # in the scenario package, which loads no MuJoCo: the standard library and a light
    # module of the package are needless inside a function, MuJoCo and the simulator not
    assert _needless_local_imports({"assemblylearn.scenario.x": tree}) == [
        "assemblylearn.scenario.x:4 os", "assemblylearn.scenario.x:5 re",
        "assemblylearn.scenario.x:6 assemblylearn.seam.plan"]
    assert "assemblylearn.sim.simulator" in _loads("assemblylearn.sim.cells", packages=False)[0]
    assert "mujoco" in _loads("assemblylearn.sim.cells", packages=True)[1]
    assert "mujoco" not in _loads("assemblylearn.franka.cells", packages=True)[1]
