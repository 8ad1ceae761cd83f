"""CMA-ES (package ``cma``) behind the sequential ask/tell interface.

CMA-ES works in generations: it samples a population of λ points, and learns once all λ
are evaluated. The adapter hands the population out one point per ``ask`` and gives the
generation to ``cma`` when its last point is told. It runs in the unit cube with ``cma``'s
own ``bounds`` option ([0, 1] per variable, its boundary transformation keeps every
sample inside) and minimises −J.

``cma`` draws its samples from numpy's global random state. So that it neither depends on
nor disturbs anybody else's use of that state, every call into ``cma`` swaps in the
engine's private state (seeded with the engine's seed) and swaps the caller's back after.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from assemblylearn.errors import OptimizationError
from assemblylearn.optimization.engine import Engine
from assemblylearn.optimization.engine_config import CmaConfig
from assemblylearn.optimization.space import SearchSpace


class CmaEngine(Engine):
    """CMA-ES with popsize λ (default 4 + ⌊3 ln d⌋), mean at the box centre, σ₀ a fraction
    of each range. Needs at least 2 variables (``cma`` does not do 1-D)."""

    name = "cma"
    history_determines_state = False

    def __init__(self, space: SearchSpace, *, seed: int = 0, options: CmaConfig | None = None,
                 initial: Sequence[Mapping[str, float]] = ()):
        super().__init__(space, seed=seed, initial=initial)
        if space.dim < 2:
            raise OptimizationError("cma: CMA-ES needs at least 2 search variables")
        import cma

        self.options = options or CmaConfig()
        self._np_state: dict[str, Any] = np.random.RandomState(self.seed).get_state(legacy=False)
        opts: dict[str, Any] = {"bounds": [0.0, 1.0], "verbose": -9, "verb_log": 0, "verb_disp": 0,
                                # NaN: cma must not reseed numpy's global state (it would use
                                # time for seed 0); the private state is seeded above
                                "seed": float("nan")}
        if self.options.popsize is not None:
            opts["popsize"] = self.options.popsize
        with self._private_numpy_state():
            self._es = cma.CMAEvolutionStrategy(np.full(space.dim, 0.5), self.options.sigma0, opts)
        self._population: list[np.ndarray] = []  # asked by cma, not yet handed out
        self._generation: list[np.ndarray] = []  # handed out, in order
        self._values: list[float] = []  # J of the handed-out points told so far

    @property
    def popsize(self) -> int:
        return int(self._es.popsize)

    @contextlib.contextmanager
    def _private_numpy_state(self) -> Iterator[None]:
        # the legacy global state is what cma samples from: it is swapped, never seeded
        outer = np.random.get_state(legacy=False)  # noqa: NPY002
        np.random.set_state(self._np_state)  # noqa: NPY002
        try:
            yield
        finally:
            self._np_state = np.random.get_state(legacy=False)  # noqa: NPY002
            np.random.set_state(outer)  # noqa: NPY002

    def _suggest(self) -> dict[str, float]:
        if not self._population and not self._generation:
            with self._private_numpy_state():
                self._population = [np.asarray(x, dtype=float) for x in self._es.ask()]
        u = self._population.pop(0)
        self._generation.append(u)
        return self.space.from_unit(u)

    def _observe_given(self, params: dict[str, float], value: float) -> None:
        """A given point is not one of cma's samples: its generations stay its own."""

    def _observe(self, params: dict[str, float], value: float) -> None:
        self._values.append(value)
        if len(self._values) == len(self._generation) and not self._population:
            with self._private_numpy_state():
                self._es.tell(self._generation, [-v for v in self._values])
            self._generation, self._values = [], []
