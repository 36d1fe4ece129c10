"""sb3-continuing: Soft Actor-Critic without episode terminations and without time-based resets.

>>> from sb3_continuing import ContinuingSAC, make_env
>>> model = ContinuingSAC("MlpPolicy", make_env("ContinuingReacher-noreset"))
"""

from sb3_continuing import _moved  # noqa: F401  the module names before the rooms still import
from sb3_continuing.common.step_metrics import ContinuingMetricsCallback
from sb3_continuing.interventions.hooks import PAPER_SETTINGS, paper_setting
from sb3_continuing.population.population import ContinuingSACPopulation
from sb3_continuing.runs.evaluation import DeployedEvalCallback, evaluate_continuing
from sb3_continuing.sac.callbacks import AlphaToggleCallback, NetworkResetCallback, RNDCallback
from sb3_continuing.sac.continuing_sac import ContinuingSAC
from sb3_continuing.sac.policies import (
    ContinuingCnnPolicy,
    ContinuingMultiInputPolicy,
    ContinuingSACPolicy,
)
from wrappers import list_tasks, make_env

__version__ = "0.1.0"
__all__ = [
    "PAPER_SETTINGS",
    "AlphaToggleCallback",
    "ContinuingCnnPolicy",
    "ContinuingMetricsCallback",
    "ContinuingMultiInputPolicy",
    "ContinuingSAC",
    "ContinuingSACPolicy",
    "ContinuingSACPopulation",
    "DeployedEvalCallback",
    "NetworkResetCallback",
    "RNDCallback",
    "evaluate_continuing",
    "list_tasks",
    "make_env",
    "paper_setting",
]
