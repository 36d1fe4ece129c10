"""Task definitions; importing this package registers every task with :mod:`wrappers.registry`.

One module per task family, one import line per module (sorted), so that engineers adding task
modules each add a line.
"""

import contextlib
import io

# gymnasium-robotics prints a notice about its Adroit tasks (not used here) to stderr on import;
# it would turn every one-line error of the command-line tools into two lines.
with contextlib.redirect_stderr(io.StringIO()):
    import gymnasium_robotics  # noqa: F401

from wrappers.tasks import ball_pull_up as ball_pull_up
from wrappers.tasks import corridor_ant as corridor_ant
from wrappers.tasks import dmc as dmc
from wrappers.tasks import fetch_reach as fetch_reach
from wrappers.tasks import locomotion as locomotion
from wrappers.tasks import point_maze as point_maze
from wrappers.tasks import reacher as reacher
from wrappers.tasks import sparse as sparse
