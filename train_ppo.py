#!/usr/bin/env python
"""Train a PPO policy: ``python train_ppo.py --help`` (same as ``ua-train-ppo``)."""

import sys

from optimizers.cli.train_ppo import main

if __name__ == "__main__":
    sys.exit(main())
