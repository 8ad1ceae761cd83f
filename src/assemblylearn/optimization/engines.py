"""The engine registry: an optimizer by its name (``make_engine``), apart from the
interface (``optimization.engine``) so that the engines it makes import that interface and
nothing imports back."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from assemblylearn.errors import OptimizationError
from assemblylearn.optimization.bo_engine import BoEngine
from assemblylearn.optimization.cma_engine import CmaEngine
from assemblylearn.optimization.config import OPTIMIZERS
from assemblylearn.optimization.engine import Engine, RandomEngine
from assemblylearn.optimization.engine_config import BoConfig, CmaConfig, TpeConfig
from assemblylearn.optimization.space import SearchSpace
from assemblylearn.optimization.tpe_engine import TpeEngine


def make_engine(name: str, space: SearchSpace, *, seed: int = 0,
                options: BoConfig | CmaConfig | TpeConfig | None = None,
                initial: Sequence[Mapping[str, float]] = ()) -> Engine:
    """The engine called ``name`` (``bo``, ``random``, ``cma`` or ``tpe``).

    ``options`` is that engine's config section (None for its defaults); ``initial`` the
    given first trials. BoTorch, cma and optuna are imported only when their engine is made
    (each engine module imports its library inside).
    """
    if name not in OPTIMIZERS:
        raise OptimizationError(f"unknown optimizer {name!r}, expected one of {list(OPTIMIZERS)}")
    expected = {"bo": BoConfig, "cma": CmaConfig, "tpe": TpeConfig}.get(name)
    if options is not None and (expected is None or not isinstance(options, expected)):
        raise OptimizationError(f"optimizer {name!r} takes {expected.__name__ if expected else 'no'} "
                                f"options, got {type(options).__name__}")
    if name == "random":
        return RandomEngine(space, seed=seed, initial=initial)
    if name == "bo":
        return BoEngine(space, seed=seed, initial=initial,
                        options=options if isinstance(options, BoConfig) else None)
    if name == "cma":
        return CmaEngine(space, seed=seed, initial=initial,
                         options=options if isinstance(options, CmaConfig) else None)
    return TpeEngine(space, seed=seed, initial=initial,
                     options=options if isinstance(options, TpeConfig) else None)
