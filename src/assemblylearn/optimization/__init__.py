"""Task optimization (paper §IV, §V-C/D): search spaces, costs, engines, trial store, loop.

Nothing here knows which backend runs a trial: the loop calls an objective
``params -> TrialOutcome``. BoTorch, cma and optuna are imported only when their engine
is made (``make_engine``).
"""

from assemblylearn.optimization.config import (
    OPTIMIZERS,
    OptimizationConfig,
    PushConfig,
    Stage1Config,
    Stage2Config,
    config_digest,
    load_optimization_config,
)
from assemblylearn.optimization.cost_config import InsertionCostConfig, PushCostConfig
from assemblylearn.optimization.costs import (
    ROBOT_FAILURES,
    CostResult,
    failure_penalty,
    insertion_cost,
    pushing_cost,
    robot_failure,
)
from assemblylearn.optimization.engine import Engine, RandomEngine
from assemblylearn.optimization.engine_config import BoConfig, CmaConfig, TpeConfig
from assemblylearn.optimization.engines import make_engine
from assemblylearn.optimization.loop import LoopProgress, OptimizationResult, run_optimization
from assemblylearn.optimization.space import (
    Parameter,
    SearchSpace,
    insertion_stage1_space,
    insertion_stage2_space,
    pushing_space,
    stiffness_from_params,
)
from assemblylearn.optimization.store import StoreHeader, StoreSnapshot, TrialStore
from assemblylearn.optimization.trial import TrialEntry, TrialOutcome, outcome_from_record

__all__ = [
    "OPTIMIZERS",
    "ROBOT_FAILURES",
    "BoConfig",
    "CmaConfig",
    "CostResult",
    "Engine",
    "InsertionCostConfig",
    "LoopProgress",
    "OptimizationConfig",
    "OptimizationResult",
    "Parameter",
    "PushConfig",
    "PushCostConfig",
    "RandomEngine",
    "SearchSpace",
    "Stage1Config",
    "Stage2Config",
    "StoreHeader",
    "StoreSnapshot",
    "TpeConfig",
    "TrialEntry",
    "TrialOutcome",
    "TrialStore",
    "config_digest",
    "failure_penalty",
    "insertion_cost",
    "insertion_stage1_space",
    "insertion_stage2_space",
    "load_optimization_config",
    "make_engine",
    "outcome_from_record",
    "pushing_cost",
    "pushing_space",
    "robot_failure",
    "run_optimization",
    "stiffness_from_params",
]
