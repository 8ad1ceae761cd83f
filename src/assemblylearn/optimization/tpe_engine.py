"""Tree-structured Parzen Estimator (optuna's ``TPESampler``) behind the ask/tell interface.

An in-memory optuna study driven by ``study.ask(distributions)`` / ``study.tell``, over the
unit cube of the search space, maximising J. The sampler is seeded; its random stream
advances with each ask, so resuming repeats the asks (``Engine.replay``).

optuna reports every trial on its logger at INFO level; the engine lowers optuna's
verbosity to WARNING around its own calls and restores the caller's setting afterwards.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from assemblylearn.optimization.engine import Engine
from assemblylearn.optimization.engine_config import TpeConfig
from assemblylearn.optimization.space import SearchSpace


@contextlib.contextmanager
def _quiet_optuna(optuna: Any) -> Iterator[None]:
    before = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        yield
    finally:
        optuna.logging.set_verbosity(before)


class TpeEngine(Engine):
    """Optuna TPE; ``n_startup_trials`` random points first, then (multivariate) TPE."""

    name = "tpe"
    history_determines_state = False

    def __init__(self, space: SearchSpace, *, seed: int = 0, options: TpeConfig | None = None,
                 initial: Sequence[Mapping[str, float]] = ()):
        super().__init__(space, seed=seed, initial=initial)
        import optuna

        self._optuna = optuna
        self.options = options or TpeConfig()
        with _quiet_optuna(optuna), warnings.catch_warnings():
            # optuna < 5 marks multivariate TPE experimental (ExperimentalWarning at
            # construction); the feature is what we ask for, the warning only says so
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            sampler = optuna.samplers.TPESampler(seed=self.seed,
                                                 n_startup_trials=self.options.n_startup_trials,
                                                 multivariate=self.options.multivariate)
            self._study = optuna.create_study(direction="maximize", sampler=sampler)
        self._distributions: dict[str, Any] = {f"u{i}": optuna.distributions.FloatDistribution(0.0, 1.0)
                                               for i in range(space.dim)}
        self._trial: Any = None

    @property
    def n_design(self) -> int:
        return max(self.n_given, self.options.n_startup_trials)  # the given ones count

    def _suggest(self) -> dict[str, float]:
        with _quiet_optuna(self._optuna):
            self._trial = self._study.ask(self._distributions)
        u = np.array([self._trial.params[f"u{i}"] for i in range(self.space.dim)])
        return self.space.from_unit(u)

    def _given(self, params: dict[str, float]) -> dict[str, float]:
        """A given point is enqueued, so that the study's next trial is it."""
        u = np.clip(self.space.to_unit(params), 0.0, 1.0)
        with _quiet_optuna(self._optuna):
            self._study.enqueue_trial({f"u{i}": float(v) for i, v in enumerate(u)})
            self._trial = self._study.ask(self._distributions)
        return dict(params)

    def _observe(self, params: dict[str, float], value: float) -> None:
        with _quiet_optuna(self._optuna):
            self._study.tell(self._trial, value)
        self._trial = None
