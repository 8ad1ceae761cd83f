"""The ask/tell interface every optimizer implements (the registry: ``optimization.engines``).

An engine proposes parameters (``ask``) and is told the cost J each one reached (``tell``);
it maximises J. Trials are sequential, as on a robot: one suggestion is outstanding at a
time, and ``tell`` must report that one. Given its seed an engine is deterministic: the
k-th suggestion depends only on the seed and the first k − 1 (parameters, J) pairs.

That is what resuming needs. ``replay(history)`` rebuilds an engine from a store's finished
trials so that its next suggestion is the one an uninterrupted run would have made:

* engines whose state is a function of the history alone (``bo``, ``random``: each
  suggestion is computed from the observations and a seed derived from (seed, k)) are just
  told the history;
* engines with an internal state that ``ask`` advances (``cma``, ``tpe``: populations,
  random streams) repeat every ask, check that it gives the stored parameters, then tell.

Engines work in the unit cube of the search space; the parameters they exchange are
absolute values in the space's units.

``initial`` points are given trials: the first asks return them, in order, before the
engine's own suggestions (the optimization of a skill starts with its nominal parameters,
so that the robot has measured the skill it already has). Each engine learns from them as
from its own trials, except CMA-ES, whose generations must be its own samples; it starts
its mean at the box's centre (where the insertion's nominal parameters lie; the push's lie
at the edges of its ranges).
"""

from __future__ import annotations

import abc
from collections.abc import Mapping, Sequence
from typing import ClassVar

import numpy as np

from assemblylearn.errors import OptimizationError
from assemblylearn.optimization.space import SearchSpace


def derived_seed(seed: int, *keys: int) -> int:
    """A 32-bit seed for one step of an engine, from its seed and the step's keys."""
    return int(np.random.SeedSequence([seed, *keys]).generate_state(1, dtype=np.uint32)[0])


