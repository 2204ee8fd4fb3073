#!/usr/bin/env python
"""Run the benchmark leaderboard: ``python leaderboard.py --help`` (same as ``ua-leaderboard``)."""

import sys

from optimizers.cli.leaderboard import main

if __name__ == "__main__":
    sys.exit(main())
