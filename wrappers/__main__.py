"""``python -m wrappers`` lists the tasks, like ``python -m wrappers.list``."""

import sys

from wrappers.list import main

sys.exit(main())