class Engine(abc.ABC):
    """Ask/tell optimizer over ``space``, maximising; deterministic given ``seed``.

    Subclasses implement ``_suggest`` (the next point, absolute values) and ``_observe``.
    ``history_determines_state`` says whether ``_observe`` alone (without the asks) rebuilds
    the state, which lets ``replay`` skip the asks.
    """

    name: ClassVar[str]
    history_determines_state: ClassVar[bool] = False

    def __init__(self, space: SearchSpace, *, seed: int = 0,
                 initial: Sequence[Mapping[str, float]] = ()):
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise OptimizationError(f"seed must be a non-negative integer, got {seed!r}")
        self.space = space
        self.seed = int(seed)
        self._initial = [{k: float(v) for k, v in p.items()} for p in initial]
        for k, p in enumerate(self._initial):
            if not space.contains(p):
                raise OptimizationError(f"initial point {k} {p} lies outside the search space "
                                        f"{space.to_json()}")
        self._history: list[tuple[dict[str, float], float]] = []
        self._outstanding: dict[str, float] | None = None

    @property
    def n_given(self) -> int:
        """How many of the first trials are the given ``initial`` points."""
        return len(self._initial)

    @property
    def n_design(self) -> int:
        """The trials the engine spends before it learns from any (the given points and a
        space-filling design): a stopping rule waits for them."""
        return self.n_given

    @property
    def n_observations(self) -> int:
        return len(self._history)

    @property
    def history(self) -> list[tuple[dict[str, float], float]]:
        """(parameters, J) of every trial told so far, in order."""
        return [(dict(p), v) for p, v in self._history]

    def ask(self) -> dict[str, float]:
        """The next parameters to try (absolute values in the space's units)."""
        if self._outstanding is not None:
            raise OptimizationError(f"{self.name}: ask() called again before the last suggestion "
                                    "was told; trials are sequential")
        n = self.n_observations
        params = self._given(self._initial[n]) if n < self.n_given else self._suggest()
        self._outstanding = dict(params)
        return dict(params)

    def tell(self, params: Mapping[str, float], value: float) -> None:
        """Report that ``params`` (the outstanding suggestion) reached J = ``value``."""
        value = float(value)
        if not np.isfinite(value):
            raise OptimizationError(f"{self.name}: J must be finite, got {value!r}")
        values = {k: float(v) for k, v in params.items()}
        self.space.to_unit(values)  # checks the names
        if self._outstanding is not None:
            if not self.same_params(self._outstanding, values):
                raise OptimizationError(f"{self.name}: told {values}, but the outstanding suggestion "
                                        f"is {self._outstanding}")
        elif not self.history_determines_state:
            raise OptimizationError(f"{self.name}: tell() without ask(): this engine must be told "
                                    "the suggestions it made, in order")
        if self.n_observations < self.n_given:
            self._observe_given(values, value)
        else:
            self._observe(values, value)
        self._history.append((values, value))
        self._outstanding = None

    def replay(self, history: Sequence[tuple[Mapping[str, float], float]]) -> None:
        """Rebuild the state after ``history`` (parameters, J), e.g. a trial store's trials.

        Raises OptimizationError if this engine would not have suggested the stored
        parameters (the store was written by another engine, seed or library version).
        """
        if self._history or self._outstanding is not None:
            raise OptimizationError(f"{self.name}: replay() needs a fresh engine")
        for k, (params, value) in enumerate(history):
            if not self.history_determines_state:
                asked = self.ask()
                if not self.same_params(asked, params):
                    raise OptimizationError(
                        f"{self.name} (seed {self.seed}) suggests {asked} as trial {k}, but the history "
                        f"holds {dict(params)}: it was written by another engine, seed or version")
                params = asked
            self.tell(params, value)

    def is_given(self, params: Mapping[str, float]) -> bool:
        """Whether ``params`` is one of the given points. The draws of ``bo`` (its Sobol
        points) and ``random`` skip them: a simulated twin that ran the same space with the
        same engine and seed returns, as often as not, one of its design points, and the
        arm would run it twice. (CMA-ES and TPE sample around what they learned.)"""
        return any(self.space.same_point(params, g) for g in self._initial)

    def same_params(self, a: Mapping[str, float], b: Mapping[str, float]) -> bool:
        """Whether two parameter sets are the same suggestion (to 1e-9 of each range)."""
        if set(a) != set(b):
            return False
        return self.space.same_point(a, b)

    @abc.abstractmethod
    def _suggest(self) -> dict[str, float]: ...

    def _given(self, params: dict[str, float]) -> dict[str, float]:
        """Hand out a given initial point (engines with a sampler state may register it)."""
        return dict(params)

    def _observe_given(self, params: dict[str, float], value: float) -> None:
        """Learn from a given initial point's J; by default as from an own suggestion."""
        self._observe(params, value)

    @abc.abstractmethod
    def _observe(self, params: dict[str, float], value: float) -> None: ...


class RandomEngine(Engine):
    """Random search: suggestion k is uniform in the box, drawn from a stream seeded (seed, k)
    (later draws move up past any that is a given point)."""

    name = "random"
    history_determines_state = True

    def _suggest(self) -> dict[str, float]:
        k = self.n_observations - self.n_given
        drawn = (self.space.from_unit(np.random.default_rng(
            np.random.SeedSequence(self.seed, spawn_key=(j,))).random(self.space.dim))
            for j in range(k + 1 + self.n_given))
        return [p for p in drawn if not self.is_given(p)][k]

    def _observe(self, params: dict[str, float], value: float) -> None:
        """Random search learns nothing."""


class FixedEngine(Engine):
    """Hands out its given points and nothing else: the push's confirmation re-runs."""

    name = "fixed"
    history_determines_state = True

    def _suggest(self) -> dict[str, float]:
        raise OptimizationError("fixed: all given points were handed out")

    def _observe(self, params: dict[str, float], value: float) -> None:
        """Nothing to learn."""
