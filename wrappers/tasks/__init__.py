"""Task definitions; importing this package registers every task with :mod:`wrappers.registry`.

One module per task family, one import line per module (sorted), so that engineers adding task
modules each add a line.
"""

from wrappers.tasks import ball_pull_up as ball_pull_up
from wrappers.tasks import corridor_ant as corridor_ant
from wrappers.tasks import dmc as dmc
from wrappers.tasks import fetch_reach as fetch_reach
from wrappers.tasks import locomotion as locomotion
from wrappers.tasks import point_maze as point_maze
from wrappers.tasks import reacher as reacher
from wrappers.tasks import sparse as sparse
