"""sb3-continuing: Soft Actor-Critic without episode terminations and without time-based resets.

>>> from sb3_continuing import ContinuingSAC, make_env
>>> model = ContinuingSAC("MlpPolicy", make_env("ContinuingReacher-noreset"))
"""

from sb3_continuing.continuing_sac import ContinuingSAC
from sb3_continuing.step_metrics import ContinuingMetricsCallback
from wrappers import list_tasks, make_env

__version__ = "0.1.0"
__all__ = ["ContinuingMetricsCallback", "ContinuingSAC", "list_tasks", "make_env"]
