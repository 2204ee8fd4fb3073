#!/usr/bin/env python
"""Run the paper's genetic algorithm: ``python train_ga.py --help`` (same as ``ua-train-ga``)."""

import sys

from optimizers.cli.train_ga import main

if __name__ == "__main__":
    sys.exit(main())
