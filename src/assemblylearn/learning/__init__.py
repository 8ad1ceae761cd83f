"""Learning the nominal skill from demonstrations (paper §III).

Per Cartesian DoF: sub-intervals and STFT features (``features``), an LBG codebook
(``lbg``), a discrete HMM (``hmm``) and a selection rule (``selection``); then the six
selected DoFs are recomposed and smoothed (``smoothing``). ``learner`` runs the chain,
``config`` holds its hyperparameters, ``plot`` draws the paper's Fig. 3, ``synthetic``
makes demonstration sets with a known flaw to validate it.
"""

from assemblylearn.learning.config import LearningConfig, load_learning_config
from assemblylearn.learning.learner import SkillLearning, SubtaskLearning, learn_skill, learn_subtask

__all__ = ["LearningConfig", "SkillLearning", "SubtaskLearning", "learn_skill", "learn_subtask",
           "load_learning_config"]
