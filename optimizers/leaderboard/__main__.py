"""``python -m optimizers.leaderboard``: the ``ua-leaderboard`` command."""

import sys

from optimizers.leaderboard.cli import main

sys.exit(main())
