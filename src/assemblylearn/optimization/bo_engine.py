"""Bayesian optimization with BoTorch behind the ask/tell interface.

The model is a ``SingleTaskGP`` (BoTorch's default covariance: an RBF kernel with
dimension-scaled log-normal lengthscale priors, and a learned homoskedastic noise) on the
search space mapped to the unit cube, with a ``Standardize`` outcome transform; its
hyperparameters are fitted by ``fit_gpytorch_mll``.
The first ``n_initial`` points are a scrambled Sobol sequence, and so are the points after
them as long as every trial has failed (J at or below ``penalty_level``: a flat penalty
plateau holds nothing to model); after that each point maximises
qLogNoisyExpectedImprovement (q = 1, the noisy trials' best is not known exactly)
with ``optimize_acqf``'s multi-start L-BFGS-B. Everything is float64.

Determinism: suggestion k is a function of the seed and the first k observations only.
Each suggestion runs with torch's global generator forked (``torch.random.fork_rng``) and
seeded from (seed, k), so the caller's torch random state is left as it was, and with torch
on one thread, so that results do not depend on the process's thread count. Resuming an
optimization therefore just tells a fresh engine the stored history.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from assemblylearn.optimization.engine import Engine, derived_seed
from assemblylearn.optimization.engine_config import BoConfig
from assemblylearn.optimization.space import SearchSpace


@contextlib.contextmanager
def _expected_import_warnings() -> Iterator[None]:
    """GPyTorch and linear_operator decorate functions with ``torch.jit.script`` at import,
    which torch ≥ 2.10 deprecates with a DeprecationWarning: not ours to fix, and it says
    nothing about the results."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*torch\.jit\.script.* is deprecated",
                                category=DeprecationWarning)
        warnings.filterwarnings("ignore", message=r".*torch\.jit\.script_if_tracing.* is deprecated",
                                category=DeprecationWarning)
        yield


def _import_botorch() -> dict[str, Any]:
    """BoTorch's pieces, imported on first use (torch takes seconds to import)."""
    with _expected_import_warnings():
        import torch
        from botorch.acquisition.logei import qLogNoisyExpectedImprovement
        from botorch.exceptions.errors import ModelFittingError
        from botorch.exceptions.warnings import BadInitialCandidatesWarning, OptimizationWarning
        from botorch.fit import fit_gpytorch_mll
        from botorch.models import SingleTaskGP
        from botorch.models.transforms.outcome import Standardize
        from botorch.optim import optimize_acqf
        from botorch.sampling.normal import SobolQMCNormalSampler
        from gpytorch.mlls import ExactMarginalLogLikelihood
        from linear_operator.utils.warnings import NumericalWarning
    return dict(torch=torch, qLogNoisyExpectedImprovement=qLogNoisyExpectedImprovement,
                ModelFittingError=ModelFittingError, fit_gpytorch_mll=fit_gpytorch_mll,
                SingleTaskGP=SingleTaskGP, Standardize=Standardize, optimize_acqf=optimize_acqf,
                SobolQMCNormalSampler=SobolQMCNormalSampler,
                ExactMarginalLogLikelihood=ExactMarginalLogLikelihood,
                OptimizationWarning=OptimizationWarning,
                BadInitialCandidatesWarning=BadInitialCandidatesWarning,
                NumericalWarning=NumericalWarning)


@contextlib.contextmanager
def seeded_torch(torch: Any, seed: int) -> Iterator[None]:
    """torch's global generator forked and seeded with ``seed``, and one thread; both as
    they were afterwards."""
    threads = torch.get_num_threads()
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        torch.set_num_threads(1)
        try:
            yield
        finally:
            torch.set_num_threads(threads)


def fit_gp(bt: dict[str, Any], train_x: Any, train_y: Any, *,
           min_lengthscale: float | None = None) -> Any | None:
    """A ``SingleTaskGP`` on ``train_x`` (n, d) in the unit cube and ``train_y`` (n, 1), with
    ``Standardize`` and fitted hyperparameters; None if the fit failed.

    min_lengthscale: a floor on the kernel's lengthscales (unit-cube units) instead of
    GPyTorch's 0.025.
    """
    gp = bt["SingleTaskGP"](train_x, train_y, outcome_transform=bt["Standardize"](m=1))
    if min_lengthscale is not None:
        from gpytorch.constraints import GreaterThan

        kernel = gp.covar_module
        kernel = getattr(kernel, "base_kernel", kernel)  # ScaleKernel in older BoTorch
        kernel.register_constraint("raw_lengthscale", GreaterThan(min_lengthscale))
    mll = bt["ExactMarginalLogLikelihood"](gp.likelihood, gp)
    with warnings.catch_warnings():
        # the L-BFGS fit may stop at its iteration limit, and the Cholesky factor may
        # need jitter on near-duplicate points: both still give a usable model
        warnings.simplefilter("ignore", bt["OptimizationWarning"])
        warnings.simplefilter("ignore", bt["NumericalWarning"])
        try:
            bt["fit_gpytorch_mll"](mll)
        except bt["ModelFittingError"]:
            return None
    return gp


