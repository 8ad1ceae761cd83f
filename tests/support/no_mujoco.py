"""Run ``assemblylearn`` with MuJoCo unimportable: ``python -m tests.support.no_mujoco ARGS``.

An import hook refuses ``mujoco`` and its submodules, as on a robot's computer where it was
never installed; anything that reaches for it fails with ImportError naming it. The command
line then runs as ``assemblylearn ARGS``.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import runpy
import sys
from collections.abc import Sequence
from types import ModuleType


class NoMujoco(importlib.abc.MetaPathFinder):
    def find_spec(self, name: str, path: Sequence[str] | None = None,
                  target: ModuleType | None = None) -> importlib.machinery.ModuleSpec | None:
        if name == "mujoco" or name.startswith("mujoco."):
            raise ImportError(f"{name} is not importable here (blocked)", name=name)
        return None


def main() -> None:
    assert "mujoco" not in sys.modules
    sys.meta_path.insert(0, NoMujoco())
    sys.argv = ["assemblylearn", *sys.argv[1:]]
    runpy.run_module("assemblylearn.cli.app", run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
