"""sb3-continuing: Soft Actor-Critic without episode terminations and without time-based resets.

>>> from sb3_continuing import ContinuingSAC, make_env
>>> model = ContinuingSAC("MlpPolicy", make_env("ContinuingReacher-noreset"))
"""

from sb3_continuing.callbacks import AlphaToggleCallback, NetworkResetCallback, RNDCallback
from sb3_continuing.continuing_sac import ContinuingSAC
from sb3_continuing.evaluation import DeployedEvalCallback, evaluate_continuing
from sb3_continuing.interventions import PAPER_SETTINGS, paper_setting
from sb3_continuing.policies import (
    ContinuingCnnPolicy,
    ContinuingMultiInputPolicy,
    ContinuingSACPolicy,
)
from sb3_continuing.population import ContinuingSACPopulation
from sb3_continuing.step_metrics import ContinuingMetricsCallback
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