class BoEngine(Engine):
    """GP + qLogNEI in the unit cube; Sobol start. See the module docstring.

    n_initial_: Sobol points before the first GP suggestion.
    n_sobol_fallbacks_: GP suggestions replaced by the next Sobol point because no model
        could be fitted (all J equal, or the fit failed).
    n_plateau_suggestions_: Sobol points taken after the initial design because every J so
        far was at or below ``options.penalty_level`` (all trials failed).
    """

    name = "bo"
    history_determines_state = True

    def __init__(self, space: SearchSpace, *, seed: int = 0, options: BoConfig | None = None,
                 initial: Sequence[Mapping[str, float]] = ()):
        super().__init__(space, seed=seed, initial=initial)
        self.options = options or BoConfig()
        self.n_initial_ = self.options.n_initial or 2 * space.dim + 1
        self.n_sobol_fallbacks_ = 0
        self.n_plateau_suggestions_ = 0
        self._bt = _import_botorch()

    @property
    def n_design(self) -> int:
        return self.n_given + self.n_initial_

    def _sobol_point(self, k: int) -> np.ndarray:
        """Point k of the scrambled Sobol sequence seeded with the engine's seed, less the
        points that are given ones (``Engine.is_given``), shape (d,)."""
        torch = self._bt["torch"]
        sobol = torch.quasirandom.SobolEngine(self.space.dim, scramble=True, seed=self.seed)
        drawn = sobol.draw(k + 1 + self.n_given, dtype=torch.float64).numpy()
        return [u for u in drawn if not self.is_given(self.space.from_unit(u))][k]

    def _suggest(self) -> dict[str, float]:
        n = self.n_observations
        k = n - self.n_given  # the Sobol design follows the given points
        if k < self.n_initial_:
            return self.space.from_unit(self._sobol_point(k))
        y = np.array([v for _, v in self._history])
        level = self.options.penalty_level
        if level is not None and float(np.max(y)) <= level:
            # every trial so far failed: the J are penalties plus noise, with nothing for a
            # model to find; a GP fitted to them explains the noise as signal and expected
            # improvement then keeps sampling next to the luckiest failures. The Sobol
            # sequence goes on covering the box instead, until a first trial succeeds.
            self.n_plateau_suggestions_ += 1
            return self.space.from_unit(self._sobol_point(k))
        if np.ptp(y) <= 1e-12 * max(1.0, float(np.max(np.abs(y)))):
            # all J equal: Standardize would divide by zero and the GP holds no information
            self.n_sobol_fallbacks_ += 1
            return self.space.from_unit(self._sobol_point(k))
        u = self._gp_candidate(n)
        if u is None:
            self.n_sobol_fallbacks_ += 1
            return self.space.from_unit(self._sobol_point(k))
        return self.space.from_unit(u)

    def _observe(self, params: dict[str, float], value: float) -> None:
        """The model is refitted from the whole history at each suggestion."""

    def _gp_candidate(self, n: int) -> np.ndarray | None:
        """The qLogNEI maximiser in the unit cube, shape (d,), or None to use Sobol."""
        bt = self._bt
        torch = bt["torch"]
        step_seed = derived_seed(self.seed, n)
        x = np.array([self.space.to_unit(p) for p, _ in self._history])  # (n, d)
        y = np.array([[v] for _, v in self._history])  # (n, 1)
        with seeded_torch(torch, step_seed):
            train_x = torch.tensor(x, dtype=torch.float64)  # (n, d)
            train_y = torch.tensor(y, dtype=torch.float64)  # (n, 1)
            gp = fit_gp(bt, train_x, train_y)
            if gp is None:
                return None
            sampler = bt["SobolQMCNormalSampler"](sample_shape=torch.Size([self.options.mc_samples]),
                                                  seed=step_seed)
            with warnings.catch_warnings():
                # pruning the baseline evaluates the posterior there: near-duplicate trials
                # may need jitter on its Cholesky factor
                warnings.simplefilter("ignore", bt["NumericalWarning"])
                acq = bt["qLogNoisyExpectedImprovement"](model=gp, X_baseline=train_x,
                                                         sampler=sampler, prune_baseline=True)
            bounds = torch.stack([torch.zeros(self.space.dim, dtype=torch.float64),
                                  torch.ones(self.space.dim, dtype=torch.float64)])  # (2, d)
            with warnings.catch_warnings():
                # on a flat penalty plateau many raw samples score alike (BadInitialCandidates)
                # and L-BFGS-B ends some restarts abnormally (OptimizationWarning; optimize_acqf
                # then retries from new starting points and says so with a RuntimeWarning);
                # the best restart is still a valid maximiser of the acquisition
                warnings.simplefilter("ignore", bt["BadInitialCandidatesWarning"])
                warnings.simplefilter("ignore", bt["OptimizationWarning"])
                warnings.simplefilter("ignore", bt["NumericalWarning"])
                warnings.filterwarnings("ignore", message="Optimization failed", category=RuntimeWarning)
                cand, _ = bt["optimize_acqf"](acq, bounds=bounds, q=1, num_restarts=self.options.num_restarts,
                                              raw_samples=self.options.raw_samples)  # (1, d)
        u = cand.detach().numpy().reshape(-1)
        return u if np.all(np.isfinite(u)) else None
